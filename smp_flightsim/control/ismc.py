"""Integral sliding-mode control (I-SMC), Eqs. (15)-(16), a baseline of the paper.

    sigma = e_dot + c1 e + c2 int(e)
    u = inverse dynamics of (x_d_ddot + c1 e_dot + c2 e) + rho_D sgn(sigma)        (+ 1/2 M_A_dot sigma in the Euler form)

**On SO(3)** (`i-smc`, `i-smc-encoder`): e, e_dot and the feed-forward of `so3` (the attitude
error the log map with hysteresis; in body axes M is constant). **Euler form** (`i-smc-euler`,
`i-smc-encoder-euler`): Eqs. (15)-(16) on x = [X, Y, Z, roll, pitch, yaw] through `euler_form`.

e_dot from the measured rate: the AHRS gyro and encoder rate (`rate_source="sensors"`, default)
or the encoder-implied J(q) q_dot alone (`"encoder"`). The nominal weight is held. Conditional
integration against wind-up; optional sigma(0) = 0 as for DOB-SMC.

State layouts: SO(3): int(e) (6), h (1). Euler: previous measured and reference angles (3 + 3), int(e) (6).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from smp_flightsim.control import euler_form as ef
from smp_flightsim.control import so3
from smp_flightsim.control.gains import RHO_D_ALL_ATTITUDES, IsmcGains
from smp_flightsim.control.interface import SIGMA, KernelController, U
from smp_flightsim.control.model_terms import nominal_terms
from smp_flightsim.control.observer import encoder_twist
from smp_flightsim.jit import kernel
from smp_flightsim.model.dynamics import Inertia, inverse_dynamics
from smp_flightsim.model.kinematics import Geometry
from smp_flightsim.model.params import MechanicalParams

RateSource = Literal["sensors", "encoder"]


def rate_flag(source: RateSource) -> float:
    """1.0 for the encoder-only rate, 0.0 for the sensors'; ValueError for anything else."""
    if source not in ("sensors", "encoder"):
        raise ValueError(f"rate source must be sensors or encoder, got {source!r}")
    return float(source == "encoder")


@kernel
def measured_twist(geo: Geometry, pose: np.ndarray, rate: np.ndarray, q: np.ndarray, qd: np.ndarray, encoder: bool) -> np.ndarray:
    """The twist a baseline controller uses: the sensors' (AHRS gyro + encoder P0_dot) or J q_dot."""
    if encoder:
        return encoder_twist(geo, q, qd, pose[3:7])
    return rate.copy()


@kernel
def so3_step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
             qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    """One step of the SO(3) I-SMC: out (18,) = u, (unused), sigma."""
    c1, c2, rho = prm[0:6], prm[6:12], prm[12]
    integral = st[0:6]
    tw = measured_twist(geo, pose, rate, q, qd, prm[13] > 0.5)
    e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
    st[6] = so3.tracking_errors(pose, tw, rpose, rrate, racc, st[6], prm[14], e, ed, a_ff)
    sigma = ed + c1 * e + c2 * integral
    u = np.empty(6)
    inverse_dynamics(b, a_ff + c1 * ed + c2 * e, tw[3:6], u)
    out[U] = u + rho * np.sign(sigma)
    out[SIGMA] = sigma
    if not limited:
        integral += e * dt


@kernel
def so3_init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
             qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    st[:] = 0.0
    st[6] = so3.initial_memory(pose, rpose)
    if prm[15] > 0.5:
        tw = measured_twist(geo, pose, rate, q, qd, prm[13] > 0.5)
        e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
        so3.tracking_errors(pose, tw, rpose, rrate, racc, st[6], prm[14], e, ed, a_ff)
        st[0:6] = -(ed + prm[0:6] * e) / prm[6:12]


@kernel
def _euler_inputs(geo: Geometry, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray, qd: np.ndarray, encoder: bool,
                  rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(x, x_dot, x_d, x_d_dot, x_d_ddot) in the paper's Euler pose; state st[0:6] the angle memories."""
    x, xr, xrd, xrdd = ef.euler_inputs(st[0:6], pose, rpose, rrate, racc)
    xd = np.empty(6)
    ef.euler_rate(x, measured_twist(geo, pose, rate, q, qd, encoder), xd)
    return x, xd, xr, xrd, xrdd


@kernel
def euler_step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
               qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    """One step of Eqs. (15)-(16): u = f + g + M_A (x_d_ddot + c1 e_dot + c2 e) + 1/2 M_A_dot sigma
    + rho_D sgn(sigma), turned into the body torque."""
    c1, c2, rho = prm[0:6], prm[6:12], prm[12]
    integral = st[6:12]
    x, xd, xr, xrd, xrdd = _euler_inputs(geo, st, pose, rate, q, qd, prm[13] > 0.5, rpose, rrate, racc)
    e = xr - x
    ed = xrd - xd
    sigma = ed + c1 * e + c2 * integral
    m, f, md, grav = nominal_terms(b, x, xd)
    u = f + grav + m @ (xrdd + c1 * ed + c2 * e) + 0.5 * (md @ sigma) + rho * np.sign(sigma)
    ef.body_command(x, u, out[U])
    out[SIGMA] = sigma
    if not limited:
        integral += e * dt


@kernel
def euler_init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
               qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    st[:] = 0.0
    ef.start_memories(st[0:6], rpose)
    x, xd, xr, xrd, _ = _euler_inputs(geo, st, pose, rate, q, qd, prm[13] > 0.5, rpose, rrate, racc)
    if prm[15] > 0.5:
        st[6:12] = -(xrd - xd + prm[0:6] * (xr - x)) / prm[6:12]


@dataclass(frozen=True)
class Ismc(KernelController):
    """I-SMC on SO(3), Table III gains but rho_D sized for every attitude (`gains.RHO_D_ALL_ATTITUDES`)."""

    gains: IsmcGains = field(default_factory=lambda: IsmcGains(rho_d=RHO_D_ALL_ATTITUDES))
    rate_source: RateSource = "sensors"
    init_sigma_zero: bool = True
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "i-smc"
    kernels: ClassVar[tuple[Any, Any]] = (so3_step, so3_init)
    state_size: ClassVar[int] = 7
    reports: ClassVar[tuple[bool, bool]] = (False, True)

    def __post_init__(self) -> None:
        rate_flag(self.rate_source)

    def kernel_params(self) -> np.ndarray:
        g = self.gains
        return np.concatenate([g.c1.per_axis(), g.c2.per_axis(), [g.rho_d, rate_flag(self.rate_source), so3.HYSTERESIS, float(self.init_sigma_zero)]])

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "form": "so3", "rate_source": self.rate_source, "init_sigma_zero": self.init_sigma_zero, "gains": asdict(self.gains)}


@dataclass(frozen=True)
class IsmcEuler(Ismc):
    """The paper's I-SMC on ZYX Euler angles, Table III's gains."""

    gains: IsmcGains = field(default_factory=IsmcGains)
    name: str = "i-smc-euler"
    euler_form: ClassVar[bool] = True
    kernels: ClassVar[tuple[Any, Any]] = (euler_step, euler_init)
    state_size: ClassVar[int] = 12

    def describe(self) -> dict[str, Any]:
        return super().describe() | {"form": "euler"}
