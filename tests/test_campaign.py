"""Campaigns: the file, the draws, the executors (bit-identical results), the outputs, re-flying a sample."""

from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smp_flightsim.campaign import results as res
from smp_flightsim.campaign.executors import DaskCluster, run_local
from smp_flightsim.campaign.run import SampleResult, prepare_cases, simulate_sample, tasks, warm
from smp_flightsim.campaign.spec import CATALOGUE, CampaignError, apply, draw, load_campaign
from smp_flightsim.model.uncertainty import ControlDelay, CoulombFriction, InertiaMismatch, KinematicStep, WheelSlip, preset

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """
name = "short-sine"
duration_s = 3.0
metric_from_s = 1.0
commanded_axes = ["roll", "yaw"]
[reference]
kind = "sinusoid"
amplitude_m_deg = [0.02, 0, 0, 20, 0, 10]
frequency_hz = 0.4
"""

CAMPAIGN = """
name = "tiny"
seed = 7
samples = 4
controllers = ["dob-smc", "pid"]
maneuvers = ["loop"]
scenarios = ["short-sine.toml"]
duration_s = 4.0
worst = 2
[parameters]
wheel_slip = { distribution = "uniform", low = 0.0, high = 0.06 }
friction_n_m = { distribution = "normal", mean = 1.5, std = 0.75, low = 0.0, high = 4.0 }
inertia_axial_kg_m2 = { distribution = "uniform", low = -5.0, high = 15.0 }
com_offset_mm = { distribution = "normal", mean = 0.0, std = 1.5, low = -5.0, high = 5.0 }
imu_rate_noise_deg_s = { distribution = "fixed", value = 0.2 }
control_delay_ms = { distribution = "uniform", low = 0.0, high = 8.0 }
"""


def _write(folder: Path, text: str = CAMPAIGN, name: str = "tiny.toml") -> Path:
    (folder / "short-sine.toml").write_text(SCENARIO)
    path = folder / name
    path.write_text(text)
    return path


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True, cwd=ROOT, timeout=600)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    folder = tmp_path_factory.mktemp("campaign")
    campaign = load_campaign(_write(folder))
    prepared = prepare_cases(campaign)
    warm(campaign.controllers)
    return campaign, prepared, tasks(campaign, prepared)


def test_a_campaign_names_its_cueing(tmp_path):
    assert load_campaign(_write(tmp_path, CAMPAIGN.replace("worst = 2", 'worst = 2\ncueing = "tilt"'))).cueing == "tilt"
    assert load_campaign(_write(tmp_path, CAMPAIGN)).cueing == "one-to-one"
    with pytest.raises(CampaignError, match="cueing") as err:
        load_campaign(_write(tmp_path, CAMPAIGN.replace("worst = 2", 'worst = 2\ncueing = "washout"')))
    assert "\n" not in str(err.value)


def test_the_shipped_campaigns_load():
    for path in sorted((ROOT / "campaigns").glob("*.toml")):
        c = load_campaign(path)
        assert c.samples >= 1 and c.controllers and c.case_names, path


