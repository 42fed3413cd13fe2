"""The UDP protocol's codec: round trips in both versions, the v1 edge (Euler angles -> quaternion),
rejection of damaged or foreign packets, Eq. (13)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from smp_flightsim.geometry import attitude as att
from smp_flightsim.hardware import protocol as p
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.sensors import SensorParams, quantise, sensor_kernel

CMD = p.Command(41, 123_456_789, p.Mode.ENABLE, (1.5, -2.0, 0.0, 100.0, -50.0, 3.25))
QUAT = tuple(Rotation.from_euler("ZYX", [3.0, -0.2, 0.1]).as_quat(scalar_first=True))  # yaw, pitch, roll
FB = p.Feedback(7, 41, p.DriveStatus.ENABLED | p.DriveStatus.STAGE2_LIMIT, 987_654_321, (1, -2, 3, 400000, -5, 6), QUAT, (0.01, 0.02, -0.03))


def _feedback_packet(version: int, ahrs: list[float]) -> bytes:
    return p.seal(p._FEEDBACK[version].pack(p.FEEDBACK_MAGIC, version, 1, 1, 0, 0, *[0] * 6, *ahrs))


def test_sizes_match_the_document():
    assert p.COMMAND_SIZE == 48 and p.FEEDBACK_SIZE == {1: 100, 2: 104}


def test_round_trips_in_both_versions():
    assert p.decode_command(p.encode_command(CMD)) == CMD and CMD.version == 2
    v1 = p.Command(41, 123_456_789, p.Mode.ENABLE, CMD.motor_rates_rad_s, version=1)
    assert p.decode_command(p.encode_command(v1), versions=(1,)) == v1
    for version in (2, 1):
        back = p.decode_feedback(p.encode_feedback(p.Feedback(*[getattr(FB, f) for f in ("sequence", "last_command_sequence", "status",
                                 "time_ns", "encoder_counts", "quaternion", "body_rates_rad_s")], version)))  # fmt: skip
        assert back.version == version and back.encoder_counts == FB.encoder_counts and back.status == FB.status
        assert att.geodesic(np.array(back.quaternion), np.array(FB.quaternion)) < 1e-6  # f32 on the wire
        np.testing.assert_allclose(back.body_rates_rad_s, FB.body_rates_rad_s, rtol=1e-7)


def test_v1_euler_angles_become_the_quaternion_at_the_edge():
    roll, pitch, yaw = 0.1, -0.2, 3.0
    fb = p.decode_feedback(_feedback_packet(1, [roll, pitch, yaw, 0.0, 0.0, 0.0]))
    expected = Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_quat(scalar_first=True)  # R = Rz Ry Rx
    assert fb.version == 1 and att.geodesic(np.array(fb.quaternion), expected) < 1e-6


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(lambda v: 0.1 < np.linalg.norm(v)))
def test_any_attitude_survives_a_v1_round_trip(v):
    q = np.array(v) / np.linalg.norm(v)
    fb = p.Feedback(1, 0, p.DriveStatus(0), 0, (0,) * 6, tuple(q), (0.0, 0.0, 0.0), version=1)  # type: ignore[arg-type]
    assert att.geodesic(np.array(p.decode_feedback(p.encode_feedback(fb)).quaternion), q) < 2e-6


@settings(max_examples=200, deadline=None)
@given(st.integers(0, p.COMMAND_SIZE * 8 - 1), st.integers(0, p.FEEDBACK_SIZE[2] * 8 - 1))
def test_any_single_bit_flip_is_rejected(bit, fb_bit):
    raw = bytearray(p.encode_command(CMD))
    raw[bit // 8] ^= 1 << (bit % 8)
    with pytest.raises(p.ProtocolError):
        p.decode_command(bytes(raw))
    raw = bytearray(p.encode_feedback(FB))
    raw[fb_bit // 8] ^= 1 << (fb_bit % 8)
    with pytest.raises(p.ProtocolError):
        p.decode_feedback(bytes(raw))


@pytest.mark.parametrize(
    ("packet", "versions", "message"),
    [
        (p.encode_command(CMD)[:-1], (2,), "47 bytes"),
        (p.encode_feedback(FB), (2,), "104 bytes"),
        (p.seal(p._COMMAND.pack(p.COMMAND_MAGIC, 3, 2, 0, 1, 0, *[0.0] * 6)), (2,), "unsupported version 3"),
        (p.encode_command(p.Command(1, 0, p.Mode.STOP, (0.0,) * 6, version=1)), (2,), "unsupported version 1 \\(this side speaks 2\\)"),
        (p.encode_command(CMD), (1,), "unsupported version 2"),
        (p.seal(p._COMMAND.pack(0xDEADBEEF, 2, 2, 0, 1, 0, *[0.0] * 6)), (2,), "bad magic"),
        (p.seal(p._COMMAND.pack(p.COMMAND_MAGIC, 2, 9, 0, 1, 0, *[0.0] * 6)), (2,), "unknown mode"),
        (p.seal(p._COMMAND.pack(p.COMMAND_MAGIC, 2, 2, 0, 1, 0, math.nan, 0, 0, 0, 0, 0)), (2,), "non-finite"),
    ],
)
def test_bad_commands_are_rejected(packet, versions, message):
    with pytest.raises(p.ProtocolError, match=message):
        p.decode_command(packet, versions)


@pytest.mark.parametrize(
    ("packet", "reason", "message"),
    [
        (_feedback_packet(2, [1.002, 0.0, 0.0, 0.0, 0, 0, 0]), "value", "norm 1.002, not unit"),
        (_feedback_packet(2, [0.0, 0.0, 0.0, 0.0, 0, 0, 0]), "value", "not unit"),
        (_feedback_packet(2, [math.nan, 0.0, 0.0, 0.0, 0, 0, 0]), "value", "non-finite"),
        (_feedback_packet(2, [1.0, 0.0, 0.0, 0.0, 0, math.inf, 0]), "value", "non-finite"),
        (_feedback_packet(1, [0.0, math.nan, 0.0, 0, 0, 0]), "value", "non-finite"),
        (_feedback_packet(2, [1.0, 0, 0, 0, 0, 0, 0])[:99], "size", "99 bytes, expected 100 or 104"),
        (p.seal(p._FEEDBACK[1].pack(p.FEEDBACK_MAGIC, 2, 1, 1, 0, 0, *[0] * 6, *[0.0] * 6)), "size", "100 bytes, expected 104 for version 2"),
    ],
)
def test_bad_feedback_is_rejected_with_its_reason(packet, reason, message):
    with pytest.raises(p.ProtocolError, match=message) as exc:
        p.decode_feedback(packet)
    assert exc.value.reason == reason


def test_a_quaternion_within_the_tolerance_is_accepted_as_sent():
    fb = p.decode_feedback(_feedback_packet(2, [1.0, 0.0, 0.0, 0.04, 0, 0, 0]))  # norm 1.0008
    assert fb.quaternion[3] == pytest.approx(0.04)  # the receiver's FeedbackFilter normalises


def test_a_link_locked_on_one_version_drops_the_other():
    with pytest.raises(p.ProtocolError, match="unsupported version 1") as exc:
        p.decode_feedback(_feedback_packet(1, [0.0] * 6), versions=(2,))
    assert exc.value.reason == "version"


def test_eq13_and_encoder_conversions():
    mech = MechanicalParams()
    rates = p.motor_rates(np.array([0.5, 0.5, 0.5, math.radians(600)] * 1 + [0.0, 0.0]), mech)
    assert rates[0] == pytest.approx(2 * math.pi * 100)  # 0.5 m/s through a 5 mm lead: 100 rev/s = 6000 rpm
    assert rates[3] == pytest.approx(math.radians(600) * 60)  # 600 deg/s at the wheel: 6000 rpm at the motor
    q = np.array([0.4, 0.5, 0.6, 1.0, -2.0, 30.0])
    counts = p.counts_from_joints(q, mech)
    # the plant's encoder model quantises to the same counts
    sk = sensor_kernel(SensorParams(), mech, 0.001)
    np.testing.assert_allclose(p.joints_from_counts(counts, mech), quantise(sk, q), atol=1e-15)
