"""Sliding-mode control based on the disturbance observer (DOB-SMC), Eqs. (5)-(6).

**On SO(3).** With e, e_dot, a_ff of `so3` (attitude error e_R = log(R^T R_d), body frame), the
encoder-implied twist J q_dot and an estimate of the slip Delta_K_hat (body frame) and its rate:

    e_dot_hat = [v_d, R^T R_d omega_d] - J q_dot - Delta_K_hat          (Eq. 6a, consistent form)
    sigma     = e_dot_hat + c1 e + c2 int(e)                             (Eq. 5)
    u         = inverse_dynamics(a_ff + c1 e_dot_hat + c2 e - Delta_K_hat_dot, omega_hat)
                + k1 <sigma>^p + rho_D sgn(sigma)                        (Eq. 6, omega_hat = J q_dot + Delta_K_hat)

a_ff's omega x R^T R_d omega_d uses omega_hat. In body axes M is constant, so Eq. (6)'s
1/2 M_A_dot sigma vanishes; c1 e_dot_hat stands for c1 d/dt e_R = c1 J_l(e_R)^-1 e_W, the same
for an error about one axis and to first order in the error otherwise (the sigma dynamics are
Eq. (8)'s with I in place of M_A to that order). The
error is the rotation vector (log map) rather than vee(R_d^T R - R^T R_d)/2 = sin(theta) n,
because the latter vanishes again at 180 deg (the controller would stop pushing an upside-down
cockpit) and saturates the gain beyond 90 deg; the log map grows with the angle and, with the
hysteresis of `attitude.error_hysteresis_into`, takes the short way round without chattering.

Two estimates feed it:
- `dob-smc` (the default): the Kalman filter of `control.estimator`, which fuses the AHRS attitude,
  the gyro and the encoders into the attitude R (in place of the AHRS's), J q_dot + Delta_K_hat and
  Delta_K_hat_dot, with the sensors' delays compensated. Gains by the procedure of
  `paper.tuning` (`gains.DOB_SMC_TUNED`), rho_D as below.
- `dob-smc-levant`: the paper's observer, Eq. (3) on SO(3) (`observer.observer_so3_update`), on
  the AHRS attitude, with Table III's gains.

**The paper's Euler form** (`dob-smc-euler`: consistent form, corrected observer; `dob-smc-printed`:
Eqs. 3, 5, 6 as printed) on x = [X, Y, Z, roll, pitch, yaw] through `euler_form`. With
e = x_d - x and e_dot_hat = x_d_dot - J q_dot - Delta_K_hat:
  consistent: sigma = e_dot_hat + c1 e + c2 int(e),
              u = f + g + M_A (x_d_ddot + c1 e_dot_hat + c2 e - Delta_K_hat_dot) + 1/2 M_A_dot sigma
                  + k1 <sigma>^p + rho_D sgn(sigma);
  printed:    sigma as Eq. (5) (+Delta_K_hat, which cancels the estimate inside e_dot_hat) and
              tau_A as Eq. (6a) (+Delta_K_hat_dot), so time-varying slip is rejected only through
              the integral.
The consistent form is the one for which Theorem 1's argument holds and the only one that rejects
slip which changes or steps (docs/paper-notes.md, DOB-SMC). The printed form is steadier under sensor noise, since
its sigma does not contain the noisy estimate.

`dob-smc-levant` keeps Table III's gains but for rho_D, which Theorem 1 needs above |Delta_D|
through every attitude it flies (`gains.RHO_D_ALL_ATTITUDES`: 5 N m against Table III's 3).
g is the nominal weight. The integral is frozen while any drive saturates (conditional
integration, no wind-up). With `init_sigma_zero` the integral starts so that sigma(0) = 0, which
removes the slow reaching phase of Table III's gains. numba's power is glibc's, numpy's on AVX-512
machines SVML's: they differ in the last bit now and then.

The command's Delta_K_hat is logged as body rates for both families (the Euler forms' estimate,
an Euler rate, turned by E); sigma is in each form's own coordinates.

State layouts (flat float64): `dob-smc`: the estimator's (`estimator.STATE_SIZE`), int(e) (6),
h (1); `dob-smc-levant`: z0 (7: P0_hat, q_hat), z1 (6), z2 (6), q_prev (6), int(e) (6), h (1);
Euler: previous measured and reference angles (3 + 3, for continuity), z0 (6), z1 (6), z2 (6),
q_prev (6), int(e) (6).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np

from smp_flightsim.control import euler_form as ef
from smp_flightsim.control import so3
from smp_flightsim.control.estimator import STATE_SIZE as EST_SIZE
from smp_flightsim.control.estimator import EstimatorParams, estimator_init, estimator_update
from smp_flightsim.control.gains import DOB_SMC_TUNED, RHO_D_ALL_ATTITUDES, DobSmcGains
from smp_flightsim.control.interface import DK_HAT, SIGMA, KernelController, U
from smp_flightsim.control.model_terms import nominal_terms
from smp_flightsim.control.observer import ObserverParams, encoder_motion, encoder_twist, observer_so3_update, observer_update
from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import kernel
from smp_flightsim.model.dynamics import Inertia, inverse_dynamics
from smp_flightsim.model.kinematics import Geometry
from smp_flightsim.model.params import MechanicalParams

Form = Literal["consistent", "printed"]


_OBSERVER_GAINS = ("lambda0", "lambda1", "lambda2", "lipschitz")  # Table III's Eq. (3) gains, not the estimator's


def _sliding_gains(g: DobSmcGains) -> np.ndarray:
    """[c1, c2 (6), k1 (6), p (6), rho_D]: the first 20 entries of every DOB-SMC kernel's params (`_sliding_command`)."""
    return np.concatenate([[g.c1], g.c2.per_axis(), g.k1.per_axis(), g.p.per_axis(), [g.rho_d]])


