"""Rig description files: every preset written and read back, bad files one line, the file taken
wherever --uncertainty is, a campaign drawing around a file's rig."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pytest

from smp_flightsim.campaign.run import prepare_cases
from smp_flightsim.campaign.spec import CampaignError, load_campaign
from smp_flightsim.commands.regress import check
from smp_flightsim.control.registry import make_controller
from smp_flightsim.files import Table
from smp_flightsim.model.rig import COLUMNS, Rig, RigError, dumps, load, resolve, rig_from_table
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import PRESETS, CoulombFriction, InertiaMismatch, KinematicStep, Uncertainty, WheelSlip

ROOT = Path(__file__).resolve().parents[1]


def _cli(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(ROOT / "launch.py"), *args], capture_output=True, text=True, cwd=cwd, timeout=600)


def _same(a: Uncertainty, b: Uncertainty) -> bool:
    """The same components (in any order), every value equal to round-off."""
    da = {type(c).__name__: asdict(c) for c in a.components}
    db = {type(c).__name__: asdict(c) for c in b.components}
    if da.keys() != db.keys():
        return False
    for kind, fa in da.items():
        for k, v in fa.items():
            w = db[kind][k]
            vs, ws = (v, w) if isinstance(v, tuple) else ((v,), (w,))
            if not all(x == y or math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-15) for x, y in zip(vs, ws)):
                return False
    return True


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_preset_written_as_a_file_reads_back_as_itself(tmp_path, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(dumps(resolve(name)))
    back = load(path)
    assert _same(back.uncertainty, PRESETS[name]), (name, back.uncertainty, PRESETS[name])
    assert asdict(back.sensors) == pytest.approx(asdict(SensorParams()))
    assert back.name == name and back.source == str(path)


def test_a_file_sets_catalogue_columns_in_their_units_and_further_components_in_si(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\nwheel_slip_1 = 0.1\nwheel_slip_2 = 0.2\nwheel_slip_3 = 0.0\ncontrol_delay_ms = 12.0\n'
                    'imu_rate_noise_deg_s = 0.5\n[[components]]\nkind = "CoulombFriction"\ntorque = [4.0, 0, 0, 1, 2, 3]\n')  # fmt: skip
    rig = load(path)
    assert rig.uncertainty.get(WheelSlip).fraction == (0.1, 0.2, 0.0)
    assert rig.uncertainty.get(CoulombFriction).torque == (4.0, 0.0, 0.0, 1.0, 2.0, 3.0)
    assert math.isclose(rig.sensors.imu_rate_noise_rad_s, math.radians(0.5))
    assert rig.values()["control_delay_ms"] == pytest.approx(12.0)
    # friction on a translation is beyond the catalogue: written back whole as a component
    assert "[[components]]" in dumps(rig) and "friction_n_m_roll" not in dumps(rig)
    again = tmp_path / "again.toml"
    again.write_text(dumps(rig))
    assert _same(load(again).uncertainty, rig.uncertainty)


@pytest.mark.parametrize(
    "text, message",
    [
        ("wheel_slip_1 = 0.1\n", "wheel_slip_1 needs the other entries of wheel_slip too: wheel_slip_2, wheel_slip_3"),
        ("friction_n_m_roll = 80\nfriction_n_m_pitch = 0\nfriction_n_m_yaw = 0\n", "friction_n_m_roll must be a number in [0, 50]"),
        ("frictio_n_m_roll = 1\n", "unknown key 'frictio_n_m_roll'"),
        ('format = "other"\n', "format must be 'smp-flightsim-rig'"),
        ('[[components]]\nkind = "Nope"\n', "kind must be one of"),
        ('[[components]]\nkind = "WheelSlip"\nfraction = [0.1]\n', "fraction must be a list of 3"),
        ("control_delay_ms = [1]\n", "control_delay_ms must be a number"),
        ("mass_kg = \n", "bad.toml"),
    ],
)
def test_a_bad_rig_file_is_one_line_naming_the_file_and_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(RigError) as err:
        load(path)
    assert message in str(err.value) and "bad.toml" in str(err.value) and "\n" not in str(err.value)
    run = _cli("rig", "show", str(path))
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and message in run.stderr


def test_an_unknown_name_or_missing_file_is_one_line():
    with pytest.raises(RigError, match="neither a preset"):
        resolve("rigg")
    with pytest.raises(RigError, match="no such rig description file"):
        resolve("missing.toml")
    run = _cli("fly", "--uncertainty", "missing.toml")
    assert run.returncode == 2 and run.stderr.startswith("error: --uncertainty:") and run.stderr.count("\n") == 1


def test_rig_show_writes_a_preset_that_simulate_flies_with_its_sensors(tmp_path):
    out = tmp_path / "my-rig.toml"
    assert _cli("rig", "show", "rig", "--out", str(out)).returncode == 0
    text = out.read_text().replace("imu_rate_noise_deg_s = 0.1", "imu_rate_noise_deg_s = 0.4").replace('name = "rig"', 'name = "my-rig"')
    out.write_text(text)
    log = tmp_path / "run.csv"
    run = _cli("simulate", "--scenario", "step-roll", "--uncertainty", str(out), "--duration", "31", "--log", str(log))
    assert run.returncode == 0, run.stderr
    assert "uncertainty 'my-rig'" in run.stdout
    meta = json.loads(log.with_suffix(".json").read_text())
    assert math.isclose(meta["sensors"]["imu_rate_noise_rad_s"], math.radians(0.4))
    assert _same(Uncertainty.from_description(meta["uncertainty"]), PRESETS["rig"])


def test_a_campaign_draws_around_a_rig_file_and_its_digest_covers_the_file(tmp_path):
    rig_file = tmp_path / "rigs" / "mine.toml"
    rig_file.parent.mkdir()
    rig_file.write_text(dumps(Rig("mine", PRESETS["rig"], SensorParams(imu_rate_noise_rad_s=math.radians(0.3)))))
    campaign_file = tmp_path / "c.toml"
    campaign_file.write_text('name = "c"\nsamples = 2\ncontrollers = ["dob-smc"]\nmaneuvers = ["phugoid"]\nduration_s = 2.0\n'
                             'uncertainty = "rigs/mine.toml"\n[parameters]\nmass_kg = { distribution = "uniform", low = 0.0, high = 10.0 }\n')  # fmt: skip
    campaign = load_campaign(campaign_file)
    assert campaign.uncertainty == str(rig_file.resolve())
    case = prepare_cases(campaign).cases["phugoid"]
    assert math.isclose(case.sensors.imu_rate_noise_rad_s, math.radians(0.3)) and _same(case.uncertainty, PRESETS["rig"])
    before = campaign.digest
    rig_file.write_text(rig_file.read_text().replace("mass_kg = 0.0", "mass_kg = 1.0"))
    assert load_campaign(campaign_file).digest != before
    campaign_file.write_text(campaign_file.read_text().replace("rigs/mine.toml", "rigs/other.toml"))
    with pytest.raises(CampaignError, match="uncertainty: .*no such rig description file") as err:
        load_campaign(campaign_file)
    assert "\n" not in str(err.value)


def test_the_catalogue_columns_are_the_campaign_samples_columns():
    assert "wheel_slip_1" in COLUMNS and "inertia_axial_kg_m2" in COLUMNS and "com_offset_mm_x" in COLUMNS
    assert "control_delay_ms" in COLUMNS and "friction_n_m_roll" in COLUMNS and len(set(COLUMNS)) == len(COLUMNS)


def test_a_scenario_on_another_rig_keeps_its_own_steps_and_changes(tmp_path):
    """`simulate`, `paper`, `regress` and `tune --uncertainty`: the experiment stays, the rig under it changes."""
    from smp_flightsim.paper.scenario import suite
    from smp_flightsim.paper.tuning import training_scenarios

    rig = rig_from_table(Table({"friction_n_m_roll": 0.7, "friction_n_m_pitch": 0.8, "friction_n_m_yaw": 0.9, "mass_kg": 12.0,
                                "imu_rate_noise_deg_s": 0.3}), "", "mine")  # fmt: skip
    scen = {s.name: s for s in suite()}
    kinematic = scen["robust-kinematic"].on_rig(rig)
    assert kinematic.uncertainty.get(KinematicStep) == scen["robust-kinematic"].uncertainty.get(KinematicStep) is not None
    assert kinematic.uncertainty.get(CoulombFriction).torque[3:6] == (0.7, 0.8, 0.9)
    assert kinematic.uncertainty.get(InertiaMismatch).mass_kg == 12.0 and kinematic.sensors == rig.sensors
    friction = scen["friction"].on_rig(rig)  # the experiment's friction replaces the rig's
    assert friction.uncertainty.get(CoulombFriction) == scen["friction"].uncertainty.get(CoulombFriction)
    assert friction.uncertainty.get(InertiaMismatch).mass_kg == 12.0
    assert scen["step-roll"].on_rig(rig).uncertainty.components == rig.uncertainty.components
    trained = {s.name: s for s in training_scenarios(rig)}
    assert all(s.sensors == rig.sensors for s in trained.values()) and trained["train-translation"].uncertainty.get(InertiaMismatch).mass_kg == 12.0


def test_regress_judges_a_rig_only_against_a_baseline_of_that_rig(tmp_path):
    mine, base = tmp_path / "mine.toml", tmp_path / "mine.json"
    assert _cli("rig", "show", "rig", "--out", str(mine)).returncode == 0
    mine.write_text(mine.read_text().replace("friction_n_m_roll = 1.5", "friction_n_m_roll = 2.5").replace('name = "rig"', 'name = "mine"'))
    for update in (True, False):  # one controller, in this process: the CLI's refusals below need no flight
        assert check(base, update, 0.1, ["robust-kinematic"], [make_controller("pid")], 2, load(mine)) == 0
    assert json.loads(base.read_text())["rig"].startswith("mine ")
    run = _cli("regress", "--scenarios", "robust-kinematic", "--baseline", str(base))
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "was measured on the rig mine" in run.stderr
    run = _cli("regress", "--scenarios", "robust-kinematic", "--uncertainty", str(mine), "--update-baseline")
    assert run.returncode == 2 and "the committed baseline is the rig preset's" in run.stderr


@pytest.mark.parametrize("command", [["paper", "--scenarios", "step-roll"], ["regress"], ["tune"]])
def test_the_suite_commands_take_a_rig_file_and_refuse_a_bad_one_in_one_line(tmp_path, command):
    bad = tmp_path / "bad.toml"
    bad.write_text("friction_n_m_roll = 1.0\n")
    run = _cli(*command, "--uncertainty", str(bad))
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "friction_n_m" in run.stderr, run.stderr