@pytest.mark.parametrize(
    "change, bad, message",
    [
        ('samples = 4', 'sampels = 4\nsamples = 4', "unknown key 'sampels'"),
        ('controllers = ["dob-smc", "pid"]', 'controllers = ["dob-smc", "dob-smx"]', "controllers: 'dob-smx' is not one of dob-smc"),
        ('wheel_slip = { distribution = "uniform", low = 0.0, high = 0.06 }', 'wheel_slip = { distribution = "uniform", low = 0.0, high = 0.6 }',
         "wheel_slip must lie in [0, 0.5]"),
        ('friction_n_m = { distribution = "normal", mean = 1.5, std = 0.75, low = 0.0, high = 4.0 }',
         'friction_n_m = { distribution = "normal", mean = 1.5, std = 0.75 }', "a normal distribution needs low"),
        ('name = "tiny"', 'name = "../escape"', "name must be letters, digits"),
        ('control_delay_ms = { distribution = "uniform", low = 0.0, high = 8.0 }', 'control_delay = { distribution = "uniform", low = 0.0, high = 8.0 }',
         "[parameters]: unknown key 'control_delay'"),
        ('imu_rate_noise_deg_s = { distribution = "fixed", value = 0.2 }', 'imu_rate_noise_deg_s = { distribution = "fixed", low = 0.2 }',
         "unknown key 'low' (known: distribution, value)"),
        ('maneuvers = ["loop"]', 'maneuvers = ["lop"]', "unknown maneuver 'lop'"),
        ('seed = 7', 'seed = = 7', "Invalid"),
        ('imu_rate_noise_deg_s = { distribution = "fixed", value = 0.2 }', 'friction_n_m_yaw = { distribution = "fixed", value = 1.0 }',
         "friction_n_m and friction_n_m_yaw both set friction_n_m_yaw"),
        ('com_offset_mm = { distribution = "normal", mean = 0.0, std = 1.5, low = -5.0, high = 5.0 }', 'com_offset_mm_x = { distribution = "fixed", value = 1.0 }',
         "com_offset_mm_x needs its parameter's other entries (com_offset_mm_y, com_offset_mm_z)"),
    ],
)  # fmt: skip
def test_a_bad_campaign_file_is_one_line_naming_the_file(tmp_path, change, bad, message):
    path = _write(tmp_path, CAMPAIGN.replace(change, bad))
    with pytest.raises(CampaignError, match=None) as err:
        load_campaign(path)
    assert str(err.value).startswith(str(path)) and message in str(err.value) and "\n" not in str(err.value)
    r = _cli("campaign", str(path))
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and message in r.stderr and "Traceback" not in r.stderr


def test_draws_are_seeded_bounded_and_independent_of_the_other_parameters(tmp_path):
    c = load_campaign(_write(tmp_path))
    a, b = draw(c, 3), draw(c, 3)
    assert a == b and draw(c, 2) != a
    more = load_campaign(_write(tmp_path, CAMPAIGN + 'mass_kg = { distribution = "uniform", low = 0.0, high = 20.0 }\n', "more.toml"))
    m = draw(more, 3)
    assert {k: v for k, v in m.values.items() if not k.startswith("mass")} == a.values and m.plant_seed == a.plant_seed
    values = np.array([[draw(c, i).values[k] for k in c.columns] for i in range(400)])
    col = {k: values[:, j] for j, k in enumerate(c.columns)}
    assert 0 <= col["wheel_slip_1"].min() and col["wheel_slip_3"].max() <= 0.06
    assert 0 <= col["friction_n_m_yaw"].min() and col["friction_n_m_roll"].max() <= 4.0
    from scipy import stats

    truncated = stats.truncnorm((0.0 - 1.5) / 0.75, (4.0 - 1.5) / 0.75, loc=1.5, scale=0.75)
    for axis in ("roll", "pitch", "yaw"):
        assert stats.kstest(col[f"friction_n_m_{axis}"], truncated.cdf).pvalue > 0.01  # the truncated normal, not a clipped one
    assert not np.any(col["friction_n_m_roll"] == 0.0)  # clipping would pile draws on the bound
    assert np.all(col["imu_rate_noise_deg_s"] == 0.2)
    assert abs(np.corrcoef(col["wheel_slip_1"], col["wheel_slip_2"])[0, 1]) < 0.15  # entries drawn independently


def test_a_vector_parameter_may_draw_each_entry_from_its_own_distribution(tmp_path):
    """As `identify --campaign` writes them: the entries' own distributions, the same uniform numbers."""
    per_entry = CAMPAIGN.replace('friction_n_m = { distribution = "normal", mean = 1.5, std = 0.75, low = 0.0, high = 4.0 }',
                                 'friction_n_m_roll = { distribution = "normal", mean = 1.5, std = 0.75, low = 0.0, high = 4.0 }\n'
                                 'friction_n_m_pitch = { distribution = "fixed", value = 2.0 }\n'
                                 'friction_n_m_yaw = { distribution = "uniform", low = 0.5, high = 0.6 }')  # fmt: skip
    whole, split = load_campaign(_write(tmp_path)), load_campaign(_write(tmp_path, per_entry, "split.toml"))
    assert split.columns == whole.columns
    for i in range(20):
        a, b = draw(whole, i).values, draw(split, i).values
        assert b["friction_n_m_roll"] == a["friction_n_m_roll"] and b["friction_n_m_pitch"] == 2.0 and 0.5 <= b["friction_n_m_yaw"] <= 0.6
        assert {k: v for k, v in a.items() if "friction" not in k} == {k: v for k, v in b.items() if "friction" not in k}