def _gain_array(g: DobSmcGains, o: ObserverParams, flag: float, init_sigma_zero: bool) -> np.ndarray:
    return np.concatenate([_sliding_gains(g), o.as_array(), [flag, float(init_sigma_zero)]])


@kernel
def _sliding_command(b: Inertia, prm: np.ndarray, e: np.ndarray, ed: np.ndarray, a_ff: np.ndarray, dk_rate: np.ndarray, w_hat: np.ndarray,
                     integral: np.ndarray, out: np.ndarray) -> None:  # fmt: skip
    """Eqs. (5)-(6) on SO(3) (module docstring) from the errors: out[U] = u, out[SIGMA] = sigma."""
    c1, c2, k1, p, rho = prm[0], prm[1:7], prm[7:13], prm[13:19], prm[19]
    sigma = ed + c1 * e + c2 * integral
    u = np.empty(6)
    inverse_dynamics(b, a_ff + c1 * ed + c2 * e - dk_rate, w_hat[3:6], u)
    sgn = np.sign(sigma)
    out[U] = u + k1 * (sgn * np.abs(sigma) ** p) + rho * sgn
    out[SIGMA] = sigma


@kernel
def so3_step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
             qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    """One step of the default DOB-SMC: the estimator fuses the sample, Eqs. (5)-(6) act on its
    estimate (out (18,) = u, Delta_K_hat, sigma)."""
    est = st[0:EST_SIZE]
    integral = st[EST_SIZE : EST_SIZE + 6]
    pose_hat, w_hat, dk, dk_rate = np.empty(7), np.empty(6), np.empty(6), np.empty(6)
    estimator_update(geo, prm[22:], est, pose, rate, q, qd, dt, pose_hat, w_hat, dk, dk_rate)
    e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
    st[EST_SIZE + 6] = so3.tracking_errors(pose_hat, w_hat, rpose, rrate, racc, st[EST_SIZE + 6], prm[20], e, ed, a_ff)
    _sliding_command(b, prm, e, ed, a_ff, dk_rate, w_hat, integral, out)
    out[DK_HAT] = dk
    if not limited:
        integral += e * dt


@kernel
def so3_init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
             qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    """The state before the first step: the estimator's priors, and sigma(0) = 0 if asked, for the
    estimate the first step will make of this sample."""
    st[:] = 0.0
    estimator_init(prm[22:], st[0:EST_SIZE], pose, q)
    st[EST_SIZE + 6] = so3.initial_memory(pose, rpose)
    if prm[21] > 0.5:
        pose_hat, w_hat, dk, dk_rate = np.empty(7), np.empty(6), np.empty(6), np.empty(6)
        estimator_update(geo, prm[22:], st[0:EST_SIZE].copy(), pose, rate, q, qd, 0.0, pose_hat, w_hat, dk, dk_rate)
        e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
        so3.tracking_errors(pose_hat, w_hat, rpose, rrate, racc, st[EST_SIZE + 6], prm[20], e, ed, a_ff)
        st[EST_SIZE : EST_SIZE + 6] = -(ed + prm[0] * e) / prm[1:7]


