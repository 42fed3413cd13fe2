"""Estimating the rig's parameters from its logs' signals (`signals`), each with a 95 % confidence
interval and whether the logs made it observable (docs/rig.md, Identifying a rig).

Three stages, each on the previous one's result:

1. **Kinematics** (Eq. 1 with the slip terms of `model.uncertainty`): the AHRS rate is the drive
   body rate omega_v plus the slip, seen through the AHRS's lag delta:
       gyro(t) = omega_v(t - delta) + sum_i (e_i(f) - s_i) R^T W_i q_dot_i + c R^T C q_dot_s + bias + ou + noise,
   e_i(f) = sqrt(1 + (R^T n_i)_z^2 ((1 - f)^-2 - 1)) - 1 the flattened sphere's radius excess at
   wheel i. Linear in the wheel slips s_i and the coupling error c, nearly so in the flattening f
   (solved by Gauss-Newton from its linearisation); delta by the least residual over a 1 ms grid.
2. **Noise**: the residual of stage 1 is the random slip (an Ornstein-Uhlenbeck process of std
   sigma and correlation time tau) plus the AHRS's filtered white noise. Its autocovariance at lags
   of 1 to 10 control steps is sigma^2 exp(-lag / tau) (the filtered noise is uncorrelated there,
   to 2 %); at lag 0 it adds the noise's variance, kappa sigma_n^2 with kappa = a / (2 - a) of the
   AHRS's first-order filter y += a (x - y). The angle noise likewise from the attitude's step
   residual (the AHRS's step against the drive rate's integral, the random slip taken out).
3. **Dynamics** (Eq. 2 in body form, linear in its parameters; Atkeson, An & Hollerbach 1986):
       I_a a_x                               + m g (r_y b_z - r_z b_y) + F_roll sgn(p)  = u_4(t - d)
       I_t a_y + (I_a - I_t) p r             + m g (r_z b_x - r_x b_z) + F_pitch sgn(q) = u_5(t - d)
       I_t a_z - (I_a - I_t) p q             + m g (r_x b_y - r_y b_x) + F_yaw sgn(r)   = u_6(t - d)
       m (a_lin + g e_z) = u_1..3(t - d)
   every term averaged with the triangle kernel of the drive rate's change (`signals`): u, held
   over each control period and delayed by d, exactly (as the second difference of its double
   integral), the others from their samples. The rates in the gyroscopic and friction terms are the
   true ones: the drive rate with stage 1's slip and the residual's random slip. The delay d is
   the least weighted residual over the plant's steps (0 to 100 ms), its interval from the
   profile of the residual.

Intervals: the least-squares covariance with the residuals' autocorrelation (Newey & West, 1987,
Bartlett weights over 0.5 s), since model and sensor errors are coloured; for sigma and tau the
large-sample variances of an AR(1) fit. A parameter is observable when its interval's half-width
is within its tolerance (`TOLERANCE`: 10 % of the estimate or an absolute floor). A hand-written
Newey-West: statsmodels would add a large dependency for twenty lines.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from smp_flightsim.geometry import attitude as att
from smp_flightsim.identify.signals import Signals
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.sensors import lowpass_alpha

Z95 = float(stats.norm.ppf(0.975))
HAC_LAG_S = 0.5
AHRS_DELAYS_S = np.arange(0.0, 0.0405, 0.001)
MAX_DELAY_S = 0.1
OU_LAGS = 10
FRICTION_SMOOTHING = 1e-3  # rad/s, the plant's tanh regularisation of sgn (`CoulombFriction.smoothing_rate`)

# The tolerance of each column (file units): a relative part and an absolute floor; within it an
# estimate's 95 % half-width makes the parameter observable, and the tests judge against it.
TOLERANCE: dict[str, tuple[float, float]] = {
    **{f"wheel_slip_{i}": (0.1, 0.005) for i in (1, 2, 3)},
    "sphere_flattening": (0.1, 0.002),
    "coupling_error": (0.1, 0.01),
    **{f"random_slip_deg_s_{a}": (0.1, 0.03) for a in ("roll", "pitch", "yaw")},
    "random_slip_correlation_s": (0.1, 0.05),
    **{f"friction_n_m_{a}": (0.1, 0.2) for a in ("roll", "pitch", "yaw")},
    "inertia_axial_kg_m2": (0.1, 1.0),
    "inertia_transverse_kg_m2": (0.1, 1.0),
    "mass_kg": (0.1, 1.0),
    **{f"com_offset_mm_{a}": (0.1, 0.3) for a in ("x", "y", "z")},
    "imu_angle_noise_deg": (0.1, 0.003),
    "imu_rate_noise_deg_s": (0.1, 0.01),
    "imu_angle_bias_deg": (0.1, 0.005),
    "imu_rate_bias_deg_s": (0.1, 0.01),
    "control_delay_ms": (0.1, 1.0),
}


@dataclass(frozen=True)
class Estimate:
    """One parameter, in its column's unit: the estimate, its 95 % interval, whether observable
    (and why not, when not)."""

    estimate: float
    ci_low: float
    ci_high: float
    observable: bool
    why: str = ""

    def describe(self) -> dict[str, object]:
        d: dict[str, object] = {"estimate": self.estimate, "ci_low": self.ci_low, "ci_high": self.ci_high, "observable": self.observable}
        return d | ({"why": self.why} if self.why else {})


def judged(name: str, value: float, half: float, why_not: str = "") -> Estimate:
    rel, floor = TOLERANCE[name]
    ok = math.isfinite(half) and half <= max(rel * abs(value), floor)
    why = "" if ok else why_not or f"the logs leave it uncertain by +/-{half:.3g} (tolerance {max(rel * abs(value), floor):.3g})"
    return Estimate(value, value - half, value + half, ok, why)


def unobservable(why: str) -> Estimate:
    return Estimate(math.nan, math.nan, math.nan, False, why)


def hac_covariance(x: np.ndarray, e: np.ndarray, lags: int, groups: np.ndarray | None = None) -> np.ndarray:
    """Newey-West covariance of the least-squares solution of x theta = y with residuals e (rows in
    time order; `groups`, when given, marks rows of separate series whose products are not summed
    across)."""
    xtx_inv = np.linalg.pinv(x.T @ x)
    xe = x * e[:, None]
    s = xe.T @ xe
    for lag in range(1, lags + 1):
        a, b = xe[lag:], xe[:-lag]
        if groups is not None:
            same = groups[lag:] == groups[:-lag]
            a, b = a[same], b[same]
        g = a.T @ b
        s += (1.0 - lag / (lags + 1)) * (g + g.T)
    return xtx_inv @ s @ xtx_inv


@dataclass(frozen=True)
class Kinematics:
    slip: np.ndarray  # (3,) wheel slip fractions
    flattening: float
    coupling: float
    ahrs_delay_s: float
    cov: np.ndarray  # (5, 5) of [s1, s2, s3, f, c]
    residuals: list[np.ndarray]  # per log (n, 3): gyro minus the model (bias removed), rad/s, NaN at the ends
    slip_models: list[np.ndarray]  # per log (n, 3): the deterministic slip at each instant (no lag), rad/s


def _shift(x: np.ndarray, t: np.ndarray, delay: float) -> np.ndarray:
    """x (n, ...) at t - delay by linear interpolation along time (the first row held before t_0)."""
    flat = x.reshape(len(t), -1)
    out = np.column_stack([np.interp(t - delay, t, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape(x.shape)


def _excess(contact_z: np.ndarray, flattening: float) -> np.ndarray:
    """e_i = R / rho_i - 1 (n, 3) at flattening f."""
    g = (1.0 - flattening) ** -2 - 1.0
    return np.sqrt(1.0 + contact_z**2 * g) - 1.0


def _kin_columns(sig: Signals, flattening: float) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3, 5) regressors of [s1, s2, s3, f, c] about the flattening given, and (n, 3) the model's
    part without them (omega_v and the flattening's excess at the given f)."""
    n = len(sig.t)
    driven = sig.wheel_cols * sig.wheel_rate[:, None, :]  # (n, 3 axes, 3 wheels): R^T W_i q_dot_i
    cols = np.zeros((n, 3, 5))
    cols[:, :, 0:3] = -driven
    g = (1.0 - flattening) ** -2 - 1.0
    de_dg = 0.5 * sig.contact_z**2 / np.sqrt(1.0 + sig.contact_z**2 * g)
    dg_df = 2.0 * (1.0 - flattening) ** -3
    cols[:, :, 3] = np.einsum("nai,ni->na", driven, de_dg * dg_df)
    cols[:, :, 4] = sig.coupling
    base = sig.omega_v + np.einsum("nai,ni->na", driven, _excess(sig.contact_z, flattening))
    return cols, base


