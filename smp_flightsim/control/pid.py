"""Cascade PID, Eq. (14), a baseline of the paper.

    w = k1P e - x_dot                      (outer P loop: a rate demand, minus the rate)
    a = k2P w + k2I int(w) + k2D w_dot     (inner PID; w_dot = k1P e_dot - x_ddot, Eq. 14)

**On SO(3)** (`pid`): e = [P0_d - P0, e_R] (`so3`), x_dot the measured twist (body rates), a
the twist acceleration. **Euler form** (`pid-euler`): on x = [X, Y, Z, roll, pitch, yaw] through
`euler_form`.

Table III's gains cannot be torques (on 77.4 kg m^2 they put the poles near -0.005 +/- 0.1j and
the loop diverges under Fig. 6's disturbance, docs/paper-notes.md, The baselines), so by default a is an acceleration
command, u = inverse dynamics of a with the weight held (`output="acceleration"`);
`output="torque"` is the literal reading u = a + g. w_dot is the backward difference of w.
Conditional integration against wind-up.

State layouts: SO(3): int(w) (6), w_prev (6), h (1). Euler: previous measured and reference
angles (3 + 3), int(w) (6), w_prev (6).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from smp_flightsim.control import euler_form as ef
from smp_flightsim.control import so3
from smp_flightsim.control.gains import PidGains
from smp_flightsim.control.interface import KernelController, U
from smp_flightsim.control.ismc import RateSource, _euler_inputs, measured_twist, rate_flag
from smp_flightsim.control.model_terms import nominal_terms
from smp_flightsim.jit import kernel
from smp_flightsim.model.dynamics import Inertia, inverse_dynamics
from smp_flightsim.model.kinematics import Geometry
from smp_flightsim.model.params import MechanicalParams

Output = Literal["acceleration", "torque"]


@kernel
def _so3_w(geo: Geometry, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray, qd: np.ndarray,
           rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, h_at: int) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(w = k1P e - x_dot, x_dot); updates the hysteresis memory st[h_at]."""
    tw = measured_twist(geo, pose, rate, q, qd, prm[24] > 0.5)
    e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
    st[h_at] = so3.tracking_errors(pose, tw, rpose, rrate, racc, st[h_at], prm[26], e, ed, a_ff)
    return prm[0:6] * e - tw, tw


@kernel
def _command(b: Inertia, prm: np.ndarray, a: np.ndarray, omega: np.ndarray, out: np.ndarray) -> None:
    if prm[25] > 0.5:  # the literal reading: a is the force, plus the weight
        out[U] = a
        out[2] += b.mass * b.gravity
    else:
        inverse_dynamics(b, a, omega, out[U])


@kernel
def so3_step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
             qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    integral, w_prev = st[0:6], st[6:12]
    w, tw = _so3_w(geo, prm, st, pose, rate, q, qd, rpose, rrate, racc, 12)
    a = prm[6:12] * w + prm[12:18] * integral + prm[18:24] * (w - w_prev) / dt
    _command(b, prm, a, tw[3:6], out)
    if not limited:
        integral += w * dt
    w_prev[:] = w


@kernel
def so3_init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
             qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    st[:] = 0.0
    st[12] = so3.initial_memory(pose, rpose)
    st[6:12] = _so3_w(geo, prm, st, pose, rate, q, qd, rpose, rrate, racc, 12)[0]


@kernel
def euler_step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
               qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    integral, w_prev = st[6:12], st[12:18]
    x, xd, xr, _, _ = _euler_inputs(geo, st, pose, rate, q, qd, prm[24] > 0.5, rpose, rrate, racc)
    w = prm[0:6] * (xr - x) - xd
    a = prm[6:12] * w + prm[12:18] * integral + prm[18:24] * (w - w_prev) / dt
    m, f, _, grav = nominal_terms(b, x, xd)
    u = (a + grav) if prm[25] > 0.5 else (m @ a + f + grav)
    ef.body_command(x, u, out[U])
    if not limited:
        integral += w * dt
    w_prev[:] = w


@kernel
def euler_init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
               qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    st[:] = 0.0
    ef.start_memories(st[0:6], rpose)
    x, xd, xr, _, _ = _euler_inputs(geo, st, pose, rate, q, qd, prm[24] > 0.5, rpose, rrate, racc)
    st[12:18] = prm[0:6] * (xr - x) - xd


@dataclass(frozen=True)
class CascadePid(KernelController):
    """Cascade PID on SO(3)."""

    gains: PidGains = field(default_factory=PidGains)
    output: Output = "acceleration"
    rate_source: RateSource = "sensors"
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "pid"
    kernels: ClassVar[tuple[Any, Any]] = (so3_step, so3_init)
    state_size: ClassVar[int] = 13

    def __post_init__(self) -> None:
        if self.output not in ("acceleration", "torque"):
            raise ValueError(f"PID output must be acceleration or torque, got {self.output!r}")
        rate_flag(self.rate_source)

    def kernel_params(self) -> np.ndarray:
        g = self.gains
        return np.concatenate([g.k1p.per_axis(), g.k2p.per_axis(), g.k2i.per_axis(), g.k2d.per_axis(),
                               [rate_flag(self.rate_source), float(self.output == "torque"), so3.HYSTERESIS]])  # fmt: skip

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "form": "so3", "output": self.output, "rate_source": self.rate_source, "gains": asdict(self.gains)}


@dataclass(frozen=True)
class CascadePidEuler(CascadePid):
    """The paper's cascade PID on ZYX Euler angles."""

    name: str = "pid-euler"
    euler_form: ClassVar[bool] = True
    kernels: ClassVar[tuple[Any, Any]] = (euler_step, euler_init)
    state_size: ClassVar[int] = 18

    def describe(self) -> dict[str, Any]:
        return super().describe() | {"form": "euler"}