@kernel
def levant_step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
                qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    """One step of the SO(3) DOB-SMC with the paper's observer (module docstring): st advanced in
    place, out (18,) = u, Delta_K_hat, sigma."""
    obs = prm[20:26]
    z0, z1, z2, q_prev, integral = st[0:7], st[7:13], st[13:19], st[19:25], st[25:31]
    jqd, dpose = encoder_motion(geo, q_prev, q, qd, pose[3:7])
    observer_so3_update(z0, z1, z2, pose, dpose, dt, obs[0:3], obs[3])
    e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
    w_hat = jqd + z1
    st[31] = so3.tracking_errors(pose, w_hat, rpose, rrate, racc, st[31], prm[26], e, ed, a_ff)  # ed: e_dot_hat
    _sliding_command(b, prm, e, ed, a_ff, z2, w_hat, integral, out)
    out[DK_HAT] = z1
    if not limited:
        integral += e * dt
    q_prev[:] = q


@kernel
def levant_init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
                qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    """The state before the first step: z0 on the measured pose, no slip, sigma(0) = 0 if asked."""
    st[:] = 0.0
    st[0:7] = pose
    st[19:25] = q
    st[31] = so3.initial_memory(pose, rpose)
    if prm[27] > 0.5:
        jqd = encoder_twist(geo, q, qd, pose[3:7])
        e, ed, a_ff = np.empty(6), np.empty(6), np.empty(6)
        so3.tracking_errors(pose, jqd, rpose, rrate, racc, st[31], prm[26], e, ed, a_ff)
        st[25:31] = -(ed + prm[0] * e) / prm[1:7]


@kernel
def _euler_inputs(geo: Geometry, st: np.ndarray, pose: np.ndarray, q: np.ndarray, qd: np.ndarray, q_prev: np.ndarray,
                  rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """(x, J q_dot, increment, x_d, x_d_dot, x_d_ddot) in the paper's Euler pose."""
    x, xr, xrd, xrdd = ef.euler_inputs(st[0:6], pose, rpose, rrate, racc)
    jqd_b, dpose_b = encoder_motion(geo, q_prev, q, qd, pose[3:7])
    jqd, dpose = np.empty(6), np.empty(6)
    ef.euler_rate(x, jqd_b, jqd)
    ef.euler_rate(x, dpose_b, dpose)
    return x, jqd, dpose, xr, xrd, xrdd


@kernel
def euler_step(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
               qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float, out: np.ndarray) -> None:  # fmt: skip
    """One step of the paper's Euler-form DOB-SMC (module docstring): the observer (Eq. 3), sigma
    (Eq. 5) and u (Eq. 6), f + g + M_A acc + 1/2 M_A_dot sigma + k1 <sigma>^p + rho_D sgn(sigma),
    turned into the body torque."""
    c1, c2, k1, p, rho = prm[0], prm[1:7], prm[7:13], prm[13:19], prm[19]
    obs = prm[20:26]
    printed = prm[26] > 0.5
    q_prev, integral = st[24:30], st[30:36]
    x, jqd, dpose, xr, xrd, xrdd = _euler_inputs(geo, st, pose, q, qd, q_prev, rpose, rrate, racc)
    z0, z1, z2 = observer_update(st[6:12], st[12:18], st[18:24], x, jqd, dpose, dt, obs[0:3], obs[3], obs[4] > 0.5, obs[5] > 0.5)
    dk, dkd = z1, z2
    e = xr - x
    ed = xrd - jqd - dk
    sigma = ed + c1 * e + c2 * integral
    if printed:
        sigma = sigma + dk
    acc = xrdd + c1 * ed + c2 * e + (dkd if printed else -dkd)
    m, f, md, grav = nominal_terms(b, x, jqd + dk)
    sgn = np.sign(sigma)
    u = f + grav + m @ acc + 0.5 * (md @ sigma) + k1 * (sgn * np.abs(sigma) ** p) + rho * sgn
    ef.body_command(x, u, out[U])
    out[6:9] = z1[0:3]
    att.body_from_euler_rates_into(x[3], x[4], z1[3:6], out[9:12])  # the slip estimate as body rates, like the true one
    out[SIGMA] = sigma  # in the paper's coordinates (Euler rates)
    st[6:12] = z0
    st[12:18] = z1
    st[18:24] = z2
    if not limited:
        integral += e * dt
    q_prev[:] = q


@kernel
def euler_init(geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray, q: np.ndarray,
               qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    """The state before the first step: z0 on the measured pose, no slip, sigma(0) = 0 if asked;
    the Euler branches start on the reference's (yaw 0 at pitch +/-90 deg)."""
    st[:] = 0.0
    ef.start_memories(st[0:6], rpose)
    x, jqd, _, xr, xrd, _ = _euler_inputs(geo, st, pose, q, qd, q, rpose, rrate, racc)
    st[6:12] = x
    st[24:30] = q
    if prm[27] > 0.5:
        st[30:36] = -(xrd - jqd + prm[0] * (xr - x)) / prm[1:7]


@dataclass(frozen=True)
class DobSmc(KernelController):
    """DOB-SMC on SO(3) on the Kalman filter's estimate (`control.estimator`): the attitude, rate
    and slip come from the fusion of the AHRS, the gyro and the encoders. Gains and the
    estimator's jerk density from `paper.tuning` (`gains.DOB_SMC_TUNED`)."""

    gains: DobSmcGains = field(default_factory=DOB_SMC_TUNED.gains)
    estimator: EstimatorParams = field(default_factory=EstimatorParams.from_models)
    init_sigma_zero: bool = True
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "dob-smc"
    kernels: ClassVar[tuple[Any, Any]] = (so3_step, so3_init)
    state_size: ClassVar[int] = EST_SIZE + 7
    reports: ClassVar[tuple[bool, bool]] = (True, True)

    def kernel_params(self) -> np.ndarray:
        return np.concatenate([_sliding_gains(self.gains), [so3.HYSTERESIS, float(self.init_sigma_zero)], self.estimator.as_array()])

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "form": "so3", "attitude_error": "log map with hysteresis", "hysteresis": so3.HYSTERESIS,
                "init_sigma_zero": self.init_sigma_zero, "gains": {k: v for k, v in asdict(self.gains).items() if k not in _OBSERVER_GAINS},
                "estimator": self.estimator.describe()}  # fmt: skip


@dataclass(frozen=True)
class DobSmcLevant(KernelController):
    """DOB-SMC on SO(3) with the paper's observer (Eq. 3, corrected) on the AHRS attitude, Table
    III gains but rho_D sized for every attitude (`gains.RHO_D_ALL_ATTITUDES`)."""

    gains: DobSmcGains = field(default_factory=lambda: DobSmcGains(rho_d=RHO_D_ALL_ATTITUDES))
    observer: ObserverParams = field(default_factory=ObserverParams)
    init_sigma_zero: bool = True
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "dob-smc-levant"
    kernels: ClassVar[tuple[Any, Any]] = (levant_step, levant_init)
    state_size: ClassVar[int] = 32
    reports: ClassVar[tuple[bool, bool]] = (True, True)

    def __post_init__(self) -> None:
        if not (self.observer.third_row_l and self.observer.increments):
            raise ValueError("the SO(3) DOB-SMC's observer always has L in its third row and propagates by encoder increments; "
                             "the printed observer is the Euler form's (dob-smc-printed)")  # fmt: skip

    def kernel_params(self) -> np.ndarray:
        return _gain_array(self.gains, self.observer, so3.HYSTERESIS, self.init_sigma_zero)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "form": "so3", "attitude_error": "log map with hysteresis", "hysteresis": so3.HYSTERESIS,
                "init_sigma_zero": self.init_sigma_zero, "gains": asdict(self.gains), "observer": asdict(self.observer)}  # fmt: skip