def kinematics(sigs: list[Signals]) -> Kinematics:
    """Stage 1 (module docstring) over all logs at once (a bias per log and axis)."""
    theta = np.zeros(5)
    best_delay = 0.0
    for it in range(4):
        f0 = float(theta[3])
        parts = [_kin_columns(s, f0) for s in sigs]
        delays = AHRS_DELAYS_S if it == 0 else [best_delay]
        best = None
        for delay in delays:
            rows_x, rows_y = [], []
            for j, (s, (cols, base)) in enumerate(zip(sigs, parts)):
                inner = s.inner
                c = _shift(cols, s.t, delay)[inner]
                b = _shift(base, s.t, delay)[inner]
                y = s.gyro[inner] - b + np.einsum("nak,k->na", c[:, :, 3:4], [f0])
                m = len(y)
                bias_cols = np.zeros((m, 3, 3 * len(sigs)))
                for a in range(3):
                    bias_cols[:, a, 3 * j + a] = 1.0
                rows_x.append(np.concatenate([c, bias_cols], axis=2).reshape(3 * m, -1))
                rows_y.append(y.reshape(-1))
            x, y = np.vstack(rows_x), np.concatenate(rows_y)
            sol, *_ = np.linalg.lstsq(x, y, rcond=None)
            ssr = float(np.sum((y - x @ sol) ** 2))
            if best is None or ssr < best[0]:
                best = (ssr, delay, sol, x, y)
        assert best is not None
        _, best_delay, sol, x, y = best
        theta = sol[:5]
        if it > 0 and abs(theta[3] - f0) < 1e-7:
            break
    e = y - x @ sol
    groups = np.repeat(np.concatenate([np.full(len(s.t) - 2, j) for j, s in enumerate(sigs)]), 3)
    lags = 3 * int(round(HAC_LAG_S / sigs[0].dt))
    cov = hac_covariance(x, e, lags, groups)[:5, :5]
    residuals, slip_models = [], []
    for j, s in enumerate(sigs):
        cols, base = _kin_columns(s, float(theta[3]))
        model = base + np.einsum("nak,k->na", cols, theta - np.array([0, 0, 0, theta[3], 0]))
        slip_models.append(model - s.omega_v)
        bias = sol[5 + 3 * j : 8 + 3 * j]
        r = np.full((len(s.t), 3), np.nan)
        r[s.inner] = s.gyro[s.inner] - _shift(model, s.t, best_delay)[s.inner] - bias
        residuals.append(r)
    return Kinematics(theta[0:3].copy(), float(theta[3]), float(theta[4]), best_delay, cov, residuals, slip_models)


