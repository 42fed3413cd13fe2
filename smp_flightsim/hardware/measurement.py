"""What the controller sees on the rig: feedback packets turned into a `Measurement`.

The same sensor stage as the simulated plant (`model.sensors`), fed by the wire instead:
- encoder counts -> joint positions (`protocol.joints_from_counts`); joint rates by the backward
  difference between consecutive packets over the target's time stamps; both through the 30 Hz
  first-order low-pass, discretised exactly for each packet interval;
- the AHRS fields are the AHRS's output (the target filters them as the simulated AHRS does);
  its yaw, wrapped to +/-pi on the wire, is unwrapped here. The first packet's yaw is put on
  the branch nearest `yaw_near_rad` (the reference's start heading), so an unlimited-yaw rig
  that was left at +/-180 deg does not turn a whole revolution;
- pose and Euler rates from those by `assemble_measurement`, exactly as in simulation.
"""

from __future__ import annotations

import math

import numpy as np

from smp_flightsim.control.interface import Measurement
from smp_flightsim.hardware.protocol import Feedback, joints_from_counts
from smp_flightsim.model.kinematics import geometry
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.sensors import SensorParams, assemble_measurement, lowpass_alpha

_TWO_PI = 2.0 * math.pi


def wrap_pi(angle: float) -> float:
    """angle in [-pi, pi)."""
    return (angle + math.pi) % _TWO_PI - math.pi


class FeedbackFilter:
    """The sensor stage on the outer-loop side; `update` with each valid packet, then `measure`."""

    def __init__(self, mech: MechanicalParams = MechanicalParams(), sensors: SensorParams = SensorParams(), yaw_near_rad: float = 0.0) -> None:
        self._mech = mech
        self._geo = geometry(mech)
        self._cutoff = sensors.lowpass_hz
        self._yaw_near = yaw_near_rad
        self.q = np.zeros(6)
        self.qd = np.zeros(6)
        self._q_prev = np.zeros(6)
        self._t_prev_ns: int | None = None
        self.imu = np.zeros(6)  # phi, theta, psi (unwrapped), p, q, r
        self.last: Feedback | None = None

    def update(self, fb: Feedback) -> None:
        q = joints_from_counts(np.asarray(fb.encoder_counts))
        yaw = fb.euler_rad[2]
        if self._t_prev_ns is None:
            self.q[:] = q
            self.qd[:] = 0.0
            psi = self._yaw_near + wrap_pi(yaw - self._yaw_near)
        else:
            dt = (fb.time_ns - self._t_prev_ns) * 1e-9
            if dt > 0:
                a = lowpass_alpha(self._cutoff, dt)
                self.q += a * (q - self.q)
                self.qd += a * ((q - self._q_prev) / dt - self.qd)
            psi = self.imu[2] + wrap_pi(yaw - self.imu[2])
        self.imu[:] = (fb.euler_rad[0], fb.euler_rad[1], psi, *fb.body_rates_rad_s)
        self._q_prev = q
        self._t_prev_ns = fb.time_ns
        self.last = fb

    def measure(self, time_s: float, limit_flags: int) -> Measurement:
        """The controller's measurement from the packets so far (call after the first `update`)."""
        pose, rate = np.empty(6), np.empty(6)
        assemble_measurement(self._geo, self.q, self.qd, self.imu, pose, rate)
        return Measurement(time_s, pose, rate, self.q.copy(), self.qd.copy(), limit_flags)
