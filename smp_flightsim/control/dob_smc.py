"""Sliding-mode control based on the disturbance observer (DOB-SMC), Eqs. (5)-(6).

With e = x_d - x (measured pose), the estimated error rate e_dot_hat = x_d_dot - J(q) q_dot -
Delta_K_hat (Eq. 6a) and the observer of Eq. (3):

**consistent** form (default; NOTES.md 1):
    sigma = e_dot_hat + c1 e + c2 int(e)
    u = f + g + M_A (x_d_ddot + c1 e_dot_hat + c2 e - Delta_K_hat_dot) + 1/2 M_A_dot sigma
        + k1 <sigma>^p + rho_D sgn(sigma)
Differentiating sigma along x_ddot = v_dot + Delta_K_dot makes sigma_dot = -M_A^-1 (1/2 M_A_dot
sigma + k1 <sigma>^p + rho_D sgn(sigma) - Delta_D) + (Delta_K_hat_dot - Delta_K_dot), which is
Eq. (8) with the observer error in place of c1 e1.

**printed** form: sigma as Eq. (5) (+Delta_K_hat, which cancels the estimate inside
e_dot_hat) and tau_A as Eq. (6a) (+Delta_K_hat_dot), so time-varying slip is rejected only
through the integral.

Default: the consistent form with the corrected observer (`ObserverParams()`), because it is the
form for which Theorem 1's argument holds and the only one that rejects slip which changes or
steps. Measured under the rig preset (the paper's scenarios, roll RMSE/e_Max in deg, both forms
with the corrected observer, development runs of 2026-12-13): robust-kinematic 0.38/2.30 consistent vs 0.80/3.84 printed; with a
5 deg/s sinusoidal slip and ideal sensors 0.07/0.12 vs 0.44/0.70 for `dob-smc-printed`
(tests/test_controllers.py).
The printed form is steadier under sensor noise (step-roll 0.05/0.15 vs 0.10/0.29), since its
sigma does not contain the noisy estimate. `dob-smc-printed` is Eqs. (3), (5), (6) exactly as
printed, with Table III's observer.

g is the nominal weight (see `model_terms`). The integral is frozen while any drive saturates
(conditional integration, no wind-up). With `init_sigma_zero` the integral starts so that
sigma(0) = 0, which removes the slow reaching phase of Table III's gains.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from functools import cached_property
from typing import Any, Literal

import numpy as np
from numba import njit

from smp_flightsim.control.interface import Command, Measurement, ReferenceSample
from smp_flightsim.control.model_terms import NominalModel, nominal_terms
from smp_flightsim.control.observer import ObserverParams, ObserverState, encoder_motion, initial_observer_state, observer_update
from smp_flightsim.model.dynamics import Inertia
from smp_flightsim.model.kinematics import BoundKernel, Geometry
from smp_flightsim.model.params import DobSmcGains, MechanicalParams

Form = Literal["consistent", "printed"]


@dataclass(frozen=True)
class DobSmcState:
    observer: ObserverState
    integral: np.ndarray  # int(e) dt, (6,)


@dataclass(frozen=True)
class DobSmc(NominalModel):
    """DOB-SMC with Table III gains (position / orientation)."""

    gains: DobSmcGains = field(default_factory=DobSmcGains)
    observer: ObserverParams = field(default_factory=ObserverParams)
    form: Form = "consistent"
    init_sigma_zero: bool = True
    mechanical: MechanicalParams = field(default_factory=MechanicalParams)
    name: str = "dob-smc"

    def __post_init__(self) -> None:
        if self.form not in ("consistent", "printed"):
            raise ValueError(f"DOB-SMC form must be consistent or printed, got {self.form!r}")

    @staticmethod
    def printed(**kw: Any) -> DobSmc:
        """Eqs. (3), (5), (6) as printed (observer without L in its third row, lambda = 3, 1, 1)."""
        return DobSmc(observer=ObserverParams.printed(), form="printed", name="dob-smc-printed", **kw)

    def describe(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "form": self.form,
            "init_sigma_zero": self.init_sigma_zero,
            "gains": asdict(self.gains),
            "observer": asdict(self.observer),
        }

    @cached_property
    def step_params(self) -> tuple[Any, ...]:
        """The leading arguments of `step_kernel` for this controller: its model and gains."""
        g, o = self.gains, self.observer
        lam = np.array([o.lambda0, o.lambda1, o.lambda2])
        return (self._geometry, self._inertia, g.c1, g.c2.per_axis(), self.form == "printed", lam, o.lipschitz, o.third_row_l,
                o.increments, g.k1.per_axis(), g.p.per_axis(), g.rho_d)  # fmt: skip

    @cached_property
    def _kernel(self) -> BoundKernel:
        """`step_kernel` with `step_params` bound (entry point for C-contiguous float64 arrays, bool, float dt)."""
        return BoundKernel(step_kernel, self.step_params, (np.zeros(6),) * 11 + (False, 0.0))

    def initial_state(self, meas: Measurement, ref: ReferenceSample) -> DobSmcState:
        obs = initial_observer_state(meas.pose, meas.q)
        integral = np.zeros(6)
        if self.init_sigma_zero:
            jqd, _ = encoder_motion(self._geometry, meas.q, meas.q, meas.qdot, meas.pose[4], meas.pose[5])
            e = ref.pose - meas.pose
            integral = -(ref.rate - jqd + self.gains.c1 * e) / self.gains.c2.per_axis()
        return DobSmcState(obs, integral)

    def step(self, state: DobSmcState, meas: Measurement, ref: ReferenceSample, dt_s: float) -> tuple[Command, DobSmcState]:
        s = state.observer
        limited = meas.limit_flags != 0
        u, sigma, integral, z0, z1, z2 = self._kernel(
            (s.z0, s.z1, s.z2, s.q_prev, meas.pose, meas.q, meas.qdot, ref.pose, ref.rate, ref.accel, state.integral, limited, dt_s)
        )
        return Command(u, z1.copy(), sigma), DobSmcState(ObserverState(z0, z1, z2, meas.q.copy()), integral)

    def with_gains(self, **changes: Any) -> DobSmc:
        """A copy with some Table III gains changed (e.g. for tuning studies)."""
        return replace(self, gains=replace(self.gains, **changes))


@njit(cache=True)
def step_kernel(
    geo: Geometry, inertia: Inertia, c1: float, c2: np.ndarray, printed: bool, lam: np.ndarray, lip: float, third_row_l: bool,
    increments: bool, k1: np.ndarray, p: np.ndarray, rho_d: float, z0: np.ndarray, z1: np.ndarray, z2: np.ndarray,
    q_prev: np.ndarray, pose: np.ndarray, q: np.ndarray, qdot: np.ndarray, ref_pose: np.ndarray, ref_rate: np.ndarray,
    ref_accel: np.ndarray, integral: np.ndarray, limited: bool, dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One step: the observer (Eq. 3), sigma (Eq. 5) and u (Eq. 6), f + g + M_A acc + 1/2 M_A_dot
    sigma + k1 <sigma>^p + rho_D sgn(sigma). Returns (u, sigma, the next integral of e: advanced by
    e dt, or held while a drive limit acted (`limited`), z0, z1, z2). numba's power is glibc's,
    numpy's on AVX-512 machines is SVML's: they differ in the last bit now and then, so runs differ
    from a numpy-power step by round-off (at most 2e-15 in the flights' logs, measured)."""
    jqd, dpose = encoder_motion(geo, q_prev, q, qdot, pose[4], pose[5])
    z0, z1, z2 = observer_update(z0, z1, z2, pose, jqd, dpose, dt, lam, lip, third_row_l, increments)
    dk, dkd = z1, z2
    e = ref_pose - pose
    ed = ref_rate - jqd - dk
    sigma = ed + c1 * e + c2 * integral
    if printed:
        sigma = sigma + dk
    acc = ref_accel + c1 * ed + c2 * e + (dkd if printed else -dkd)
    m, f, md, grav = nominal_terms(inertia, pose, jqd + dk)
    sgn = np.sign(sigma)
    u = f + grav + m @ acc + 0.5 * (md @ sigma) + k1 * (sgn * np.abs(sigma) ** p) + rho_d * sgn
    return u, sigma, integral if limited else integral + e * dt, z0, z1, z2
