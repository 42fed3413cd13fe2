"""A computed-torque PD controller on SO(3) and the nominal model: the simple reference controller.

u = inverse dynamics of (a_ff + K_d e_dot + K_p e), with e, e_dot and a_ff of `so3` from the
measured pose and twist and the nominal (Table I) mass properties. With a perfect model this places
every axis of the error at s^2 + K_d s + K_p (exactly for an error about one axis, to first order
otherwise: e_dot stands for d/dt e_R); it has no integral action and no robustness term, which is
what the paper's controllers add. State: the hysteresis memory h (1).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar

import numpy as np

from smp_flightsim.control import so3
from smp_flightsim.control.interface import KernelController, U
from smp_flightsim.jit import kernel
from smp_flightsim.model.dynamics import Inertia, inverse_dynamics
from smp_flightsim.model.kinematics import Geometry
from smp_flightsim.model.params import MechanicalParams


@kernel
def step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
         qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    w = prm[0]
    e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
    st[0] = so3.tracking_errors(pose, rate, rpose, rrate, racc, st[0], prm[1], e, ed, a_ff)
    inverse_dynamics(b, a_ff + 2.0 * w * ed + w * w * e, rate[3:6], out[U])


@kernel
def init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
         qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    st[0] = so3.initial_memory(pose, rpose)


@dataclass(frozen=True)
class ComputedTorquePD(KernelController):
    """Critically damped computed-torque PD with natural frequency `bandwidth_rad_s` on every axis."""

    bandwidth_rad_s: float = 4.0
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "computed-torque-pd"
    kernels: ClassVar[tuple[Any, Any]] = (step, init)
    state_size: ClassVar[int] = 1

    def __post_init__(self) -> None:
        if not self.bandwidth_rad_s > 0:
            raise ValueError("bandwidth_rad_s must be positive")

    def kernel_params(self) -> np.ndarray:
        return np.array([self.bandwidth_rad_s, so3.HYSTERESIS])

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "form": "so3", "bandwidth_rad_s": self.bandwidth_rad_s, "model": asdict(self.mechanical)}
