"""Cascade PID, Eq. (14), a baseline of the paper.

    w = k1P e - x_dot                      (outer P loop: a rate demand, minus the rate)
    a = k2P w + k2I int(w) + k2D w_dot     (inner PID; w_dot = k1P e_dot - x_ddot, Eq. 14)

Table III's gains cannot be torques (on 77.4 kg m^2 they put the poles near -0.005 +/- 0.1j and
the loop diverges under Fig. 6's disturbance, NOTES.md 1), so by default a is an acceleration
command, u = M_A a + f + g (`output="acceleration"`); `output="torque"` is the literal reading
u = a + g. g is the nominal weight. w_dot is the backward difference of w. Conditional
integration against wind-up.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from smp_flightsim.control.interface import Command, Measurement, ReferenceSample
from smp_flightsim.control.ismc import RateSource, measured_rate
from smp_flightsim.control.model_terms import NominalModel
from smp_flightsim.model.params import MechanicalParams, PidGains

Output = Literal["acceleration", "torque"]


@dataclass(frozen=True)
class PidState:
    integral: np.ndarray  # int(w) dt
    w_prev: np.ndarray


@dataclass(frozen=True)
class CascadePid(NominalModel):
    gains: PidGains = field(default_factory=PidGains)
    output: Output = "acceleration"
    rate_source: RateSource = "sensors"
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "pid"

    def __post_init__(self) -> None:
        if self.output not in ("acceleration", "torque"):
            raise ValueError(f"PID output must be acceleration or torque, got {self.output!r}")

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "output": self.output, "rate_source": self.rate_source, "gains": asdict(self.gains)}

    def _w(self, meas: Measurement, ref: ReferenceSample) -> tuple[np.ndarray, np.ndarray]:
        rate = measured_rate(self.rate_source, meas, self)
        return self.gains.k1p.per_axis() * (ref.pose - meas.pose) - rate, rate

    def initial_state(self, meas: Measurement, ref: ReferenceSample) -> PidState:
        return PidState(np.zeros(6), self._w(meas, ref)[0])

    def step(self, state: PidState, meas: Measurement, ref: ReferenceSample, dt_s: float) -> tuple[Command, PidState]:
        g = self.gains
        w, rate = self._w(meas, ref)
        a = g.k2p.per_axis() * w + g.k2i.per_axis() * state.integral + g.k2d.per_axis() * (w - state.w_prev) / dt_s
        m, f, _, grav = self._nominal_terms((meas.pose, rate))
        u = (m @ a + f + grav) if self.output == "acceleration" else (a + grav)
        integral = state.integral if meas.limit_flags else state.integral + w * dt_s
        return Command(u), PidState(integral, w)
