"""Flying live (smp_flightsim.live): the telemetry gate, the cueing chain on a stream with its
supervisor, and the live loop on the simulated plant, all on simulated time (a scripted sender,
`SteppedClock`): deterministic, no wall clock."""

from __future__ import annotations

import math
import struct
from dataclasses import replace

import numpy as np
import pytest

from aircraft.maneuver import resolve
from cueing.washout import WashoutParams
from smp_flightsim.closedloop.flight import FlightSpec, prepare, simulate_flight
from smp_flightsim.closedloop.platform import smp_platform
from smp_flightsim.control.registry import make_controller
from smp_flightsim.live.cueing import LiveCueing, LiveParams, Mode
from smp_flightsim.live.netfdm import LAYOUT, SIZE, NetFdmSample, encode
from smp_flightsim.live.run import LiveResult, run_live, write_telemetry_csv
from smp_flightsim.live.sender import netfdm_samples
from smp_flightsim.live.telemetry import DROP_REASONS, ScriptedTelemetry, TelemetryGate
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.realtime.clock import SteppedClock
from smp_flightsim.runlog import RunLogWriter, read_run_log

SENDER = ("127.0.0.1", 5000)
LEAD_S = 1.0  # the sender starts 1 s into the run
DT_NS = 20_000_000


@pytest.fixture(scope="module")
def slow_roll():
    """The f16's slow roll (through inverted): JSBSim's trajectory, and the offline run's e_Max
    per seed."""
    spec = FlightSpec(resolve("slow-roll"))
    prep = prepare(spec)
    emax = {seed: float(simulate_flight(replace(spec, seed=seed), make_controller("dob-smc"), prepared=prep).log.data["att_err_deg"].max()) for seed in (0, 1, 2)}
    return prep.trajectory, spec.maneuver.duration_s, emax


def _datagrams(tr, rate_hz, gaps=(), sender=SENDER):
    """The packets of the trajectory at rate_hz from LEAD_S on; none inside the (start, end) gaps (s of flight)."""
    return [(round((t + LEAD_S) * 1e9), encode(s), sender) for t, s in netfdm_samples(tr, rate_hz) if not any(a <= t < b for a, b in gaps)]


def _fly_live(datagrams, until_s, seed=0, params=LiveParams()) -> tuple[LiveResult, LiveCueing]:
    clock = SteppedClock(DT_NS)
    cueing = LiveCueing(0.02, WashoutParams(), smp_platform(), params)
    res = run_live(make_controller("dob-smc"), ScriptedTelemetry(datagrams, clock.now_ns), cueing, PlantParams(uncertainty=preset("rig")), clock,
                   seed=seed, should_stop=lambda t: "the test's end" if t >= until_s else None)  # fmt: skip
    return res, cueing


def _modes(cueing):
    return [e.mode for e in cueing.events]


def _no_limit_acted(res) -> bool:
    """No joint rate, stage end or motor limit acted in any row (the plant clamps the joints at their
    limits, so the rates alone could not tell)."""
    return int(np.bitwise_or.reduce(res.log.data["limit_flags"].astype(int))) == 0


def _platform_accel_rad_s2(res) -> np.ndarray:
    """The platform's body angular acceleration (rad/s^2) from its logged rates, per period."""
    w = np.radians(res.log.array(["p_deg_s", "q_deg_s", "r_deg_s"]))
    return np.linalg.norm(np.diff(w, axis=0), axis=1) / 0.02


# --- the gate ----------------------------------------------------------------------------------


SAMPLE = NetFdmSample(0.14, 0.82, 1000.0, (0.1, 0.05, 1.0), (0.0, 0.0, 0.0), 0.05, 0.0, 60.0, (60.0, 0.0, 3.0), (0.0, 0.0, -9.8))


def _moved(s: NetFdmSample, north_m: float) -> NetFdmSample:
    return replace(s, latitude_rad=s.latitude_rad + north_m / 6_371_000.0)