def test_a_sample_replaces_the_fields_it_draws_and_keeps_the_rest(tmp_path):
    c = load_campaign(_write(tmp_path))
    s = draw(c, 0)
    base = preset("rig")
    unc, sensors = apply(s, base)
    assert unc.get(WheelSlip).fraction == tuple(s.values[f"wheel_slip_{i}"] for i in "123")
    torque = unc.get(CoulombFriction).torque
    assert torque[0:3] == base.get(CoulombFriction).torque[0:3] and torque[3:6] == tuple(s.values[f"friction_n_m_{a}"] for a in ("roll", "pitch", "yaw"))
    im = unc.get(InertiaMismatch)
    assert im.axial_kg_m2 == s.values["inertia_axial_kg_m2"] and im.transverse_kg_m2 == base.get(InertiaMismatch).transverse_kg_m2
    assert unc.get(ControlDelay).delay_s == pytest.approx(s.values["control_delay_ms"] / 1000, rel=1e-15)
    assert sensors.imu_rate_noise_rad_s == pytest.approx(math.radians(0.2))
    kinds = {type(x).__name__ for x in base.components}
    assert kinds <= {type(x).__name__ for x in unc.components}  # the rig's other components stay
    assert {p.name for p in CATALOGUE} >= {"wheel_slip", "sphere_flattening", "coupling_error", "random_slip_deg_s", "friction_n_m",
                                           "inertia_axial_kg_m2", "com_offset_mm", "imu_angle_noise_deg", "imu_rate_bias_deg_s",
                                           "control_delay_ms"}  # fmt: skip


def test_a_drawn_field_keeps_the_base_components_window(tmp_path):
    c = load_campaign(_write(tmp_path, CAMPAIGN + 'random_slip_deg_s = { distribution = "uniform", low = 0.0, high = 1.0 }\n', "w.toml"))
    base = preset("rig").replacing(CoulombFriction(start_s=10.0, stop_s=20.0, torque=(1.0, 2.0, 3.0, 0.5, 0.5, 0.5))) + KinematicStep(start_s=5.0)
    unc, _ = apply(draw(c, 1), base)
    f = unc.get(CoulombFriction)
    assert (f.start_s, f.stop_s, f.torque[0:3]) == (10.0, 20.0, (1.0, 2.0, 3.0)) and f.torque[3:6] != (0.5, 0.5, 0.5)
    assert unc.get(KinematicStep) == base.get(KinematicStep)


def test_jsbsim_and_the_washout_run_once_per_maneuver(tmp_path, monkeypatch):
    import smp_flightsim.campaign.run as run

    calls = []
    real = run.prepare
    monkeypatch.setattr(run, "prepare", lambda spec: calls.append(spec.maneuver.name) or real(spec))
    c = load_campaign(_write(tmp_path))
    p = prepare_cases(c)
    assert calls == ["loop"] and len(tasks(c, p)) == 2 * 2 * 4  # shared by 2 controllers x 4 samples


def test_results_are_bit_identical_across_worker_counts_and_a_dask_cluster(tiny):
    """The same table from one process, two forked processes and a two-worker LocalCluster on
    loopback; the workers loaded the compiled loop from the cache and compiled nothing."""
    distributed = pytest.importorskip("distributed")
    campaign, prepared, todo = tiny
    one = res.table_csv(campaign, list(run_local(prepared, todo, 1)))
    two = res.table_csv(campaign, list(run_local(prepared, todo, 2)))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address="127.0.0.1:0") as cluster:
        notes: list[str] = []
        with DaskCluster(cluster.scheduler_address, notes.append) as dc:
            dask = res.table_csv(campaign, list(dc.run(prepared, todo, campaign.controllers)))
            stats = dc.client.run(_compile_stats)
    assert one == two == dask
    assert len(one.splitlines()) == 1 + len(todo)
    assert notes and "2 workers, 2 threads" in notes[0]
    for worker, (hits, misses) in stats.items():
        assert hits > 0 and misses == 0, (worker, hits, misses)


