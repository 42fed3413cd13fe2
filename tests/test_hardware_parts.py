"""The hardware link's parts without a clock: safety layer, force -> velocity, sensor stage,
endpoint filtering (over UDP and in memory), the approach on SO(3), the v1 refusal, and the
emulated target's modes, versions and watchdog."""

import math
import socket
import time

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smp_flightsim.closedloop.reference import from_euler
from smp_flightsim.geometry import attitude as att
from smp_flightsim.hardware import protocol as p
from smp_flightsim.hardware.config import HardwareConfig
from smp_flightsim.hardware.emulator import EmulatorParams, Faults, LossyChannel, RigEmulator
from smp_flightsim.hardware.endpoint import Endpoint, parse_address
from smp_flightsim.hardware.link import Approach, v1_refusal
from smp_flightsim.hardware.lockstep import LockstepClock, socket_pair
from smp_flightsim.hardware.measurement import FeedbackFilter
from smp_flightsim.hardware.safety import SafetyLimiter, SafetyParams, UnsafeCommand, Watchdog
from smp_flightsim.hardware.setpoints import VelocityIntegrator
from smp_flightsim.model.dynamics import inertia, inverse_dynamics
from smp_flightsim.model.kinematics import geometry, jacobian, stage_positions
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import LimitFlag, PlantParams, neutral_pose

MECH = MechanicalParams()
DT = 0.02
MID = 0.5 * (MECH.stage_min_m + MECH.stage_max_m)


def test_rates_and_accelerations_are_limited():
    lim = SafetyLimiter(SafetyParams())
    q = np.array([MID] * 3 + [0.0] * 3)
    out, flags = lim.limit(q, np.array([9.0, 0.0, 0.0, 0.0, 0.0, -99.0]), DT)
    amax = MECH.joint_accel_limits()
    np.testing.assert_allclose(out, [amax[0] * DT, 0, 0, 0, 0, -amax[5] * DT])
    assert flags & LimitFlag.STAGE1_RATE and flags & LimitFlag.WHEEL3_RATE and not flags & LimitFlag.STAGE2_RATE
    for _ in range(50):
        out, _ = lim.limit(q, np.array([9.0, 0, 0, 0, 0, -99.0]), DT)
    np.testing.assert_allclose(out[[0, 5]], MECH.joint_rate_limits()[[0, 5]] * [1, -1])


def test_a_stage_driven_at_the_end_stop_brakes_before_the_soft_limit():
    params = SafetyParams()
    lim = SafetyLimiter(params)
    q = np.array([MID] * 3 + [0.0] * 3)
    hit = 0
    for _ in range(200):
        out, flags = lim.limit(q, np.array([0.5, -0.5, 0.0, 0, 0, 0]), DT)
        q[0:3] += out[0:3] * DT
        hit |= flags
        assert params.soft_min_m - 1e-12 <= q[1] and q[0] <= params.soft_max_m + 1e-12
    assert q[0] > params.soft_max_m - 1e-3 and q[1] < params.soft_min_m + 1e-3  # it did get there
    assert hit & LimitFlag.STAGE1_END and hit & LimitFlag.STAGE2_END
    away, _ = lim.limit(q, np.array([-0.01, 0.01, 0, 0, 0, 0]), DT)
    assert away[0] < 0 < away[1]  # away from the limit is allowed


def test_stop_ramp_reaches_zero_within_the_stop_time_from_top_speed():
    params = SafetyParams()
    lim = SafetyLimiter(params, initial_rates=MECH.joint_rate_limits() * [1, -1, 1, -1, 1, -1])
    t = 0.0
    while not lim.stopped:
        prev = lim.last.copy()
        out = lim.stop_ramp(DT)
        assert np.all(np.abs(out - prev) <= MECH.joint_accel_limits() * DT + 1e-12)
        t += DT
    assert t <= params.stop_within_s


def test_non_finite_set_points_never_pass_and_the_watchdog_counts():
    with pytest.raises(UnsafeCommand):
        SafetyLimiter(SafetyParams()).limit(np.full(6, MID), np.array([0, 0, math.nan, 0, 0, 0]), DT)
    w = Watchdog(3)
    assert not w.cycle(False) and not w.cycle(False) and not w.cycle(True)
    assert [w.cycle(False) for _ in range(3)] == [False, False, True]