def test_the_gate_drops_duplicates_reordered_packets_and_other_senders_and_counts_them():
    gate = TelemetryGate()
    # flying north-east-ish (heading 1 rad) at 60 m/s: one packet a metre further along each time
    heading = SAMPLE.euler_rad[2]
    along = lambda d: replace(SAMPLE, latitude_rad=SAMPLE.latitude_rad + d * math.cos(heading) / 6_371_000.0,  # noqa: E731
                              longitude_rad=SAMPLE.longitude_rad + d * math.sin(heading) / (6_371_000.0 * math.cos(SAMPLE.latitude_rad)))
    p = [encode(along(float(d))) for d in range(5)]
    assert gate.offer(p[0], SENDER, 0) is not None and gate.offer(p[2], SENDER, 1) is not None
    assert gate.offer(p[1], SENDER, 2) is None  # behind the newest: arrived late
    assert gate.offer(p[2], SENDER, 3) is None  # the same bytes again
    assert gate.offer(p[3], ("127.0.0.1", 5001), 4) is None  # another sender while the first is live
    assert gate.offer(p[3], SENDER, 5) is not None
    assert gate.counts == {"accepted": 3, "size": 0, "version": 0, "non-finite": 0, "implausible": 0, "duplicate": 1, "reordered": 1, "other-sender": 1}
    gate.release()  # parked: a new sender (a restarted simulator, anywhere) takes over
    assert gate.offer(encode(along(-500.0)), ("127.0.0.1", 5001), 6) is not None and gate.sender_changes == 1
    # an aircraft standing still: order cannot be judged, its packets are taken as they come
    still = TelemetryGate()
    parked = replace(SAMPLE, velocity_body_m_s=(0.0, 0.0, 0.0))
    assert still.offer(encode(_moved(parked, 1.0)), SENDER, 0) is not None and still.offer(encode(parked), SENDER, 1) is not None


def _malformed(rng: np.random.Generator, good: list[bytes]) -> list[tuple[bytes, str]]:
    """Malformed packets of every kind, each with the reason the gate must give (a duplicate's bytes
    are left empty: it repeats the packet before it)."""
    out: list[tuple[bytes, str]] = []
    fields = list(LAYOUT.unpack(good[0]))
    for k in range(40):
        out.append((rng.bytes(int(rng.integers(0, 2 * SIZE))) if k % 2 else good[k][: int(rng.integers(0, SIZE))], "size"))
    for _ in range(30):
        out.append((struct.pack("!I", int(rng.integers(0, 2**32 - 1)) | 1) + good[0][4:], "version"))  # odd: never 24
    for k in range(60):
        f = list(fields)
        f[2 + k % 23] = [math.nan, math.inf, -math.inf][k % 3]
        out.append((LAYOUT.pack(*f), "non-finite"))
    for k in range(40):
        f = list(fields)
        i, v = [(6, 20.0), (11, 500.0), (22, 1e6), (3, 3.0), (4, 1e8)][k % 5]  # roll 20 rad, phidot 500 rad/s, 1e6 ft/s^2, latitude 3 rad, 1e8 m
        f[i] = v * (1 if k % 2 else -1)
        out.append((LAYOUT.pack(*f), "implausible"))
    out += [(b"", "duplicate")] * 30  # the packet just before it again (filled in where it is sent)
    return out


def test_fuzz_two_hundred_malformed_packets_in_a_flight_none_crashes_or_moves_the_platform_past_its_limits(slow_roll):
    tr, _, _ = slow_roll
    rng = np.random.default_rng(7)
    good = _datagrams(tr, 60.0)[:900]  # 14 s of flight
    bad = _malformed(rng, [d for _, d, _ in good])
    assert len(bad) >= 200
    script = list(good)
    for j, (data, why) in enumerate(bad):  # spread over the flight
        t, before, _ = good[60 + 4 * j]
        script.append((t + 1_000_000, before if why == "duplicate" else data, SENDER))
    other = [(t + 500_000, d, ("10.0.0.9", 5500)) for t, d, _ in good[100:140]]  # a second sender mid-run
    res, cueing = _fly_live(script + other, 16.0)
    expect = {r: sum(1 for _, why in bad if why == r) for r in DROP_REASONS} | {"other-sender": len(other)}
    assert {r: res.telemetry[r] for r in DROP_REASONS} == expect
    assert res.telemetry["accepted"] == len(good)
    assert np.all(np.isfinite(res.log.array(["ref_qw", "ref_qx", "u1", "u4", "att_err_deg"])))
    assert _no_limit_acted(res)
    assert Mode.HOLD not in _modes(cueing)  # the bad packets never interrupted the good stream


@pytest.mark.parametrize("rate_hz", [60.0, 240.0])
def test_a_streamed_flight_is_tracked_within_1_5x_of_the_offline_fly_over_seeds(slow_roll, rate_hz):
    tr, duration, offline = slow_roll
    ratios = []
    for seed in (0, 1, 2):
        res, cueing = _fly_live(_datagrams(tr, rate_hz), duration + LEAD_S + 0.5, seed=seed)
        assert _modes(cueing)[:2] == [Mode.RESUMING, Mode.LIVE]
        ratios.append(float(res.log.data["att_err_deg"].max()) / offline[seed])
    assert max(ratios) <= 1.5, f"live e_Max / offline e_Max per seed: {ratios}"


