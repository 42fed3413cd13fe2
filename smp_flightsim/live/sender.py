"""A net-FDM sender made from a flight trajectory: the packets a simulator flying it would send
(for tests, the bench and trying `launch.py live` without a simulator)."""

from __future__ import annotations

import math

import numpy as np

from aircraft.trajectory import FlightTrajectory
from smp_flightsim.geometry import attitude as att
from smp_flightsim.live.netfdm import NetFdmSample
from smp_flightsim.live.telemetry import EARTH_RADIUS_M

LATITUDE0_RAD, LONGITUDE0_RAD = math.radians(47.0), math.radians(8.0)


def netfdm_samples(tr: FlightTrajectory, rate_hz: float) -> list[tuple[float, NetFdmSample]]:
    """(time s, sample) every 1 / rate_hz s of the trajectory (interpolated; the attitude by slerp)
    as a net-FDM sender would fill them: ZYX Euler angles and their rates, geodetic position from
    the NED track about (47 N, 8 E), body velocity, specific force at the pilot."""
    from smp_flightsim.closedloop.flight import slerp

    t = np.arange(0.0, tr.time_s[-1], 1.0 / rate_hz)
    quat = slerp(t, tr.time_s, tr.quaternion_wxyz)
    lin = lambda a: np.column_stack([np.interp(t, tr.time_s, a[:, i]) for i in range(a.shape[1])])  # noqa: E731
    pos, vel, pqr, force = lin(tr.position_ned_m), lin(tr.velocity_ned_m_s), lin(tr.body_rates_rad_s), lin(tr.specific_force_body_m_s2)
    alpha, beta, airspeed = (np.interp(t, tr.time_s, a) for a in (tr.alpha_rad, tr.beta_rad, tr.airspeed_m_s))
    out: list[tuple[float, NetFdmSample]] = []
    near, e, eta_dot, v_body = np.zeros(3), np.empty(3), np.empty(3), np.empty(3)
    for k in range(len(t)):
        att.euler_into(quat[k], near, e)
        near[:] = e
        att.euler_rates_from_body_into(e[0], e[1], pqr[k], eta_dot)
        att.rotate_inv_into(quat[k], vel[k], v_body)
        wrap = lambda a: math.remainder(a, 2.0 * math.pi)  # noqa: E731  # a sender's angles are wrapped
        s = NetFdmSample(LONGITUDE0_RAD + pos[k, 1] / (EARTH_RADIUS_M * math.cos(LATITUDE0_RAD)), LATITUDE0_RAD + pos[k, 0] / EARTH_RADIUS_M,
                         1000.0 - pos[k, 2], (wrap(e[0]), e[1], wrap(e[2])), tuple(eta_dot), float(alpha[k]), float(beta[k]),
                         float(airspeed[k]), tuple(v_body), tuple(force[k]))  # type: ignore[arg-type]  # fmt: skip
        out.append((float(t[k]), s))
    return out


def sine_roll_samples(seconds: float, rate_hz: float, amplitude_deg: float, frequency_hz: float, speed_m_s: float = 60.0) -> list[tuple[float, NetFdmSample]]:
    """An aircraft rolling amplitude sin(2 pi f t) in wings-level-on-average flight north at
    speed_m_s (no turn, no climb: the specific force is gravity's, -g R^T e_down), every 1 / rate_hz s."""
    from scipy.spatial.transform import Rotation

    out = []
    w, a = 2 * math.pi * frequency_hz, math.radians(amplitude_deg)
    for k in range(int(seconds * rate_hz)):
        t = k / rate_hz
        phi, phid = a * math.sin(w * t), a * w * math.cos(w * t)
        f = -9.80665 * Rotation.from_euler("ZYX", [0.0, 0.0, phi]).inv().apply([0.0, 0.0, 1.0])
        lat = LATITUDE0_RAD + speed_m_s * t / EARTH_RADIUS_M
        out.append((t, NetFdmSample(LONGITUDE0_RAD, lat, 1000.0, (phi, 0.0, 0.0), (phid, 0.0, 0.0), 0.0, 0.0, speed_m_s, (speed_m_s, 0.0, 0.0),
                                    tuple(f))))  # type: ignore[arg-type]  # fmt: skip
    return out


def send_realtime(samples: list[tuple[float, NetFdmSample]], address: tuple[str, int], start_ns: int) -> list[int]:
    """Send each sample's packet over UDP to address at start_ns + its time (monotonic clock);
    the send times (ns)."""
    import socket
    import time

    from smp_flightsim.live.netfdm import encode

    sent: list[int] = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        for t, s in samples:
            due = start_ns + round(t * 1e9)
            while (left := due - time.monotonic_ns()) > 0:
                time.sleep(left * 1e-9)
            sent.append(time.monotonic_ns())
            sock.sendto(encode(s), address)
    return sent
