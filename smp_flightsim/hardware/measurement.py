"""What the controller sees on the rig: feedback packets turned into a `Measurement`.

The same sensor stage as the simulated plant (`model.sensors`), fed by the wire instead:
- encoder counts -> joint positions (`protocol.joints_from_counts`); joint rates by the backward
  difference between consecutive packets over the target's time stamps; both through the 30 Hz
  first-order low-pass, discretised exactly for each packet interval;
- the AHRS fields are the AHRS's output (the target filters them as the simulated AHRS does):
  the attitude quaternion (body -> base), normalised here and made sign-continuous from packet
  to packet (q and -q are one attitude; the controllers' hysteresis needs the sequence to keep
  its side), and the body rates;
- pose (7,) and twist (6,) from those by `assemble_measurement`, exactly as in simulation.
"""

from __future__ import annotations

import numpy as np

from smp_flightsim.control.interface import Measurement
from smp_flightsim.geometry import attitude as att
from smp_flightsim.hardware.protocol import Feedback, joints_from_counts
from smp_flightsim.model.kinematics import geometry
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.sensors import SensorParams, assemble_measurement, lowpass_alpha


class FeedbackFilter:
    """The sensor stage on the outer-loop side; `update` with each valid packet, then `measure`."""

    def __init__(self, mech: MechanicalParams = MechanicalParams(), sensors: SensorParams = SensorParams()) -> None:
        self._mech = mech
        self._geo = geometry(mech)
        self._cutoff = sensors.lowpass_hz
        self.q = np.zeros(6)
        self.qd = np.zeros(6)
        self._q_prev = np.zeros(6)
        self._t_prev_ns: int | None = None
        self.imu = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # quaternion (sign-continuous), p, q, r
        self.last: Feedback | None = None

    def update(self, fb: Feedback) -> None:
        q = joints_from_counts(np.asarray(fb.encoder_counts), self._mech)
        quat = np.array(fb.quaternion, dtype=np.float64)
        att.normalize(quat)
        if self._t_prev_ns is None:
            self.q[:] = q
            self.qd[:] = 0.0
        else:
            dt = (fb.time_ns - self._t_prev_ns) * 1e-9
            if dt > 0:
                a = lowpass_alpha(self._cutoff, dt)
                self.q += a * (q - self.q)
                self.qd += a * ((q - self._q_prev) / dt - self.qd)
            if float(np.dot(quat, self.imu[0:4])) < 0.0:
                quat = -quat
        self.imu[0:4] = quat
        self.imu[4:7] = fb.body_rates_rad_s
        self._q_prev = q
        self._t_prev_ns = fb.time_ns
        self.last = fb

    def measure(self, time_s: float, limit_flags: int) -> Measurement:
        """The controller's measurement from the packets so far (call after the first `update`):
        pose (7,) [P0, quaternion], twist (6,) [P0_dot, body rates]."""
        pose, rate = np.empty(7), np.empty(6)
        assemble_measurement(self._geo, self.q, self.qd, self.imu, pose, rate)
        return Measurement(time_s, pose, rate, self.q.copy(), self.qd.copy(), limit_flags)
