"""The net-FDM codec (smp_flightsim.live.netfdm): round trip, a real JSBSim as the sender, and
malformed packets always dropped with a reason."""

from __future__ import annotations

import math
import os
import shutil
import socket
import struct
import subprocess
import time

import jsbsim
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from smp_flightsim.live.netfdm import LAYOUT, SIZE, VERSION, NetFdmSample, PacketError, decode, encode

SAMPLE = NetFdmSample(0.1, 0.7, 1234.5, (0.3, -0.2, 2.0), (0.05, -0.02, 0.1), 0.04, -0.01, 60.0, (60.0, -1.0, 3.0), (1.5, -0.3, -9.6))


def test_a_packet_round_trips_to_float32_and_gives_the_attitude_and_body_rates():
    data = encode(SAMPLE)
    assert len(data) == SIZE == 408 and struct.unpack("!I", data[:4])[0] == VERSION
    back = decode(data)
    assert back.altitude_m == SAMPLE.altitude_m and back.latitude_rad == SAMPLE.latitude_rad  # doubles
    np.testing.assert_allclose(back.euler_rad, SAMPLE.euler_rad, rtol=1e-7)  # floats
    np.testing.assert_allclose(back.specific_force_body_m_s2, SAMPLE.specific_force_body_m_s2, rtol=1e-6)
    assert back.airspeed_cas_m_s == pytest.approx(60.0, rel=1e-6)
    r = Rotation.from_quat(back.quaternion(), scalar_first=True)
    assert r.approx_equal(Rotation.from_euler("ZYX", back.euler_rad[::-1]), atol=1e-12)
    phi, theta, _ = back.euler_rad
    d_phi, d_theta, d_psi = back.euler_rates_rad_s
    expected = [d_phi - d_psi * math.sin(theta), d_theta * math.cos(phi) + d_psi * math.sin(phi) * math.cos(theta),
                -d_theta * math.sin(phi) + d_psi * math.cos(phi) * math.cos(theta)]  # fmt: skip
    np.testing.assert_allclose(back.body_rates_rad_s(), expected, rtol=1e-12)


def _with(index: int, value: float) -> bytes:
    fields = list(LAYOUT.unpack(encode(SAMPLE)))
    fields[index] = value
    return LAYOUT.pack(*fields)


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"", "size"),
        (encode(SAMPLE)[:-1], "size"),
        (encode(SAMPLE) + b"\0", "size"),
        (struct.pack("!I", 25) + encode(SAMPLE)[4:], "version"),
        (_with(6, math.nan), "non-finite"),
        (_with(4, math.inf), "non-finite"),
        (_with(11, 1e9), "implausible"),
        (_with(3, 2.0), "implausible"),  # a latitude beyond the pole
    ],
)
def test_bad_packets_are_dropped_with_their_reason(data, reason):
    with pytest.raises(PacketError) as err:
        decode(data)
    assert err.value.reason == reason


@settings(max_examples=300, deadline=None)
@given(st.binary(min_size=0, max_size=500) | st.binary(min_size=SIZE, max_size=SIZE) | st.builds(
    lambda body: struct.pack("!I", VERSION) + body, st.binary(min_size=SIZE - 4, max_size=SIZE - 4)))  # fmt: skip
def test_fuzzed_datagrams_decode_or_are_dropped_never_crash(data):
    try:
        s = decode(data)
    except PacketError as exc:
        assert exc.reason in ("size", "version", "non-finite", "implausible")
        return
    assert all(math.isfinite(x) for x in (*s.euler_rad, *s.euler_rates_rad_s, *s.specific_force_body_m_s2, s.altitude_m))
    assert np.all(np.isfinite(s.quaternion())) and np.all(np.isfinite(s.body_rates_rad_s()))


@pytest.mark.realtime
@pytest.mark.skipif(shutil.which("jsbsim") is None, reason="the jsbsim console script is not installed")
def test_a_real_jsbsim_streams_packets_that_decode(tmp_path):
    """JSBSim's own FLIGHTGEAR output in real time (docs/live.md, JSBSim streams net-FDM in real time): every datagram decodes, at about the
    directive's rate, and the c172's attitude and height are plausible."""
    root = jsbsim.get_default_root_dir()
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        sock.settimeout(0.5)
        port = sock.getsockname()[1]
        directive = tmp_path / "out.xml"
        directive.write_text(f'<output name="127.0.0.1" type="FLIGHTGEAR" protocol="UDP" port="{port}" rate="50">'
                             '<time type="simulation" resolution="1e-3"/></output>\n')  # fmt: skip
        proc = subprocess.Popen(["jsbsim", "--root", root, "--realtime", f"--logdirectivefile={directive}", "--end=2",
                                 os.path.join(root, "scripts", "c1722.xml")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # fmt: skip
        samples, bad, start = [], [], time.monotonic()
        try:
            while time.monotonic() - start < 30.0 and (proc.poll() is None or not samples):
                try:
                    data, _ = sock.recvfrom(2048)
                except TimeoutError:
                    continue
                try:
                    samples.append(decode(data))
                except PacketError as exc:
                    bad.append(exc.reason)
        finally:
            proc.kill()
            proc.wait()
    assert not bad and len(samples) >= 50  # 2 s at 50 Hz (100), less whatever came before the socket listened
    s = samples[-1]
    assert -math.radians(60) < s.euler_rad[1] < math.radians(60) and 0.0 < s.altitude_m < 5000.0
    assert 5.0 < np.linalg.norm(s.specific_force_body_m_s2) < 20.0  # about 1 g at the pilot
