"""Integral sliding-mode control (I-SMC), Eqs. (15)-(16), a baseline of the paper.

    sigma = e_dot + c1 e + c2 int(e)
    u = f + g + M_A (x_d_ddot + c1 e_dot + c2 e) + 1/2 M_A_dot sigma + rho_D sgn(sigma)

e = x_d - x from the measured pose; e_dot from the measured rate: the AHRS and encoder rate
(`rate_source="sensors"`, default) or the encoder-implied J(q) q_dot alone (`"encoder"`). g is the
nominal weight. Conditional integration against wind-up; optional sigma(0) = 0 as for DOB-SMC.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from smp_flightsim.control.interface import Command, Measurement, ReferenceSample
from smp_flightsim.control.model_terms import NominalModel
from smp_flightsim.model.params import IsmcGains, MechanicalParams

RateSource = Literal["sensors", "encoder"]


def measured_rate(source: RateSource, meas: Measurement, model: NominalModel) -> np.ndarray:
    """The pose rate a baseline controller uses: the sensors' (AHRS + encoders) or J(q) q_dot."""
    if source == "sensors":
        return meas.rate
    if source == "encoder":
        jqd, _ = model._encoder_motion((meas.q, meas.q, meas.qdot, meas.pose[4], meas.pose[5]))
        return jqd
    raise ValueError(f"rate source must be sensors or encoder, got {source!r}")


@dataclass(frozen=True)
class Ismc(NominalModel):
    gains: IsmcGains = field(default_factory=IsmcGains)
    rate_source: RateSource = "sensors"
    init_sigma_zero: bool = True
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "i-smc"

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "rate_source": self.rate_source, "init_sigma_zero": self.init_sigma_zero, "gains": asdict(self.gains)}

    def initial_state(self, meas: Measurement, ref: ReferenceSample) -> np.ndarray:
        if not self.init_sigma_zero:
            return np.zeros(6)
        e = ref.pose - meas.pose
        ed = ref.rate - measured_rate(self.rate_source, meas, self)
        return -(ed + self.gains.c1.per_axis() * e) / self.gains.c2.per_axis()

    def step(self, integral: np.ndarray, meas: Measurement, ref: ReferenceSample, dt_s: float) -> tuple[Command, np.ndarray]:
        g = self.gains
        c1, c2 = g.c1.per_axis(), g.c2.per_axis()
        rate = measured_rate(self.rate_source, meas, self)
        e = ref.pose - meas.pose
        ed = ref.rate - rate
        sigma = ed + c1 * e + c2 * integral
        m, f, md, grav = self._nominal_terms((meas.pose, rate))
        u = f + grav + m @ (ref.accel + c1 * ed + c2 * e) + 0.5 * (md @ sigma) + g.rho_d * np.sign(sigma)
        return Command(u, None, sigma), (integral if meas.limit_flags else integral + e * dt_s)