@dataclass(frozen=True)
class Noise:
    ou_std: np.ndarray  # (3,) rad/s
    ou_std_half: np.ndarray  # (3,) 95 % half-widths
    ou_tau_s: float
    ou_tau_half: float
    rate_noise: float  # per-sample std of the AHRS rate, rad/s
    rate_noise_half: float
    angle_noise: float  # per-sample std of the AHRS angle, rad
    angle_noise_half: float
    ou: list[np.ndarray]  # per log (n, 3): the random slip's estimate (the residual smoothed), rad/s


def _ahrs_kappa(sig: Signals) -> float:
    """Variance of the AHRS's filtered white noise per unit variance of the raw noise."""
    a = lowpass_alpha(sig.lowpass_hz, 1.0 / sig.imu_rate_hz)
    return a / (2.0 - a)


def noise(sigs: list[Signals], kin: Kinematics) -> Noise:
    """Stage 2 (module docstring)."""
    dt = sigs[0].dt
    res = [r[np.all(np.isfinite(r), axis=1)] for r in kin.residuals]
    n_total = sum(len(r) for r in res)
    acov = np.zeros((OU_LAGS + 1, 3))
    for lag in range(OU_LAGS + 1):
        acov[lag] = sum(np.sum(r[lag:] * r[: len(r) - lag], axis=0) for r in res) / n_total
    lags = np.arange(1, OU_LAGS + 1)
    # one correlation time for all axes (as the plant has): fit log acov over lags, per-axis level
    rho_axes, var_axes = [], []
    for a in range(3):
        c = acov[1:, a]
        ok = c > 0
        if ok.sum() >= 3:
            slope, icpt = np.polyfit(lags[ok] * dt, np.log(c[ok]), 1)
            rho_axes.append(math.exp(slope * dt))
            var_axes.append(math.exp(icpt))
        else:
            rho_axes.append(math.nan)
            var_axes.append(0.0)
    weights = np.array(var_axes)
    rho = float(np.nansum(np.array(rho_axes) * weights) / weights.sum()) if weights.sum() > 0 else math.nan
    tau = -dt / math.log(rho) if 0 < rho < 1 else math.nan
    ou_var = np.array(var_axes)
    # large-sample variances of an AR(1) fit
    rho_half = Z95 * math.sqrt((1 - rho**2) / (3 * n_total)) if 0 < rho < 1 else math.nan
    tau_half = dt * rho_half / (rho * math.log(rho) ** 2) if 0 < rho < 1 else math.nan
    var_half = Z95 * ou_var * np.sqrt(2 * (1 + rho**2) / (1 - rho**2) / n_total) if 0 < rho < 1 else np.full(3, math.nan)
    ou_std = np.sqrt(ou_var)
    ou_std_half = var_half / (2 * np.maximum(ou_std, 1e-12))
    kappa = _ahrs_kappa(sigs[0])
    white = np.maximum(acov[0] - ou_var, 0.0)
    rate_noise = float(math.sqrt(np.mean(white) / kappa))
    # the variance of a variance estimate over n_total samples of each axis, the three axes pooled
    rate_noise_half = Z95 * rate_noise * math.sqrt(2.0 / (3 * n_total)) / 2 + float(np.std(np.sqrt(white / kappa)) / math.sqrt(3))
    ou_est = []
    for r in kin.residuals:
        sm = np.nan_to_num(r)
        if 0 < rho < 1:  # the random slip's conditional mean given its noisy samples: a first-order smoother both ways
            gain = 1.0 - rho
            fwd = sm.copy()
            for k in range(1, len(sm)):
                fwd[k] = fwd[k - 1] + gain * (sm[k] - fwd[k - 1])
            bwd = fwd.copy()
            for k in range(len(sm) - 2, -1, -1):
                bwd[k] = bwd[k + 1] + gain * (fwd[k] - bwd[k + 1])
            ou_est.append(bwd)
        else:
            ou_est.append(np.zeros_like(sm))
    angle_noise, angle_half = _angle_noise(sigs, kin, ou_est, kappa)
    return Noise(ou_std, ou_std_half, tau, tau_half, rate_noise, rate_noise_half, angle_noise, angle_half, ou_est)


