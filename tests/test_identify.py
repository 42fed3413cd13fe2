"""Identification: a rig flown through the excitation on the simulated plant (lock-step, seeded) is
found again within the tolerances; logs that cannot identify are refused in one line, nothing written."""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from smp_flightsim.campaign.identified import coverage, study
from smp_flightsim.campaign.spec import draw, load_campaign
from smp_flightsim.closedloop.logged import simulate_logged
from smp_flightsim.closedloop.loop import SimConfig
from smp_flightsim.closedloop.reference import sample
from smp_flightsim.closedloop.summary import run_summary
from smp_flightsim.control.registry import make_controller
from smp_flightsim.files import Table
from smp_flightsim.hardware.emulator import EmulatorParams
from smp_flightsim.hardware.lockstep import Lockstep
from smp_flightsim.hardware.run import run_on_rig_logged
from smp_flightsim.identify.compare import CHANNELS, Model, compare
from smp_flightsim.identify.estimate import TOLERANCE
from smp_flightsim.identify.result import identify
from smp_flightsim.identify.signals import IdentifyError
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import PlantParams, neutral_pose
from smp_flightsim.model.rig import PARAMETER_OF, dumps, load, resolve, rig_from_table
from smp_flightsim.paper.scenario import excitation_scenarios

ROOT = Path(__file__).resolve().parents[1]

# A rig unlike the presets (not the one the estimators were written against)
TRUTH = {
    "wheel_slip_1": 0.04, "wheel_slip_2": 0.02, "wheel_slip_3": 0.06, "coupling_error": 0.05,
    "random_slip_deg_s_roll": 0.2, "random_slip_deg_s_pitch": 0.3, "random_slip_deg_s_yaw": 0.4, "random_slip_correlation_s": 1.0,
    "friction_n_m_roll": 3.0, "friction_n_m_pitch": 2.0, "friction_n_m_yaw": 1.0,
    "inertia_axial_kg_m2": 12.0, "inertia_transverse_kg_m2": -6.0, "mass_kg": 25.0,
    "com_offset_mm_x": 1.5, "com_offset_mm_y": -1.0, "com_offset_mm_z": -3.0,
    "imu_angle_noise_deg": 0.03, "imu_rate_noise_deg_s": 0.15, "control_delay_ms": 12.0,
}  # fmt: skip
# What the excitation makes observable on such a rig (the others are reported as not: the wheel
# slips and the flattening scale the wheels' drive alike, the random slip's 120 s are few of its
# correlation times, the biases are one draw per run)
OBSERVED = ("friction_n_m_roll", "friction_n_m_pitch", "friction_n_m_yaw", "inertia_axial_kg_m2", "inertia_transverse_kg_m2", "mass_kg",
            "com_offset_mm_x", "com_offset_mm_y", "com_offset_mm_z", "imu_angle_noise_deg", "imu_rate_noise_deg_s", "control_delay_ms")  # fmt: skip


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True, cwd=ROOT, timeout=600)


def _fly(path: Path, seed: int = 3) -> Path:
    rig = rig_from_table(Table(TRUTH), "", "truth")
    scen = excitation_scenarios()["identification"]
    plant = PlantParams(uncertainty=rig.uncertainty, sensors=rig.sensors)
    config = SimConfig(scen.duration_s, 50.0, seed)
    meta = {"scenario": scen.name, "maneuver": None, "aircraft": None}
    simulate_logged(make_controller("dob-smc"), scen.reference, plant, config, scen.initial, path, meta, lambda log: run_summary(log, 0.0))
    return path


@pytest.fixture(scope="module")
def excitation_log(tmp_path_factory) -> Path:
    return _fly(tmp_path_factory.mktemp("identify") / "excitation.csv")


def test_the_excitation_stays_within_the_limits_and_finds_the_rig_again(excitation_log):
    meta = json.loads(excitation_log.with_suffix(".json").read_text())
    assert not any(meta["summary"]["limit_counts"].values()), meta["summary"]["limit_counts"]
    found, _ = identify([excitation_log])
    for name in OBSERVED:
        e = found[name]
        rel, floor = TOLERANCE[name]
        assert e.observable, (name, e)
        assert abs(e.estimate - TRUTH[name]) <= max(rel * abs(TRUTH[name]), floor), (name, e.estimate, TRUTH[name])
    for name, e in found.items():
        if not e.observable:
            assert e.why and name not in OBSERVED