def _compile_stats() -> tuple[int, int]:
    from smp_flightsim.closedloop.loop import _segment
    from smp_flightsim.model.plant import advance_reserved

    st = [k.stats for k in (_segment, advance_reserved)]
    return sum(sum(s.cache_hits.values()) for s in st), sum(sum(s.cache_misses.values()) for s in st)


def test_the_campaign_command_writes_the_table_summary_report_and_plots(tmp_path):
    path = _write(tmp_path)
    out = tmp_path / "out"
    r = _cli("campaign", str(path), "--out", str(out), "--jobs", "2")
    assert r.returncode == 0, r.stderr
    assert "16 of 16 flights" in r.stdout and "attitude e_Max deg p50/p95/max" in r.stdout and "--sample" in r.stdout
    rows = list(csv.DictReader(io.StringIO((out / "samples.csv").read_text())))
    assert len(rows) == 16 and {r["case"] for r in rows} == {"loop", "short-sine"}
    doc = json.loads((out / "summary.json").read_text())
    for case in ("loop", "short-sine"):
        for ctrl in ("dob-smc", "pid"):
            s = doc["cases"][case][ctrl]
            mine = [float(x["emax_attitude_deg"]) for x in rows if x["case"] == case and x["controller"] == ctrl]
            assert s["samples"] == 4 and s["failures"] == 0
            assert s["emax"]["attitude"]["max"] == max(mine) and s["emax"]["attitude"]["p50"] == pytest.approx(float(np.median(mine)), rel=1e-12)
            assert s["emax"]["attitude"]["p95"] == pytest.approx(float(np.percentile(mine, 95)), rel=1e-12)
            assert [w["sample"] for w in s["worst"]] == [int(x["sample"]) for x in sorted((x for x in rows if x["case"] == case and x["controller"] == ctrl),
                                                                                          key=lambda x: -float(x["emax_attitude_deg"]))][:2]  # fmt: skip
    assert doc["flights"] == {"planned": 16, "flown": 16, "stopped": None} and not (out / res.PARTIAL).exists()
    assert (out / "report.txt").read_text().startswith("campaign tiny: 16 of 16 flights")
    for case in ("loop", "short-sine"):
        assert (out / f"{case}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the worst samples' commands re-fly them from any folder: the run log's e_Max is the table's, to the last bit, over the
    # case's window (the scenario's starts after its transient), and the log's own summary says the same
    import shlex

    from smp_flightsim.closedloop.metrics import tracking_errors
    from smp_flightsim.runlog import read_run_log

    for case, ctrl in (("loop", "pid"), ("short-sine", "dob-smc")):
        worst = doc["cases"][case][ctrl]["worst"][0]
        log = tmp_path / f"refly-{case}.csv"
        command = shlex.split(worst["command"])
        assert command[0] == "smp-flightsim" and Path(command[2]).is_absolute()
        r2 = subprocess.run([sys.executable, str(ROOT / "launch.py"), *command[1:], "--log", str(log)], capture_output=True, text=True,
                            cwd=tmp_path, timeout=600)  # fmt: skip
        assert r2.returncode == 0, r2.stderr
        meta = json.loads(log.with_suffix(".json").read_text())
        window = meta["summary"]["metric_from_s"]
        again = tracking_errors(read_run_log(log), window)["attitude"].emax
        row = next(x for x in rows if x["case"] == case and x["controller"] == ctrl and int(x["sample"]) == worst["sample"])
        assert repr(again) == row["emax_attitude_deg"] == repr(meta["summary"]["emax"]["attitude"])
        assert meta["status"] == "complete" and meta["campaign"]["sample"] == worst["sample"]
    assert window == 1.0 and meta["scenario"] == "short-sine"
    # a changed campaign file is refused: its samples would be other rigs
    path.write_text(path.read_text().replace("seed = 7", "seed = 8"))
    r3 = _cli(*shlex.split(worst["command"])[1:])
    assert r3.returncode == 2 and "is not the file the campaign ran" in r3.stderr


def test_refly_refuses_what_the_campaign_does_not_hold(tmp_path):
    path = _write(tmp_path)
    for args, message in [(["--sample", "4", "--case", "loop", "--controller", "pid"], "--sample must lie in 0 .. 3"),
                          (["--sample", "0", "--case", "phugoid", "--controller", "pid"], "its cases: loop, short-sine"),
                          (["--sample", "0", "--case", "loop"], "needs --sample, --case and --controller"),
                          (["--sample", "0", "--case", "loop", "--controller", "i-smc"], "its controllers: dob-smc, pid")]:  # fmt: skip
        r = _cli("campaign", str(path), *args)
        assert r.returncode == 2 and message in r.stderr and r.stderr.count("\n") == 1, (args, r.stderr)


def test_results_are_never_written_over_and_an_unwritable_folder_is_refused_before_flying(tmp_path):
    path = _write(tmp_path)
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "samples.csv").write_text("kept")
    r = _cli("campaign", str(path), "--out", str(taken))
    assert r.returncode == 2 and "already holds campaign results" in r.stderr and (taken / "samples.csv").read_text() == "kept"
    assert sorted(p.name for p in taken.iterdir()) == ["samples.csv"]
    (tmp_path / "file").write_text("")
    r = _cli("campaign", str(path), "--out", str(tmp_path / "file" / "sub"))
    assert r.returncode == 2 and "cannot write the results" in r.stderr and "flights" not in r.stdout