def _angle_noise(sigs: list[Signals], kin: Kinematics, ou: list[np.ndarray], kappa: float) -> tuple[float, float]:
    """The AHRS angle noise from the attitude's steps: the step's rotation vector log(q_k^-1 q_k+1)
    less the modelled rate's integral; the filtered white noise e makes it e_k+1 - e_k, whose
    variance is 2 kappa sigma^2 (1 - (1 - a)^(2 m)) for m AHRS samples per control period."""
    steps = []
    for s, slip, o in zip(sigs, kin.slip_models, ou):
        model = _shift(s.omega_v + slip + o, s.t, kin.ahrs_delay_s)
        mid = 0.5 * (model[1:] + model[:-1]) * s.dt
        d = np.zeros((len(s.t) - 1, 3))
        dq, v = np.empty(4), np.empty(3)
        for k in range(len(s.t) - 1):
            att.conj_mul_into(s.quat[k], s.quat[k + 1], dq)
            att.log_into(dq, v)
            d[k] = v
        steps.append((d - mid)[2:-2])
    e = np.vstack(steps)
    a = lowpass_alpha(sigs[0].lowpass_hz, 1.0 / sigs[0].imu_rate_hz)
    m = max(1, round(sigs[0].imu_rate_hz * sigs[0].dt))
    factor = 2 * kappa * (1 - (1 - a) ** (2 * m))
    var = float(np.mean(e**2))
    sigma = math.sqrt(var / factor)
    half = Z95 * sigma * math.sqrt(2.0 / e.size) / 2
    return sigma, half