def test_identify_writes_a_rig_description_and_its_report(excitation_log, tmp_path):
    out, report = tmp_path / "found.toml", tmp_path / "report"
    run = _cli("identify", str(excitation_log), "--out", str(out), "--report", str(report))
    assert run.returncode == 0, run.stderr
    rig = load(out)
    values = rig.values()
    assert values["mass_kg"] == pytest.approx(25.0, abs=1.0) and values["control_delay_ms"] == pytest.approx(12.0, abs=1.0)
    assert "wheel_slip_1" not in values or json.loads((report / "identify.json").read_text())["parameters"]["wheel_slip_1"]["observable"]
    params = json.loads((report / "identify.json").read_text())["parameters"]
    assert set(params) >= {"wheel_slip_1", "inertia_axial_kg_m2", "com_offset_mm_x", "control_delay_ms", "friction_n_m_roll"}
    assert all(set(p) >= {"estimate", "ci_low", "ci_high", "observable"} for p in params.values())
    assert params["friction_n_m_roll"]["ci_low"] <= params["friction_n_m_roll"]["estimate"] <= params["friction_n_m_roll"]["ci_high"]
    page = (report / "report.html").read_text()
    assert page.count("data:image/png;base64,") == 3 and "friction_n_m_roll" in page and "fit per cent" in page
    assert all((report / f"{n}.png").read_bytes().startswith(b"\x89PNG") for n in ("commands", "rates", "noise"))


# robustness-200's draws 200-204: rigs the estimator was not written against (its development
# looked at draws 0-39 and 100-104)
DRAWN = [200, 201, 202, 203, 204]


def test_rigs_drawn_from_the_campaign_table_are_found_within_their_intervals(tmp_path):
    rows = study(load_campaign(ROOT / "campaigns" / "robustness-200.toml"), DRAWN, tmp_path)
    seen = [r for r in rows if r.estimate.observable]
    inside = coverage(rows)["in_interval_share"]
    assert inside >= 0.9, (inside, [(r.index, r.column, r.truth, r.estimate) for r in seen if not r.in_interval])
    assert all(r.in_tolerance for r in seen), [(r.index, r.column, r.truth, r.estimate) for r in seen if not r.in_tolerance]
    always = {"friction_n_m_roll", "inertia_axial_kg_m2", "inertia_transverse_kg_m2", "mass_kg", "com_offset_mm_z", "imu_angle_noise_deg", "control_delay_ms"}
    assert always <= {r.column for r in seen if sum(x.column == r.column for x in seen) == len(DRAWN)}
    assert all(r.estimate.why for r in rows if not r.estimate.observable)


def test_compare_on_held_out_flights_beats_the_nominal_model(excitation_log, tmp_path):
    """The identified rig predicts the commands of flights it was not identified from (the loop,
    the paper's roll sine) better than Table I, the controllers' nominal model."""
    found = tmp_path / "found.toml"
    assert _cli("identify", str(excitation_log), "--out", str(found)).returncode == 0
    truth = tmp_path / "truth.toml"
    truth.write_text(dumps(rig_from_table(Table(TRUTH), "", "truth"), {}, "the test's rig"))
    loop = tmp_path / "loop.csv"
    run = _cli("fly", "--maneuver", "loop", "--uncertainty", str(truth), "--no-view", "--no-pace", "--seed", "5", "--log", str(loop))
    assert run.returncode == 0, run.stderr
    fits = compare([Model.of(load(found)), Model.of(resolve("none"))], [loop])[0]
    moving = [c for c in CHANNELS if c.startswith("u") and fits.moving[c]]
    assert {"u1", "u3", "u5"} <= set(moving)  # the loop pitches and climbs
    for c in moving:
        assert fits.fits["found"][c] >= 80.0 and fits.fits["found"][c] > fits.fits["none"][c], (c, fits.fits)
    run = _cli("identify", "--compare", str(found), str(loop))
    assert run.returncode == 0 and "worst fit on a moving commanded channel" in run.stdout, run.stderr


def test_identify_writes_a_campaign_around_the_rig(excitation_log, tmp_path):
    out, camp = tmp_path / "found.toml", tmp_path / "around.toml"
    run = _cli("identify", str(excitation_log), "--out", str(out), "--campaign", str(camp))
    assert run.returncode == 0, run.stderr
    c = load_campaign(camp)
    assert Path(c.uncertainty) == out.resolve()
    found, _ = identify([excitation_log])
    assert set(c.columns) == {k for k, e in found.items() if all(found[x].observable for x in PARAMETER_OF[k].columns)}
    for i in range(20):
        for k, v in draw(c, i).values.items():
            e = found[k]
            half = max(e.estimate - e.ci_low, e.ci_high - e.estimate)
            assert e.estimate - 3 * half - 1e-12 <= v <= e.estimate + 3 * half + 1e-12
    run = _cli("identify", str(excitation_log), "--campaign", str(camp))
    assert run.returncode == 2 and "needs --out" in run.stderr


