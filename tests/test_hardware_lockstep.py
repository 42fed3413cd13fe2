"""The hardware path in lock-step (`hardware.lockstep`): the real link, protocol, safety layer and
emulator on simulated time, in memory. Deterministic, so tracking accuracy is asserted here (the
real-time loopback tests assert liveness and safety only)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from aircraft.maneuver import resolve
from aircraft.trajectory import continuous
from smp_flightsim.closedloop.flight import FlightSpec, prepare, simulate_flight_logged
from smp_flightsim.closedloop.reference import SampledReference, sample
from smp_flightsim.control.registry import make_controller
from smp_flightsim.geometry import attitude as att
from smp_flightsim.hardware.emulator import EmulatorParams, Faults
from smp_flightsim.hardware.lockstep import Lockstep, run_lockstep
from smp_flightsim.hardware.run import flight_on_rig_logged, run_on_rig_logged
from smp_flightsim.hardware.safety import SafetyParams
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import neutral_pose
from smp_flightsim.runlog import COLUMNS, INDEX, RunLog, read_run_log, read_sidecar

DT = 0.02
QUATS = {"ref": ["ref_qw", "ref_qx", "ref_qy", "ref_qz"], "meas": ["meas_qw", "meas_qx", "meas_qy", "meas_qz"]}


@pytest.fixture(scope="module")
def dutch_roll():
    spec = FlightSpec(resolve("dutch-roll").with_overrides(duration_s=20.0))
    return spec, prepare(spec)


def emax_measured(log: RunLog) -> dict[str, float]:
    """e_Max per axis of the measured pose against the reference (what a rig can measure; on a rig's
    log the true-pose columns are the measured ones): x, y, z (m); the measured attitude's error
    about the body axes and its angle (deg)."""
    d = log.data
    out = {a: float(np.max(np.abs(d[f"meas_{a}_m"] - d[f"ref_{a}_m"]))) for a in ("x", "y", "z")}
    err = np.degrees(att.error_series(np.ascontiguousarray(log.array(QUATS["meas"])), np.ascontiguousarray(log.array(QUATS["ref"]))))
    return out | {a: float(np.max(np.abs(err[:, i]))) for i, a in ((1, "roll"), (2, "pitch"), (3, "yaw"), (0, "attitude"))}


def assert_within_limits(table: np.ndarray) -> None:
    s = SafetyParams()
    q = table[:, [INDEX[c] for c in ("q1_m", "q2_m", "q3_m")]]
    assert np.all(q >= s.soft_min_m - 1e-3) and np.all(q <= s.soft_max_m + 1e-3)
    qa = table[:, [INDEX[f"qa{i}_rad_s"] for i in range(1, 7)]]  # the motor set-points sent
    assert np.all(np.abs(qa) <= s.mechanical.motor_rate_factors() * s.rate_limits() * (1 + 1e-6))


def test_dutch_roll_in_lockstep_is_deterministic_and_tracks_like_the_simulation(tmp_path, dutch_roll):
    spec, prepared = dutch_roll
    paths = []
    for k in range(2):
        rig = Lockstep()
        run, log, summary = flight_on_rig_logged(spec, make_controller("dob-smc"), rig.config(), tmp_path / f"hw{k}.csv",
                                                prepared=prepared, clock=rig.clock, transport=rig.transport)  # fmt: skip
        rig.close()
        paths.append(log.path)
        assert run.stop.reason is None and run.stop.confirmed and run.protocol == 2
        assert summary["loop"]["missed_deadlines"] == 0 and summary["link"]["feedback_dropped"] == 0 and summary["link"]["lost"] == 0
    assert paths[0].read_bytes() == paths[1].read_bytes()  # two lock-step runs: the same log, byte for byte
    hw = read_run_log(paths[0])
    assert hw.meta["status"] == "complete" and hw.meta["plant"] == "hardware" and hw.rows == 1000
    assert np.all(np.isnan(hw.data["dk1"]))  # the true Delta_K is unknown on a rig
    for true, meas in (("x_m", "meas_x_m"), ("qw", "meas_qw"), ("p_deg_s", "meas_p_deg_s"), ("roll_deg", "meas_roll_deg")):
        np.testing.assert_array_equal(hw.data[true], hw.data[meas])
    assert_within_limits(hw.array(list(COLUMNS)))
    sim = simulate_flight_logged(spec, make_controller("dob-smc"), tmp_path / "sim.csv", prepared=prepared)[0].log
    e_hw, e_sim = emax_measured(hw), emax_measured(sim)
    assert e_hw["attitude"] == pytest.approx(float(np.max(hw.data["att_err_deg"])))
    for axes in (("roll", "pitch", "yaw", "attitude"), ("x", "y", "z")):  # the orientation's worst e_Max, and the position's
        worst_hw, worst_sim = max(e_hw[a] for a in axes), max(e_sim[a] for a in axes)
        assert worst_hw <= 1.5 * worst_sim, (e_hw, e_sim)


def _pitch_loop(rate_deg_s: float = 20.0, ramp_s: float = 2.0, hold_s: float = 1.0) -> SampledReference:
    """A full loop about the base Y axis at rate_deg_s, the rate ramped up and down by minimum-jerk
    laws over ramp_s, level for hold_s before and after: closed form, through pitch +90 and -90."""
    w = math.radians(rate_deg_s)
    cruise = 2 * math.pi / w - ramp_s  # each ramp turns w ramp_s / 2
    t = np.arange(round((2 * hold_s + 2 * ramp_s + cruise) / DT) + 1) * DT
    t1, t2, t3 = hold_s, hold_s + ramp_s, hold_s + ramp_s + cruise
    up, down = np.clip((t - t1) / ramp_s, 0, 1), np.clip((t - t3) / ramp_s, 0, 1)
    s = lambda x: x**3 * (10 - 15 * x + 6 * x * x)  # noqa: E731
    s_int = lambda x: 2.5 * x**4 - 3 * x**5 + x**6  # integral of s over [0, x]  # noqa: E731
    s_dot = lambda x: 30 * x**2 * (1 - x) ** 2  # noqa: E731
    theta = w * ramp_s * s_int(up) + w * np.clip(t - t2, 0, cruise) + w * ramp_s * (down - s_int(down))
    rate = w * (s(up) - s(down))
    accel = w * (s_dot(up) - s_dot(down)) / ramp_s
    n = len(t)
    pose = np.zeros((n, 7))
    pose[:, 0:3] = neutral_pose(MechanicalParams())[0:3]
    pose[:, 3:7] = continuous(Rotation.from_rotvec(theta[:, None] * [0.0, 1.0, 0.0]).as_quat(scalar_first=True))
    twist, twist_dot = np.zeros((n, 6)), np.zeros((n, 6))
    twist[:, 4], twist_dot[:, 4] = rate, accel  # about base Y, which is body Y all along
    return SampledReference(pose, twist, twist_dot)


def test_a_loop_through_the_vertical_tracks_on_a_v2_rig():
    ref = _pitch_loop()
    pitch = np.degrees(att.euler_series(np.ascontiguousarray(ref.pose[:, 3:7]), np.zeros(3))[:, 1])
    assert pitch.max() > 89.9 and pitch.min() < -89.9  # it does pass the vertical, both ways
    run, emu = run_lockstep(make_controller("dob-smc"), ref)
    assert run.stop.reason is None and run.protocol == 2 and len(run.table) == len(ref.pose)
    att_err = run.table[:, INDEX["att_err_deg"]]
    assert np.max(att_err) < 1.0, np.max(att_err)
    assert_within_limits(run.table)
    assert emu["watchdog_trips"] == 0


def test_a_v1_rig_flies_the_dutch_roll_but_is_refused_a_flight_through_the_vertical(tmp_path, dutch_roll):
    prepared = dutch_roll[1]
    old = EmulatorParams(protocol=1)
    reference = sample(prepared.reference, prepared.reference.time_s, neutral_pose(MechanicalParams()))
    short = SampledReference(reference.pose[:250], reference.rate[:250], reference.accel[:250])
    run, emu = run_lockstep(make_controller("dob-smc"), short, old)
    assert run.stop.reason is None and run.protocol == 1 and len(run.table) == 250 and emu["protocol"] == 1
    assert emu["commands_dropped_version"] >= 1  # the first STOP went out in version 2
    assert np.max(run.table[:, INDEX["att_err_deg"]]) < 0.5
    rig = Lockstep(old)
    run, log, summary = run_on_rig_logged(make_controller("dob-smc"), _pitch_loop(), rig.config(), tmp_path / "v1.csv",
                                             clock=rig.clock, transport=rig.transport)  # fmt: skip
    rig.close()
    meta = read_sidecar(log.path)
    limit = 90 - math.degrees(att.EULER_MARGIN_RAD)
    assert meta["status"] == "aborted" and "protocol version 1" in meta["reason"] and f"(limit {limit:g})" in meta["reason"]
    assert "\n" not in meta["reason"] and log.rows == 0 and run.protocol == 1 and summary["protocol_version"] == 1
    assert rig.emulator.enables == 0 and run.stop.confirmed  # the drives were never enabled


def test_packet_loss_in_lockstep_is_counted_and_deterministic():
    reference = _pitch_loop(ramp_s=1.0, hold_s=0.5)
    short = SampledReference(reference.pose[:300], reference.rate[:300], reference.accel[:300])
    lossy = EmulatorParams(faults=Faults(drop=0.1), seed=3)
    (a, emu_a), (b, _) = (run_lockstep(make_controller("dob-smc"), short, lossy) for _ in range(2))
    np.testing.assert_array_equal(a.table, b.table)
    assert a.link == b.link and a.stop.reason is None and emu_a["injected_drops"] > 0
    assert 0.05 * a.link["accepted"] < a.link["lost"] < 0.2 * a.link["accepted"]


def test_a_dead_rig_in_lockstep_brings_the_controlled_stop():
    ref = _pitch_loop(ramp_s=1.0, hold_s=0.5)
    run, _ = run_lockstep(make_controller("dob-smc"), ref, EmulatorParams(faults=Faults(die_after_s=6.0)))
    assert run.stop.reason is not None and "feedback lost" in run.stop.reason and not run.stop.confirmed
    assert run.stop.ramp_s <= 0.2 and 0 < len(run.table) < len(ref.pose)
    assert_within_limits(run.table)


def test_a_fighter_roll_beyond_the_rig_flies_through_the_link_within_its_limits(tmp_path):
    """The rig link flies the same feasible reference as the simulation: the aircraft's columns and
    the cue gap in the rig's log, every set-point within the limits, tracking within 1 deg."""
    spec = FlightSpec(resolve("fighter-roll"))
    prepared = prepare(spec)
    rig = Lockstep()
    run, log, summary = flight_on_rig_logged(spec, make_controller("dob-smc"), rig.config(), tmp_path / "hw.csv", prepared=prepared,
                                            clock=rig.clock, transport=rig.transport)  # fmt: skip
    rig.close()
    assert run.stop.reason is None and summary["limit_rows"] == {}
    back = read_run_log(log.path)
    assert back.meta["summary"]["cue_gap"] == prepared.reference.rotation.gap.as_dict()
    np.testing.assert_allclose(back.data["cue_gap_deg"], np.degrees(prepared.reference.rotation.result.gap_rad), rtol=0, atol=1e-12)
    assert_within_limits(run.table)
    assert emax_measured(back)["attitude"] < 1.0


def test_a_rig_whose_watchdog_tripped_in_an_earlier_run_is_flown_again():
    """The WATCHDOG bit left by an earlier run (cleared by the HOLD that enables the drives) does not
    stop the next one before it starts; a trip in this run still does (the dead-rig tests)."""
    rig = Lockstep()
    try:
        rig.emulator.watchdog_tripped = True
        run = rig.run_on_rig(make_controller("dob-smc"), _pitch_loop())
    finally:
        rig.close()
    assert run.stop.reason is None and len(run.table) == len(_pitch_loop().pose)