@dataclass(frozen=True)
class Dynamics:
    theta: np.ndarray  # [I_a, I_t, m r_x, m r_y, m r_z, F_roll, F_pitch, F_yaw] (kg m^2, kg m, N m)
    cov: np.ndarray
    mass: float
    mass_half: float
    delay_s: float
    delay_low_s: float
    delay_high_s: float


def _double_integral(u: np.ndarray, dt: float, pad: int) -> tuple[np.ndarray, np.ndarray]:
    """The knots' first and double integrals (U1, U2 at t_j, j from -pad) of u held over each period
    (the first command acting before t_0, as the plant takes it)."""
    up = np.vstack([np.repeat(u[:1], pad, axis=0), u])
    u1 = np.vstack([np.zeros((1, u.shape[1])), np.cumsum(up * dt, axis=0)])
    u2 = np.vstack([np.zeros((1, u.shape[1])), np.cumsum(u1[:-1] * dt + up * dt * dt / 2, axis=0)])
    return u1, u2


def _delayed_kernel_mean(sig: Signals, delay: float) -> np.ndarray:
    """(n, 6): the triangle-kernel mean (1 / T^2) int Phi_k(t) u(t - d) dt at each instant (exact
    for u held over each period), rows 1..n-2 valid."""
    dt = sig.dt
    pad = int(math.ceil(delay / dt)) + 3
    u1, u2 = _double_integral(sig.u, dt, pad)
    up = np.vstack([np.repeat(sig.u[:1], pad, axis=0), sig.u, sig.u[-1:]])

    def at(s: np.ndarray) -> np.ndarray:  # U2 at times s (absolute), s >= t_0 - pad T
        x = (s - sig.t[0]) / dt + pad
        j = np.floor(x).astype(int)
        eps = (x - j)[:, None] * dt
        return u2[j] + u1[j] * eps + up[j] * eps * eps / 2

    t = sig.t
    out = np.zeros((len(t), 6))
    out[1:-1] = (at(t[2:] - delay) - 2 * at(t[1:-1] - delay) + at(t[:-2] - delay)) / dt**2
    return out


def _kernel_mean(x: np.ndarray) -> np.ndarray:
    """The triangle-kernel mean of a signal linear between its samples: (x_k-1 + 4 x_k + x_k+1) / 6."""
    out = np.zeros_like(x)
    out[1:-1] = (x[:-2] + 4 * x[1:-1] + x[2:]) / 6
    return out


def _kernel_sign(w: np.ndarray, sub: int = 20) -> np.ndarray:
    """The triangle-kernel mean of tanh(w / smoothing) with w linear between its samples (n, 3)."""
    out = np.zeros_like(w)
    x = np.linspace(-1.0, 1.0, 2 * sub + 1)
    weight = 1.0 - np.abs(x)
    weight /= weight.sum()
    left, right = w[:-2], w[2:]
    mid = w[1:-1]
    for xi, wi in zip(x, weight):
        v = mid + xi * (right - mid) if xi >= 0 else mid - xi * (left - mid)
        out[1:-1] += wi * np.tanh(v / FRICTION_SMOOTHING)
    return out