def test_a_slow_sender_is_followed_too(slow_roll):
    """20 Hz: a step of the aircraft's rate reaches the reference up to 50 ms late (the offline run
    interpolates and sees it coming): e_Max is larger, the motion still follows."""
    tr, duration, offline = slow_roll
    res, cueing = _fly_live(_datagrams(tr, 20.0), duration + LEAD_S + 0.5)
    assert [e.mode for e in cueing.events if e.t_s < duration + LEAD_S] == [Mode.RESUMING, Mode.LIVE]
    assert float(res.log.data["att_err_deg"].max()) < 4.0 * offline[0]
    cue_gap = res.log.data["cue_gap_deg"]
    live = res.log.data["time_s"] > LEAD_S + 3.0
    assert np.nanmax(cue_gap[live & (res.log.data["time_s"] < duration)]) < 5.0


def test_telemetry_loss_holds_then_parks_smoothly_and_resumes_with_a_ramp(slow_roll):
    tr, _, _ = slow_roll
    p = LiveParams()
    res, cueing = _fly_live(_datagrams(tr, 60.0, gaps=[(10.0, 24.0)]), 30.0)  # lost rolled 150 deg at 10 s of flight, back at 24 s
    ev = cueing.events
    assert [e.mode for e in ev] == [Mode.RESUMING, Mode.LIVE, Mode.HOLD, Mode.PARKING, Mode.PARKED, Mode.RESUMING, Mode.LIVE, Mode.PARKING, Mode.PARKED]
    hold, parking, parked, resume = ev[2], ev[3], ev[4], ev[5]
    assert "telemetry lost" in hold.reason and hold.t_s == pytest.approx(LEAD_S + 10.0 + p.loss_timeout_s, abs=0.05)
    assert parking.t_s == pytest.approx(hold.t_s + p.hold_s, abs=0.03)
    d, t = res.log.data, res.log.data["time_s"]
    # parked: level, at the neutral point, at rest
    k = int(np.searchsorted(t, parked.t_s + 0.5))
    assert abs(d["roll_deg"][k]) < 0.5 and abs(d["pitch_deg"][k]) < 0.5 and abs(d["yaw_deg"][k]) < 0.5
    assert np.all(np.abs(res.log.array(["p_deg_s", "q_deg_s", "r_deg_s"])[k]) < 0.5)
    # never a jump: the platform's body acceleration (from its rates) stays within what the wheels give the reference
    around = (t[1:] > hold.t_s - 0.2) & (t[1:] < resume.t_s + 5.0)
    assert float(_platform_accel_rad_s2(res)[around].max()) < 8.0, "the park or the resume jerked the platform"
    ref_w = np.radians(res.log.array(["ref_p_deg_s", "ref_q_deg_s", "ref_r_deg_s"]))
    ramp = (t > resume.t_s) & (t < ev[6].t_s)
    assert float(np.linalg.norm(np.diff(ref_w[ramp], axis=0), axis=1).max()) / 0.02 < 8.0
    assert _no_limit_acted(res)
    assert float(d["att_err_deg"].max()) < 1.0
    assert res.telemetry["accepted"] > 0 and res.stop_reason == "the test's end"


def test_the_platform_waits_at_park_without_telemetry_and_a_park_request_ends_the_run():
    res, cueing = _fly_live([], 2.0)
    assert cueing.events == [] and res.log.rows == 100  # periods 0 .. 1.98 s; the request at 2 s ends it at once (parked already)
    assert np.allclose(res.log.array(["ref_qw", "ref_qx", "ref_qy", "ref_qz"]), [1.0, 0.0, 0.0, 0.0])


def test_a_live_run_log_replays_and_its_telemetry_flies_offline(slow_roll, tmp_path):
    import launch

    tr, _, _ = slow_roll
    res, _ = _fly_live(_datagrams(tr, 60.0)[:600], 13.0)
    path = tmp_path / "live.csv"
    with RunLogWriter(path, {"plant": "sim", "maneuver": "live", "scenario": None, "controller": {"name": "dob-smc"}}) as w:
        for row in res.log.array(list(res.log.data)):
            w.write(row)
        w.close("complete")
    log = read_run_log(path)
    assert log.rows == res.log.rows and np.allclose(log.data["att_err_deg"], res.log.data["att_err_deg"], rtol=1e-6, atol=1e-9)
    assert launch.main(["replay", str(path)]) == 0
    tel = tmp_path / "live.telemetry.csv"
    write_telemetry_csv(tel, res.packets)
    assert launch.main(["replay", str(tel), "--log", str(tmp_path / "offline.csv"), "--uncertainty", "rig"]) == 0
    offline = read_run_log(tmp_path / "offline.csv")
    assert offline.rows > 400 and float(offline.data["att_err_deg"].max()) < 1.0


def _stepped(datagrams, at_s, roll_rad):
    """The stream with the aircraft's roll stepped by roll_rad from at_s (s of flight) on."""
    from smp_flightsim.live.netfdm import decode

    out = []
    for t, data, sender in datagrams:
        if t >= round((at_s + LEAD_S) * 1e9):
            s = decode(data)
            data = encode(replace(s, euler_rad=(math.remainder(s.euler_rad[0] + roll_rad, 2 * math.pi), *s.euler_rad[1:])))
        out.append((t, data, sender))
    return out