@dataclass(frozen=True)
class DobSmcEuler(KernelController):
    """The paper's DOB-SMC on ZYX Euler angles (`form`: consistent or printed; see module docstring)."""

    gains: DobSmcGains = field(default_factory=DobSmcGains)
    observer: ObserverParams = field(default_factory=ObserverParams)
    form: Form = "consistent"
    init_sigma_zero: bool = True
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "dob-smc-euler"
    euler_form: ClassVar[bool] = True
    kernels: ClassVar[tuple[Any, Any]] = (euler_step, euler_init)
    state_size: ClassVar[int] = 36
    reports: ClassVar[tuple[bool, bool]] = (True, True)

    def __post_init__(self) -> None:
        if self.form not in ("consistent", "printed"):
            raise ValueError(f"DOB-SMC form must be consistent or printed, got {self.form!r}")

    @staticmethod
    def printed(**kw: Any) -> DobSmcEuler:
        """Eqs. (3), (5), (6) as printed (observer without L in its third row, lambda = 3, 1, 1)."""
        return DobSmcEuler(observer=ObserverParams.printed(), form="printed", name="dob-smc-printed", **kw)

    def kernel_params(self) -> np.ndarray:
        return _gain_array(self.gains, self.observer, float(self.form == "printed"), self.init_sigma_zero)

    def describe(self) -> dict[str, Any]:
        return {"name": self.name, "form": f"euler-{self.form}", "init_sigma_zero": self.init_sigma_zero,
                "gains": asdict(self.gains), "observer": asdict(self.observer)}  # fmt: skip