def _dyn_rows(sig: Signals, true_rate: np.ndarray, g: float) -> tuple[np.ndarray, np.ndarray]:
    """The rotational regressors (3 m, 8) and the translational one (3 m,) of the inner rows."""
    inner = sig.inner
    a = sig.accel_rot[inner]
    w = true_rate
    b = _kernel_mean(sig.gravity_dir)[inner] * g
    sgn = _kernel_sign(w)[inner]
    pr = _kernel_mean(w[:, 0:1] * w[:, 2:3])[inner, 0]
    pq = _kernel_mean(w[:, 0:1] * w[:, 1:2])[inner, 0]
    m = len(a)
    x = np.zeros((m, 3, 8))
    x[:, 0, 0] = a[:, 0]
    x[:, 1, 0], x[:, 1, 1] = pr, a[:, 1] - pr
    x[:, 2, 0], x[:, 2, 1] = -pq, a[:, 2] + pq
    # m g (r x b) with theta[2:5] = m r
    x[:, 0, 3], x[:, 0, 4] = b[:, 2], -b[:, 1]
    x[:, 1, 4], x[:, 1, 2] = b[:, 0], -b[:, 2]
    x[:, 2, 2], x[:, 2, 3] = b[:, 1], -b[:, 0]
    for i in range(3):
        x[:, i, 5 + i] = sgn[:, i]
    lin = sig.accel_lin[inner] + np.array([0.0, 0.0, g])
    return x.reshape(3 * m, 8), lin.reshape(-1)


def dynamics(sigs: list[Signals], kin: Kinematics, noise_est: Noise, mech: MechanicalParams = MechanicalParams()) -> Dynamics:
    """Stage 3 (module docstring)."""
    g = mech.gravity_m_s2
    rows = [_dyn_rows(s, s.omega_v + slip + ou, g) for s, slip, ou in zip(sigs, kin.slip_models, noise_est.ou)]
    x_rot = np.vstack([r[0] for r in rows])
    x_lin = np.concatenate([r[1] for r in rows])
    step = sigs[0].plant_dt
    delays = np.arange(0.0, MAX_DELAY_S + step / 2, step)

    def fit(delay: float) -> tuple[float, float, np.ndarray, float, np.ndarray, np.ndarray]:
        u = np.vstack([_delayed_kernel_mean(s, delay)[s.inner] for s in sigs])
        y_rot, y_lin = u[:, 3:6].reshape(-1), u[:, 0:3].reshape(-1)
        th, *_ = np.linalg.lstsq(x_rot, y_rot, rcond=None)
        mass = float(x_lin @ y_lin / (x_lin @ x_lin))
        return float(np.sum((y_rot - x_rot @ th) ** 2)), float(np.sum((y_lin - mass * x_lin) ** 2)), th, mass, y_rot, y_lin

    fits = [fit(float(d)) for d in delays]
    ssr_rot = np.array([f[0] for f in fits])
    ssr_lin = np.array([f[1] for f in fits])
    n_rot, n_lin = x_rot.shape[0], len(x_lin)
    var_rot, var_lin = ssr_rot.min() / n_rot, ssr_lin.min() / n_lin
    score = ssr_rot / var_rot + ssr_lin / var_lin
    k = int(np.argmin(score))
    _, _, theta, mass, y_rot, y_lin = fits[k]
    e_rot = y_rot - x_rot @ theta
    groups = np.repeat(np.concatenate([np.full(len(s.t) - 2, j) for j, s in enumerate(sigs)]), 3)
    lags = 3 * int(round(HAC_LAG_S / sigs[0].dt))
    cov = hac_covariance(x_rot, e_rot, lags, groups)
    e_lin = y_lin - mass * x_lin
    mass_var = hac_covariance(x_lin[:, None], e_lin, lags, groups)[0, 0]
    # the delay's interval: the profile of the score, its curvature scaled by the residuals' colour
    inflation = _long_run_ratio(e_rot, lags, groups)
    limit = score[k] + stats.chi2.ppf(0.95, 1) * inflation
    inside = np.nonzero(score <= limit)[0]
    lo, hi = delays[inside.min()], delays[inside.max()]
    return Dynamics(theta, cov, mass, Z95 * math.sqrt(mass_var), float(delays[k]), float(lo - step / 2), float(hi + step / 2))


def _long_run_ratio(e: np.ndarray, lags: int, groups: np.ndarray) -> float:
    """The residuals' long-run variance over their variance (1 for white residuals)."""
    v0 = float(e @ e)
    s = v0
    for lag in range(1, lags + 1):
        same = groups[lag:] == groups[:-lag]
        s += 2 * (1.0 - lag / (lags + 1)) * float(e[lag:][same] @ e[:-lag][same])
    return max(s / v0, 1.0)