def test_an_attitude_that_jumps_is_blended_to_not_followed_in_a_step(slow_roll):
    """A simulator's reset or trim, or bad data that passes the gate: the aircraft's roll steps by 30 deg."""
    tr, _, _ = slow_roll
    res, cueing = _fly_live(_stepped(_datagrams(tr, 60.0)[:900], 8.0, math.radians(30.0)), 13.0)
    jump = next(e for e in cueing.events if "jumped" in e.reason)
    assert jump.mode == Mode.RESUMING and jump.t_s == pytest.approx(LEAD_S + 8.0, abs=0.05) and "30.0 deg" in jump.reason
    assert [e.mode for e in cueing.events][:4] == [Mode.RESUMING, Mode.LIVE, Mode.RESUMING, Mode.LIVE]
    assert _no_limit_acted(res) and float(_platform_accel_rad_s2(res).max()) < 8.0
    t = res.log.data["time_s"]
    after = t > cueing.events[3].t_s
    assert float(res.log.data["att_err_deg"][after].max()) < 0.5  # following the aircraft (stepped) again


def test_the_rotation_stage_itself_never_steps_with_the_aircrafts_attitude():
    """Defence in depth, offline too (an outside flight log with a glitch): a locked stage whose
    aircraft steps by 30 deg unlocks and goes after it within its limits."""
    from cueing.rotation import FeasibilityParams, FeasibleRotation, RotationState
    from smp_flightsim.closedloop.platform import rotation_capability
    from smp_flightsim.model.plant import neutral_pose

    n = 200
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    quat[100:] = [math.cos(math.radians(15.0)), math.sin(math.radians(15.0)), 0.0, 0.0]  # a 30 deg roll step
    mech = MechanicalParams()
    cap = rotation_capability(mech, np.tile(neutral_pose(mech)[0:3], (n, 1)), np.zeros((n, 3)))
    res = FeasibleRotation(FeasibilityParams(), 0.02).run(RotationState(), quat, np.zeros((n, 3)), np.zeros((n, 3)), cap)
    assert not res.locked[100] and res.locked[:100].all() and res.locked[-1]
    steps = np.degrees([2.0 * math.acos(min(1.0, abs(float(a @ b)))) for a, b in zip(res.quat[:-1], res.quat[1:])])
    assert steps.max() < 1.0 and np.degrees(res.gap_rad[-1]) < 0.1


def test_a_park_after_the_aircraft_outran_the_platform_ends_only_at_the_park_pose():
    """The fighter roll (faster than the platform turns): a park requested mid-roll ends when the
    reference, not only its input, is level and still."""
    spec = FlightSpec(resolve("fighter-roll"))
    tr = prepare(spec)[0]
    res, cueing = _fly_live(_datagrams(tr, 60.0), LEAD_S + 4.0)
    parked = cueing.events[-1]
    assert parked.mode == Mode.PARKED and cueing.finished
    d = res.log.data
    k = int(np.searchsorted(d["time_s"], parked.t_s))
    q = res.log.array(["ref_qw", "ref_qx", "ref_qy", "ref_qz"])[k]
    assert np.degrees(2.0 * math.acos(min(1.0, abs(q[0])))) <= 0.5
    assert np.all(np.abs(res.log.array(["ref_p_deg_s", "ref_q_deg_s", "ref_r_deg_s"])[k]) <= 0.5)
    assert _no_limit_acted(res)


def test_bursts_of_packets_read_together_do_not_blow_up_the_acceleration_estimate():
    from smp_flightsim.live.cueing import AircraftTrack

    track = AircraftTrack(LiveParams())
    q = np.array([1.0, 0.0, 0.0, 0.0])
    for k in range(30):  # a steady 60 Hz roll at 10 deg/s^2
        track.update(k / 60.0, q, np.array([math.radians(10.0) * k / 60.0, 0.0, 0.0]), np.zeros(3))
    for j in range(60):  # a stall: 60 packets read within 60 us
        k = 30 + j
        track.update(0.5 + 0.5 + j * 1e-6, q, np.array([math.radians(10.0) * k / 60.0, 0.0, 0.0]), np.zeros(3))
        assert float(np.linalg.norm(track.at(1.0 + j * 1e-6).accel)) <= LiveParams().accel_max_rad_s2
    assert track.period_s() == pytest.approx(1 / 60.0, rel=0.05)


def test_a_park_request_before_the_first_period_ends_the_run_without_a_row():
    res, cueing = _fly_live([], 0.0)
    assert res.log.rows == 0 and cueing.finished