def test_an_unreachable_dask_scheduler_is_one_line(tmp_path):
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "out"
    r = _cli("campaign", str(_write(tmp_path)), "--dask", f"tcp://127.0.0.1:{port}", "--out", str(out))
    assert r.returncode == 2 and "cannot reach the Dask scheduler" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists()  # nothing flown, no empty results folder left


def test_failures_rank_first_and_leave_empty_cells_and_an_interrupt_keeps_what_finished(tiny):
    from smp_flightsim.commands.campaign import _collect

    campaign, prepared, todo = tiny
    good = simulate_sample(prepared, todo[0])
    nan = {k: float("nan") for k in good.emax}
    bad = SampleResult(good.case, good.controller, 3, 1, good.values, nan, nan, 0, "the plant state diverged at t = 1.000 s")
    assert res.worst(campaign, [good, bad]) == [bad, good]
    line = res.table_csv(campaign, [bad]).splitlines()[1]
    assert line.endswith(",0,the plant state diverged at t = 1.000 s") and ",," in line

    def stream():
        yield good
        yield good
        raise KeyboardInterrupt

    done, stop = _collect(stream(), 5)
    assert len(done) == 2 and stop == "interrupted"


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_a_signal_stops_the_campaign_and_writes_what_finished(tmp_path, sig):
    """Ctrl-C (to the whole process group, as a terminal sends it) or SIGTERM, sent once the
    first tenth has finished: exit 1, the finished flights written, no traceback, no worker left."""
    import os
    import signal

    path = _write(tmp_path, CAMPAIGN.replace("samples = 4", "samples = 40").replace("duration_s = 4.0", "duration_s = 8.0"))
    out = tmp_path / "out"
    # as from a terminal: SIGINT at its default in the child (a shell's background job inherits it ignored, and Python then
    # installs no KeyboardInterrupt; the campaign rightly keeps an ignore it was started with)
    p = subprocess.Popen([sys.executable, str(ROOT / "launch.py"), "campaign", str(path), "--out", str(out), "--jobs", "2"], cwd=ROOT,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    lines = []
    for line in p.stderr:  # the first progress line (not a terminal: one per 10 %)
        lines.append(line)
        if "flight" in line and "|" in line:
            break
    if sig == "SIGINT":
        os.killpg(p.pid, signal.SIGINT)
    else:
        p.send_signal(signal.SIGTERM)
    stdout, stderr = p.communicate(timeout=300)
    stderr = "".join(lines) + stderr
    assert p.returncode == 1, stderr
    assert "Traceback" not in stderr and "stopped (interrupted)" in stderr
    doc = json.loads((out / "summary.json").read_text())
    n = len((out / "samples.csv").read_text().splitlines()) - 1
    assert doc["flights"]["stopped"] == "interrupted" and 16 <= n == doc["flights"]["flown"] < doc["flights"]["planned"] == 160
    assert not (out / res.PARTIAL).exists() and "STOPPED EARLY" in stdout
    left = subprocess.run(["pgrep", "-s", str(p.pid)], capture_output=True, text=True).stdout.split()
    assert not left, left