def test_a_rig_log_through_the_emulator_identifies_only_what_its_velocity_drives_let_through(tmp_path):
    """Through the hardware emulator (lock-step): the drives follow velocity set-points, so the
    commands do not carry the mass properties or the friction (nor, with no AHRS description in a
    rig's log, the noise before its filter): said so, not guessed; the random slip is found."""
    truth = rig_from_table(Table({k: v for k, v in TRUTH.items() if k != "control_delay_ms"}), "", "truth")
    scen = excitation_scenarios()["identification"]
    rig = Lockstep(EmulatorParams(plant=PlantParams(uncertainty=truth.uncertainty, sensors=truth.sensors), seed=4))
    t = np.arange(round(40.0 * 50)) / 50.0  # its first 40 s: a third of the flight, wider intervals
    log = tmp_path / "rig.csv"
    run, _, _ = run_on_rig_logged(make_controller("dob-smc"), sample(scen.reference, t, neutral_pose(MechanicalParams())), rig.config(), log,
                                  {"scenario": scen.name}, clock=rig.clock, transport=rig.transport)  # fmt: skip
    assert run.stop.reason is None
    found, _ = identify([log])
    for name in ("friction_n_m_roll", "inertia_axial_kg_m2", "mass_kg", "com_offset_mm_z", "control_delay_ms", "imu_rate_noise_deg_s"):
        assert not found[name].observable and ("velocity-controlled" in found[name].why or "does not describe the AHRS" in found[name].why)
    for axis in ("roll", "pitch", "yaw"):
        e = found[f"random_slip_deg_s_{axis}"]
        assert e.ci_low <= TRUTH[f"random_slip_deg_s_{axis}"] <= e.ci_high, (axis, e)
    run = _cli("identify", "--compare", str(ROOT / "does-not-matter.toml"), str(log))
    assert run.returncode == 2
    with pytest.raises(IdentifyError, match="velocity-controlled"):
        compare([Model.of(resolve("none"))], [log])


def _rewrite(src: Path, dst: Path, change_row=None, meta_change=None) -> Path:
    shutil.copy(src.with_suffix(".json"), dst.with_suffix(".json"))
    with src.open() as f:
        rows = list(csv.reader(f))
    if change_row is not None:
        change_row(rows)
    with dst.open("w", newline="") as f:
        csv.writer(f).writerows(rows)
    if meta_change is not None:
        meta = json.loads(dst.with_suffix(".json").read_text())
        meta_change(meta)
        dst.with_suffix(".json").write_text(json.dumps(meta))
    return dst


def _set_column(name: str, value: str, row: int | None = None):
    def change(rows: list[list[str]]) -> None:
        j = rows[0].index(name)
        for r in rows[1:] if row is None else [rows[row]]:
            r[j] = value

    return change


@pytest.mark.parametrize(
    "case, message",
    [
        ("aborted", "not complete: a truncated or aborted log"),
        ("limit", "a limit acted in 1 control steps (WHEEL1_RATE)"),
        ("no-commands", "u1"),
        ("short", "identify needs at least 20 s"),
    ],
)
def test_a_log_that_cannot_identify_is_one_line_and_nothing_is_written(excitation_log, tmp_path, case, message):
    bad = tmp_path / f"{case}.csv"
    if case == "aborted":
        _rewrite(excitation_log, bad, meta_change=lambda m: m.update(status="aborted", reason="watchdog"))
    elif case == "limit":
        _rewrite(excitation_log, bad, _set_column("limit_flags", "8", 500))
    elif case == "no-commands":
        _rewrite(excitation_log, bad, _set_column("u1", ""))
    else:
        _rewrite(excitation_log, bad, lambda rows: rows.__delitem__(slice(600, None)))
    with pytest.raises(IdentifyError):
        identify([bad])
    out = tmp_path / "found.toml"
    run = _cli("identify", str(bad), "--out", str(out), "--report", str(tmp_path / "report"))
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and message in run.stderr, run.stderr
    assert not out.exists() and not (tmp_path / "report").exists()


def test_a_log_without_rotational_excitation_is_refused(tmp_path):
    """The paper's roll sine: roll moves, pitch and yaw hold (as a phugoid moves pitch alone)."""
    log = tmp_path / "sine.csv"
    run = _cli("simulate", "--scenario", "sine-roll", "--duration", "25", "--log", str(log))
    assert run.returncode == 0, run.stderr
    run = _cli("identify", str(log))
    assert run.returncode == 2 and "does not excite" in run.stderr and "pitch, yaw (" in run.stderr and "identification scenario" in run.stderr