def _pose(euler_zyx: tuple[float, float, float], offset: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """The neutral pose moved by offset (m), at ZYX Euler angles (roll, pitch, yaw; rad)."""
    pose = neutral_pose(MECH)
    pose[0:3] += offset
    pose[3:7] = Rotation.from_euler("ZYX", euler_zyx[::-1]).as_quat(scalar_first=True)
    return pose


def test_force_becomes_the_velocity_the_model_predicts():
    """u = inverse_dynamics(a) integrates to v + a dt, mapped by J(q, R)^-1 (Eq. 1 in body form)."""
    pose = _pose((0.1, -0.05, 0.3), (0.01, -0.02, 0.0))
    q = np.zeros(6)
    q[0:3] = stage_positions(geometry(MECH), pose[0:3])
    v0 = np.array([0.01, 0.0, -0.02, 0.05, 0.1, -0.2])
    a = np.array([0.3, -0.1, 0.2, 1.0, -0.5, 0.25])
    u = np.empty(6)
    inverse_dynamics(inertia(MECH), a, v0[3:6], u)
    integ = VelocityIntegrator(MECH, v0)
    qd = integ.joint_rates(u, pose, q, DT)
    np.testing.assert_allclose(integ.v_cmd, v0 + a * DT, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(jacobian(geometry(MECH), q, pose[3:7]) @ qd, v0 + a * DT, atol=1e-12)
    integ.project(qd * 0.5)
    np.testing.assert_allclose(integ.v_cmd, 0.5 * (v0 + a * DT), atol=1e-12)


def _feedback(seq: int, t_ns: int, q: np.ndarray, quat=(1.0, 0.0, 0.0, 0.0), version: int = 2) -> p.Feedback:
    counts = tuple(int(c) for c in p.counts_from_joints(q))
    return p.Feedback(seq, 0, p.DriveStatus.ENABLED, t_ns, counts, tuple(quat), (0.0, 0.1, 0.0), version)  # type: ignore[arg-type]


def test_sensor_stage_normalises_keeps_the_quaternion_sign_and_differentiates_counts():
    f = FeedbackFilter()
    q = np.array([MID] * 3 + [0.0] * 3)
    quats = []
    for k in range(200):  # stage 1 at 10 mm/s; pitching at 0.1 rad/s, the sign of every other packet flipped
        q[0] = MID + 0.01 * k * 0.01
        quat = Rotation.from_rotvec([0.0, 0.1 * k * 0.01, 0.0]).as_quat(scalar_first=True) * (1.0005 if k % 3 else 0.9995)
        f.update(_feedback(k + 1, k * 10_000_000, q, quat * (-1) ** k))
        quats.append(f.imu[0:4].copy())
    quats = np.array(quats)
    np.testing.assert_allclose(np.linalg.norm(quats, axis=1), 1.0, atol=1e-15)
    assert np.all(np.einsum("ij,ij->i", quats[1:], quats[:-1]) > 0.99)  # one side all along
    assert f.qd[0] == pytest.approx(0.01, rel=1e-3)
    m = f.measure(2.0, 0)
    assert m.pose.shape == (7,) and m.rate.shape == (6,) and np.all(np.isfinite(m.rate))
    np.testing.assert_array_equal(m.pose[3:7], quats[-1])
    assert m.rate[4] == pytest.approx(0.1) and att.geodesic(m.pose[3:7], np.array([math.cos(0.0995), 0, math.sin(0.0995), 0])) < 1e-9


def test_approach_follows_the_geodesic_with_consistent_rates():
    cfg = HardwareConfig(("127.0.0.1", 1))
    origin, target = _pose((0.3, -0.4, 2.5), (0.02, 0.0, -0.01)), _pose((-0.2, 0.5, -2.9))
    target[3:7] *= -1  # the other sign of the same attitude: the move must end exactly on it
    move = Approach.plan(origin, target, cfg)
    assert move is not None
    angle = att.geodesic(origin[3:7], target[3:7])
    assert np.linalg.norm(move.rotation) == pytest.approx(angle) and angle < math.pi
    assert move.duration_s == pytest.approx(1.875 * max(np.linalg.norm(target[0:3] - origin[0:3]) / cfg.approach_speed_m_s, angle / cfg.approach_rate_rad_s))
    assert att.geodesic(move.at(0.0).pose[3:7], origin[3:7]) < 1e-12
    np.testing.assert_allclose(move.at(move.duration_s).pose, target, atol=1e-12)
    h = 1e-5
    for t in np.linspace(0.1, move.duration_s - 0.1, 7):
        a, b, c = move.at(t - h), move.at(t), move.at(t + h)
        rel, w = np.empty(4), np.empty(3)
        att.conj_mul_into(a.pose[3:7], c.pose[3:7], rel)
        att.log_into(rel, w)
        np.testing.assert_allclose(w / (2 * h), b.rate[3:6], rtol=1e-6, atol=1e-9)  # the body rate of the attitude's path
        np.testing.assert_allclose((c.pose[0:3] - a.pose[0:3]) / (2 * h), b.rate[0:3], rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose((c.rate - a.rate) / (2 * h), b.accel, rtol=1e-5, atol=1e-7)
    assert Approach.plan(origin, origin + [0.004, 0, 0, 0, 0, 0, 0], cfg) is None  # within 5 mm / 0.5 deg: no move


def test_v1_rigs_are_refused_flights_near_the_vertical():
    t = np.arange(200) * DT
    euler = np.zeros((200, 6))
    euler[:, 4] = np.radians(86.0) * np.sin(0.5 * math.pi * t / t[-1])  # up to 86 deg pitch
    pose, rate, accel = from_euler(euler, np.zeros((200, 6)), np.zeros((200, 6)))
    pose[:, 0:3] += neutral_pose(MECH)[0:3]
    why = v1_refusal(pose[:, 3:7], None, DT)
    assert why is not None and "protocol version 1" in why and "pitch 86.0 deg at t = 3.98 s" in why and "\n" not in why
    assert math.degrees(att.EULER_MARGIN_RAD) == pytest.approx(5.0)
    low = pose.copy()
    low[:, 3:7] = from_euler(euler * 84.0 / 86.0, np.zeros((200, 6)), np.zeros((200, 6)))[0][:, 3:7]
    assert v1_refusal(low[:, 3:7], None, DT) is None
    # the approach counts too: from lying on the back (pitch -90) to level
    move = Approach.plan(_pose((0.0, -math.pi / 2, 0.0)), low[0], HardwareConfig(("127.0.0.1", 1)))
    assert "approach" in (v1_refusal(low[:, 3:7], move, DT) or "")
    assert "not known in advance" in (v1_refusal(None, None, DT) or "")  # a live flight


def _sock() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def _drain(ep: Endpoint, expect: int) -> list:
    got: list = []
    for _ in range(200):
        raw = ep.receive_raw()
        got += [ep.accept(d, a) for d, a in raw]
        if len(got) >= expect:
            break
        time.sleep(0.001)
    return got


def test_endpoint_drops_strangers_corruption_and_stale_sequences():
    rig, stranger = _sock(), _sock()
    ep: Endpoint[p.Feedback] = Endpoint(("127.0.0.1", 0), p.decode_feedback, peer=rig.getsockname())
    q = np.array([MID] * 3 + [0.0] * 3)
    good = [p.encode_feedback(_feedback(s, s, q)) for s in (1, 2, 5)]
    bad_crc = bytearray(good[1])
    bad_crc[30] ^= 0x10
    rig.sendto(good[0], ep.address)
    stranger.sendto(good[1], ep.address)  # valid, but not from the rig
    rig.sendto(bytes(bad_crc), ep.address)
    rig.sendto(good[0], ep.address)  # duplicate sequence
    rig.sendto(good[2], ep.address)  # 3 and 4 lost
    rig.sendto(b"\x00" * 10, ep.address)
    got = _drain(ep, 6)
    assert [g.sequence for g in got if g is not None] == [1, 5]
    assert ep.counts["stranger"] == 1 and ep.counts["checksum"] == 1 and ep.counts["sequence"] == 1 and ep.counts["size"] == 1
    assert ep.counts["lost"] == 3 and ep.dropped() == 4
    ep.release_peer()  # a learned peer given up: the next valid sender, at any sequence, is taken
    stranger.sendto(good[0], ep.address)
    assert [g.sequence for g in _drain(ep, 1) if g is not None] == [1] and ep.peer == stranger.getsockname()
    for s in (rig, stranger):
        s.close()
    ep.close()


def test_the_in_memory_transport_stands_in_for_udp():
    a, b = socket_pair()
    ep: Endpoint[p.Feedback] = Endpoint(("127.0.0.1", 0), p.decode_feedback, peer=b.getsockname(), transport=a)
    q = np.array([MID] * 3 + [0.0] * 3)
    assert ep.address == ("memory", 1) and ep.receive_raw() == []
    for s in (1, 2, 2, 4):
        b.sendto(p.encode_feedback(_feedback(s, s, q)), ep.address)
    b.sendto(b"junk", ("memory", 9))  # nobody there: lost, as on UDP
    assert [f.sequence for f in ep.poll()] == [1, 2, 4] and ep.counts["sequence"] == 1 and ep.counts["lost"] == 1
    ep.send(b"to the rig")
    assert b.recvfrom(2048) == (b"to the rig", ("memory", 1))
    with pytest.raises(BlockingIOError):
        b.recvfrom(2048)
    ep.close()
    b.sendto(b"after close", ("memory", 1))  # lost
    with pytest.raises(BlockingIOError):
        a.recvfrom(2048)


def test_addresses_are_checked():
    assert parse_address("localhost:9870") == ("127.0.0.1", 9870)
    for bad in ("9870", "host:", ":9870", "127.0.0.1:99999", "no-such-host.invalid:1"):
        with pytest.raises(ValueError):
            parse_address(bad)


def _command(seq: int, mode: p.Mode, rates=(0.0,) * 6) -> p.Command:
    return p.Command(seq, 0, mode, tuple(rates))  # type: ignore[arg-type]


def test_emulated_target_modes_and_its_watchdog():
    emu = RigEmulator(EmulatorParams(), ("127.0.0.1", 0))
    factor = MECH.motor_rate_factors()
    emu.apply(_command(1, p.Mode.ENABLE, factor * 0.01))
    assert emu.ignored_while_disabled == 1 and not emu.enabled  # set-points need HOLD first
    emu.apply(_command(2, p.Mode.HOLD))
    emu.apply(_command(3, p.Mode.ENABLE, factor * [0.0, 0.0, 0.0, 0.5, 0.5, 0.5]))
    for _ in range(50):
        emu.step()
    assert emu.status() & p.DriveStatus.ENABLED
    np.testing.assert_allclose(emu.plant.buffers.qd[3:6], 0.5, rtol=0.05)  # the drives follow
    for _ in range(200):  # no command for 200 ms
        emu.step()
    assert emu.watchdog_trips == 1 and emu.status() & p.DriveStatus.WATCHDOG and not emu.enabled
    assert np.all(np.abs(emu.plant.buffers.qd) < 1e-3)
    fb = p.decode_feedback(emu.feedback())
    assert fb.last_command_sequence == 3 and fb.version == 2
    np.testing.assert_allclose(fb.quaternion, emu.plant.buffers.imu[0:4], atol=1e-7)
    emu.apply(_command(4, p.Mode.HOLD))
    assert emu.enabled and not emu.status() & p.DriveStatus.WATCHDOG and emu.enables == 2
    emu.apply(_command(5, p.Mode.STOP))
    emu.step()
    assert not emu.enabled
    emu.close()


def test_an_emulated_rig_speaks_one_protocol_version():
    a, b = socket_pair()
    old = RigEmulator(EmulatorParams(protocol=1), b.getsockname(), transport=b)
    a.sendto(p.encode_command(_command(1, p.Mode.HOLD)), b.getsockname())  # version 2: not understood
    a.sendto(p.encode_command(p.Command(1, 0, p.Mode.HOLD, (0.0,) * 6, version=1)), b.getsockname())
    assert old.run_until(4_000_000)
    assert old.endpoint.counts["version"] == 1 and old.enabled and old.stats()["drive_enables"] == 1
    fb = [p.decode_feedback(a.recvfrom(2048)[0]) for _ in range(1)]
    assert fb[0].version == 1 and fb[0].time_ns == 4_000_000
    assert att.geodesic(np.array(fb[0].quaternion), old.plant.buffers.imu[0:4]) < 1e-6  # through the Euler angles of an old AHRS
    with pytest.raises(ValueError, match="--protocol must be one of 1, 2"):
        EmulatorParams(protocol=3)
    old.close()


def test_the_lockstep_clock_runs_the_emulator_one_period_per_wait():
    a, b = socket_pair()
    emu = RigEmulator(EmulatorParams(), b.getsockname(), transport=b)
    clock = LockstepClock(emu, 20_000_000)
    a.sendto(p.encode_command(_command(1, p.Mode.HOLD)), b.getsockname())
    assert clock.wait() == 1 and clock.now_ns() == 20_000_000 == emu.time_ns and emu.enabled
    got = []
    while True:
        try:
            got.append(p.decode_feedback(a.recvfrom(2048)[0]))
        except BlockingIOError:
            break
    assert [f.time_ns for f in got] == [4_000_000 * k for k in range(1, 6)]  # 250 Hz, the last at the deadline
    assert clock.stats.summary()["periods"] == 1 and clock.stats.missed_deadlines == 0
    with pytest.raises(ValueError, match="whole number of plant steps"):
        LockstepClock(emu, 20_500_000)
    emu.close()


def test_emulated_target_rejects_strangers_and_corrupted_commands():
    emu = RigEmulator(EmulatorParams(), ("127.0.0.1", 0))
    app, stranger = _sock(), _sock()
    app.sendto(p.encode_command(_command(1, p.Mode.HOLD)), emu.endpoint.address)
    stranger.sendto(p.encode_command(_command(2, p.Mode.STOP)), emu.endpoint.address)
    bad = bytearray(p.encode_command(_command(2, p.Mode.STOP)))
    bad[9] ^= 1
    app.sendto(bytes(bad), emu.endpoint.address)
    applied = 0
    for _ in range(200):
        for d, a in emu.endpoint.receive_raw():
            if (c := emu.endpoint.accept(d, a)) is not None:
                emu.apply(c)
                applied += 1
        if emu.endpoint.counts["received"] >= 3:
            break
    assert applied == 1 and emu.enabled  # the stranger's STOP and the damaged one were not obeyed
    assert emu.endpoint.counts["stranger"] == 1 and emu.endpoint.counts["checksum"] == 1
    for s in (app, stranger):
        s.close()
    emu.close()


def test_lossy_channel_is_seeded_and_does_what_it_says():
    def run(seed: int) -> tuple[int, int, list]:
        ch = LossyChannel(Faults(drop=0.1, corrupt=0.05, delay_ms=5, jitter_ms=2), np.random.default_rng(seed))
        for i in range(2000):
            ch.push(bytes(48), ("127.0.0.1", 1), i * 1_000_000)
        out = ch.due(2000 * 1_000_000 + 10_000_000)
        return ch.dropped, ch.corrupted, [d for d, _ in out]

    d1, c1, out1 = run(1)
    assert (d1, c1, out1) == run(1)
    assert 150 < d1 < 250 and 50 < c1 < 150 and len(out1) == 2000 - d1
    assert sum(any(d) for d in out1) == c1
    ch = LossyChannel(Faults(delay_ms=5), np.random.default_rng(0))
    ch.push(b"x", ("127.0.0.1", 1), 0)
    assert ch.due(4_999_999) == [] and ch.due(5_000_000) == [(b"x", ("127.0.0.1", 1))]


def test_emulator_parameters_are_checked():
    for bad in (dict(drop=1.5), dict(corrupt=-0.1), dict(delay_ms=-1), dict(die_after_s=0)):
        with pytest.raises(ValueError):
            Faults(**bad)
    with pytest.raises(ValueError):
        EmulatorParams(PlantParams(), feedback_rate_hz=300.0)


def test_the_emulator_refuses_a_control_delay_its_drive_servo_would_delay():
    from smp_flightsim.model.plant import PlantParams
    from smp_flightsim.model.uncertainty import ControlDelay, preset

    with pytest.raises(ValueError, match="--delay-ms"):
        EmulatorParams(plant=PlantParams(uncertainty=preset("rig") + ControlDelay(delay_s=0.005)))
