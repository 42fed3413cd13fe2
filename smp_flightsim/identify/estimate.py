"""Estimating the rig's parameters from its logs' signals (`signals`), each with a 95 % confidence
interval and whether the logs made it observable (docs/rig.md, Identifying a rig).

Three stages, each on the previous one's result, run twice (`result.identify`):

1. **Kinematics** (Eq. 1 with the slip terms of `model.uncertainty`): the AHRS rate is the drive
   body rate omega_v plus the slip, seen through the AHRS's lag delta:
       gyro(t) = omega_v(t - delta) + sum_i (e_i(f) - s_i) R^T W_i q_dot_i + c R^T C q_dot_s + bias + ou + noise,
   e_i(f) = sqrt(1 + (R^T n_i)_z^2 ((1 - f)^-2 - 1)) - 1 the flattened sphere's radius excess at
   wheel i. Linear in the wheel slips s_i and the coupling error c, nearly so in the flattening f
   (solved by Gauss-Newton from its linearisation); delta by the least residual over a 1 ms grid.
   The residual is coloured (the random slip), so once stage 2 has its model the fit is
   generalised least squares (`Whitening`): ordinary least squares lets the slow random slip pull
   the wheel slips off by several times their interval.
2. **Noise**: the residual of stage 1 is the random slip (an Ornstein-Uhlenbeck process of std
   sigma per axis and one correlation time tau, AR(1) on the control grid, seen through the
   AHRS's low-pass) plus the AHRS's filtered white noise of raw std sigma_n. The five are the
   Whittle likelihood's maximum over the residuals' periodograms (Whittle 1953), their intervals
   from its Fisher information. The random slip itself is the Kalman / Rauch-Tung-Striebel
   smoother's estimate, with its error variance. The angle noise from the attitude's step residual
   (the AHRS's step against the drive rate's integral, the random slip taken out).
3. **Dynamics** (Eq. 2 in body form, linear in its parameters; Atkeson, An & Hollerbach 1986):
       I_a a_x                               + m g (r_y b_z - r_z b_y) + F_roll sgn(p)  = u_4(t - d)
       I_t a_y + (I_a - I_t) p r             + m g (r_z b_x - r_x b_z) + F_pitch sgn(q) = u_5(t - d)
       I_t a_z - (I_a - I_t) p q             + m g (r_x b_y - r_y b_x) + F_yaw sgn(r)   = u_6(t - d)
       m (a_lin + g e_z) = u_1..3(t - d)
   every term averaged with the triangle kernel of the drive rate's change (`signals`): u, held
   over each control period and delayed by d, exactly (as the second difference of its double
   integral), the others from their samples. The rates in the gyroscopic and friction terms are the
   true ones: the drive rate with stage 1's slip and stage 2's random slip, plus an offset per log
   and axis found with the rest (stage 1's bias takes the random slip's mean over the log; the
   friction's switching tells the true zero). sgn is its expectation given the rate's error
   (`_kernel_sign`). The delay d is the least weighted residual over the plant's steps (0 to
   100 ms), its interval from the profile of the residual.
Between the two runs the drive rate at each instant replaces the central difference's two-period
mean, with the first run's inertia and delay (`sharpened`).

Intervals: the least-squares covariance with the residuals' autocorrelation (Newey & West, 1987,
Bartlett weights over 0.5 s), since model and sensor errors are coloured, with the estimator's
resolution (`RESOLUTION`) added; stage 2's from the Whittle likelihood. A parameter is observable
when its interval's half-width is within its tolerance (`TOLERANCE`: 10 % of the estimate or an
absolute floor). A hand-written Newey-West: statsmodels would add a large dependency for twenty
lines.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np
from scipy import optimize, signal, special, stats

from smp_flightsim.geometry import attitude as att
from smp_flightsim.identify.signals import Signals
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.sensors import lowpass_alpha

Z95 = float(stats.norm.ppf(0.975))
DEG = math.pi / 180.0
HAC_LAG_S = 0.5
AHRS_DELAYS_S = np.arange(0.0, 0.0405, 0.001)
MAX_DELAY_S = 0.1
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

# The estimator's own resolution (file units, relative part and absolute part), added to the
# statistical half-width in quadrature: its error on noise-free logs (no random slip, no AHRS noise
# or bias), where the statistical interval is nearly nil, from the regressors' discretisation (the
# triangle kernel, the shifted and interpolated signals, the AHRS's low-pass as a lag, the
# instantaneous drive rate). Measured on six rigs drawn from campaigns/robustness-200.toml: wheel
# slips and coupling within 0.0011, flattening within 0.00015, friction within 0.2 %, inertia
# within 0.023 kg m^2, centre of mass within 0.0022 mm (docs/rig.md, Identifying a rig).
RESOLUTION: dict[str, tuple[float, float]] = {
    **{f"wheel_slip_{i}": (0.0, 0.0015) for i in (1, 2, 3)},
    "sphere_flattening": (0.0, 0.0002),
    "coupling_error": (0.0, 0.0015),
    **{f"friction_n_m_{a}": (0.005, 0.0) for a in ("roll", "pitch", "yaw")},
    "inertia_axial_kg_m2": (0.0, 0.05),
    "inertia_transverse_kg_m2": (0.0, 0.05),
    **{f"com_offset_mm_{a}": (0.0, 0.01) for a in ("x", "y", "z")},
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


def judged(name: str, value: float, half: float, why_not: str = "", interval: tuple[float, float] | None = None) -> Estimate:
    """The estimate with its 95 % interval: value +/- half, or `interval` when not symmetric (its
    larger side judged), widened by `RESOLUTION`; observable when within `TOLERANCE`."""
    rel, floor = TOLERANCE[name]
    value = float(value)
    low, high = (value - float(half), value + float(half)) if interval is None else (float(interval[0]), float(interval[1]))
    res_rel, res_abs = RESOLUTION.get(name, (0.0, 0.0))
    res = res_rel * abs(value) + res_abs
    low, high = value - math.hypot(value - low, res), value + math.hypot(high - value, res)
    half = max(value - low, high - value)
    ok = math.isfinite(half) and half <= max(rel * abs(value), floor)
    why = "" if ok else why_not or f"the logs leave it uncertain by +/-{half:.3g} (tolerance {max(rel * abs(value), floor):.3g})"
    return Estimate(value, low, high, ok, why)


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


def shift(x: np.ndarray, t: np.ndarray, delay: float) -> np.ndarray:
    """x (n, ...) at t - delay by linear interpolation along time (the first row held before t_0)."""
    flat = x.reshape(len(t), -1)
    out = np.column_stack([np.interp(t - delay, t, flat[:, j]) for j in range(flat.shape[1])])
    return out.reshape(x.shape)


def _excess(contact_z: np.ndarray, flattening: float) -> np.ndarray:
    """e_i = R / rho_i - 1 (n, 3) at flattening f."""
    g = (1.0 - flattening) ** -2 - 1.0
    return np.sqrt(1.0 + contact_z**2 * g) - 1.0


def kin_columns(sig: Signals, flattening: float) -> tuple[np.ndarray, np.ndarray]:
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


@dataclass(frozen=True)
class Whitening:
    """The filter that makes stage 1's residual (the random slip plus the AHRS noise, an ARMA(1, 1)
    per axis) white: its innovations (1 - rho L) / (1 - theta L) r / scale, theta = rho (1 - K)
    with K the steady-state Kalman gain and scale^2 the innovations' variance."""

    rho: float
    theta: np.ndarray  # (3,)
    scale: np.ndarray  # (3,)

    def apply(self, x: np.ndarray, axis: int) -> np.ndarray:
        """x (m, 3, ...) or (m, 3) filtered along time, per axis `axis` (its index in dim 1)."""
        return signal.lfilter([1.0, -self.rho], [1.0, -self.theta[axis]], x, axis=0) / self.scale[axis]


def slipped_rate(sig: Signals, params: np.ndarray) -> np.ndarray:
    """(n, 3) the drive rate with the slip of stage 1's params [s1, s2, s3, f, c] (Eq. 1's slip terms)."""
    cols, base = kin_columns(sig, float(params[3]))
    linear = np.array(params, dtype=np.float64)
    linear[3] = 0.0  # the flattening is in base already, at its value
    return base + np.einsum("nak,k->na", cols, linear)


def kinematics(sigs: list[Signals], whiten: Whitening | None = None) -> Kinematics:
    """Stage 1 (module docstring) over all logs at once (a bias per log and axis); with `whiten`
    generalised least squares (stage 2's model of the residual), else ordinary."""
    theta = np.zeros(5)
    best_delay = 0.0
    for it in range(4):
        f0 = float(theta[3])
        parts = [kin_columns(s, f0) for s in sigs]
        delays = AHRS_DELAYS_S if it == 0 else [best_delay]
        best = None
        for delay in delays:
            rows_x, rows_y = [], []
            for j, (s, (cols, base)) in enumerate(zip(sigs, parts)):
                inner = s.inner
                c = shift(cols, s.t, delay)[inner]
                b = shift(base, s.t, delay)[inner]
                y = s.gyro[inner] - b + np.einsum("nak,k->na", c[:, :, 3:4], [f0])
                m = len(y)
                bias_cols = np.zeros((m, 3, 3 * len(sigs)))
                for a in range(3):
                    bias_cols[:, a, 3 * j + a] = 1.0
                xj = np.concatenate([c, bias_cols], axis=2)
                if whiten is not None:
                    for a in range(3):
                        xj[:, a], y[:, a] = whiten.apply(xj[:, a], a), whiten.apply(y[:, a], a)
                rows_x.append(xj.reshape(3 * m, -1))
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
        model = slipped_rate(s, theta)
        slip_models.append(model - s.omega_v)
        bias = sol[5 + 3 * j : 8 + 3 * j]
        r = np.full((len(s.t), 3), np.nan)
        r[s.inner] = s.gyro[s.inner] - shift(model, s.t, best_delay)[s.inner] - bias
        residuals.append(r)
    return Kinematics(theta[0:3].copy(), float(theta[3]), float(theta[4]), best_delay, cov, residuals, slip_models)


@dataclass(frozen=True)
class Noise:
    ou_std: np.ndarray  # (3,) rad/s
    ou_std_ci: np.ndarray  # (3, 2) 95 % intervals (from the variance's, which may reach nil)
    ou_tau_s: float
    ou_tau_half: float
    rate_noise: float  # per-sample std of the AHRS rate, rad/s
    rate_noise_half: float
    angle_noise: float  # per-sample std of the AHRS angle, rad
    angle_noise_half: float
    ou: list[np.ndarray]  # per log (n, 3): the random slip's smoothed estimate, rad/s
    ou_post_var: np.ndarray  # (3,) the smoothed estimate's error variance, (rad/s)^2
    whitening: Whitening


@dataclass(frozen=True)
class AhrsFilter:
    """The AHRS's first-order low-pass y += a (x - y) at its rate, seen on the control grid."""

    a: float
    kappa: float  # filtered white noise's variance per unit raw variance, a / (2 - a)
    r1: float  # its correlation one control period apart, (1 - a)^m
    imu_per_control: float  # AHRS samples per control period m

    @staticmethod
    def of(sig: Signals) -> AhrsFilter:
        a = lowpass_alpha(sig.lowpass_hz, 1.0 / sig.imu_rate_hz)
        m = sig.imu_rate_hz * sig.dt
        return AhrsFilter(a, a / (2.0 - a), (1.0 - a) ** max(round(m), 1), m)

    def gain2(self, w: np.ndarray) -> np.ndarray:
        """|H|^2 of the filter at the control grid's angular frequencies w (rad per control period)."""
        z = np.exp(-1j * w / self.imu_per_control)
        return np.abs(self.a / (1.0 - (1.0 - self.a) * z)) ** 2


def log_spectrum(x: np.ndarray, w: np.ndarray, f: AhrsFilter, dt: float) -> np.ndarray:
    """log S (3, nf) of the residual's model at w: x = [sigma_roll..yaw^2 in (deg/s)^2 (their
    size: the variances may be nil), log tau, log sigma_n]."""
    var, tau, sn = np.abs(x[0:3]) * DEG**2, math.exp(x[3]), math.exp(x[4])
    rho = math.exp(-dt / tau)
    ou = var[:, None] * (1 - rho**2) / np.abs(1 - rho * np.exp(-1j * w)) ** 2 * f.gain2(w)
    white = f.kappa * sn**2 * (1 - f.r1**2) / np.abs(1 - f.r1 * np.exp(-1j * w)) ** 2
    return np.log(ou + white)


def noise(sigs: list[Signals], kin: Kinematics) -> Noise:
    """Stage 2 (module docstring): the Whittle likelihood of the residuals' periodograms."""
    dt = sigs[0].dt
    filt = AhrsFilter.of(sigs[0])
    grams = []  # (w, I (3, nf)) per log, the zero frequency (the bias) left out
    for r in kin.residuals:
        e = r[np.all(np.isfinite(r), axis=1)]
        n = len(e)
        spec = np.fft.rfft(e - e.mean(axis=0), axis=0)[1 : (n - 1) // 2 + 1]
        grams.append((2 * np.pi * np.arange(1, len(spec) + 1) / n, (np.abs(spec) ** 2 / n).T))

    def nll(x: np.ndarray) -> float:
        total = 0.0
        for w, gram in grams:
            ls = log_spectrum(x, w, filt, dt)
            total += float(np.sum(ls + gram * np.exp(-ls)))
        return total

    # start: the residual's variance split between the slip and the noise, a correlation time of 1 s
    var = np.mean([np.nanvar(r, axis=0) for r in kin.residuals], axis=0)
    x0 = np.concatenate([0.7 * var / DEG**2, [0.0, 0.5 * math.log(max(0.3 * float(var.mean()) / filt.kappa, 1e-14))]])
    fit = optimize.minimize(nll, x0, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-6, "maxiter": 4000, "maxfev": 6000})
    x = np.concatenate([np.abs(fit.x[0:3]), fit.x[3:]])
    # Whittle's Fisher information: sum over frequencies of dlogS_a dlogS_b (one-sided at a nil variance)
    grads = []
    for k in range(len(x)):
        step = max(1e-6, 1e-4 * abs(x[k]))
        dx = np.zeros_like(x)
        dx[k] = step
        lo = x - dx if k >= 3 or x[k] >= step else x
        grads.append(np.concatenate([((log_spectrum(x + dx, w, filt, dt) - log_spectrum(lo, w, filt, dt)) / (x[k] + step - lo[k])).ravel() for w, _ in grams]))
    g = np.array(grads)
    sd = np.sqrt(np.diag(np.linalg.pinv(g @ g.T)))
    sigma, tau, sn = np.sqrt(x[0:3]) * DEG, math.exp(x[3]), math.exp(x[4])
    sigma_ci = np.column_stack([np.sqrt(np.maximum(x[0:3] - Z95 * sd[0:3], 0.0)), np.sqrt(x[0:3] + Z95 * sd[0:3])]) * DEG
    rho = math.exp(-dt / tau)
    ou_est, post, whitening = _smoothed(kin.residuals, sigma, rho, filt.kappa * sn**2)
    angle_noise, angle_half = _angle_noise(sigs, kin, ou_est, filt)
    return Noise(sigma, sigma_ci, tau, Z95 * tau * sd[3], sn, Z95 * sn * sd[4], angle_noise, angle_half, ou_est, post, whitening)


def _smoothed(residuals: list[np.ndarray], sigma: np.ndarray, rho: float, noise_var: float) -> tuple[list[np.ndarray], np.ndarray, Whitening]:
    """The random slip's conditional mean given the residuals (the steady-state Kalman filter and
    Rauch-Tung-Striebel smoother of x+ = rho x + w, r = x + v, per axis), its error variance, and
    the filter's innovations as the residuals' whitening."""
    q = sigma**2 * (1 - rho**2)
    r = max(noise_var, 1e-18)
    # prior variance P of the steady state: P = rho^2 P r / (P + r) + q
    b = r * (1 - rho**2) - q
    p = (-b + np.sqrt(b**2 + 4 * q * r)) / 2
    k = p / (p + r)
    pf = (1 - k) * p
    gain = pf * rho / np.maximum(p, 1e-30)
    ps = (pf - gain**2 * p) / np.maximum(1 - gain**2, 1e-12)
    out = []
    for res in residuals:
        e = np.nan_to_num(res)
        xs = np.zeros_like(e)
        for a in range(3):
            xf = signal.lfilter([k[a]], [1.0, -(1 - k[a]) * rho], e[:, a])
            xs[:, a] = signal.lfilter([1 - gain[a] * rho], [1.0, -gain[a]], xf[::-1])[::-1]
        out.append(xs)
    return out, ps, Whitening(rho, rho * (1 - k), np.sqrt(p + r))


def _angle_noise(sigs: list[Signals], kin: Kinematics, ou: list[np.ndarray], filt: AhrsFilter) -> tuple[float, float]:
    """The AHRS angle noise from the attitude's steps: the step's rotation vector log(q_k^-1 q_k+1)
    less the modelled rate's integral; the filtered white noise e makes it e_k+1 - e_k, whose
    variance is 2 kappa sigma^2 (1 - r1) (`AhrsFilter`)."""
    steps = []
    for s, slip, o in zip(sigs, kin.slip_models, ou):
        model = shift(s.omega_v + slip + o, s.t, kin.ahrs_delay_s)
        mid = 0.5 * (model[1:] + model[:-1]) * s.dt
        d = np.zeros((len(s.t) - 1, 3))
        dq, v = np.empty(4), np.empty(3)
        for k in range(len(s.t) - 1):
            att.conj_mul_into(s.quat[k], s.quat[k + 1], dq)
            att.log_into(dq, v)
            d[k] = v
        steps.append((d - mid)[2:-2])
    e = np.vstack(steps)
    factor = 2 * filt.kappa * (1 - filt.r1)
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


def held_integrals(sig: Signals, delay: float) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """The double and first integrals (U2, U1) of u(t - delay) at given times, exact for u held
    over each period (the first command acting before t_0, as the plant takes it)."""
    dt = sig.dt
    pad = int(math.ceil(delay / dt)) + 3
    u1, u2 = _double_integral(sig.u, dt, pad)
    up = np.vstack([np.repeat(sig.u[:1], pad, axis=0), sig.u, sig.u[-1:]])

    def at(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x = (s - delay - sig.t[0]) / dt + pad
        j = np.floor(x).astype(int)
        eps = (x - j)[:, None] * dt
        return u2[j] + u1[j] * eps + up[j] * eps * eps / 2, u1[j] + up[j] * eps

    return at


def delayed_kernel_mean(sig: Signals, delay: float) -> np.ndarray:
    """(n, 6): the triangle-kernel mean (1 / T^2) int Phi_k(t) u(t - d) dt at each instant, rows
    1..n-2 valid: the second difference of U2."""
    at, t, dt = held_integrals(sig, delay), sig.t, sig.dt
    out = np.zeros((len(t), 6))
    out[1:-1] = (at(t[2:])[0] - 2 * at(t[1:-1])[0] + at(t[:-2])[0]) / dt**2
    return out


def sharpened(sigs: list[Signals], inertia_axial: float, inertia_transverse: float, delay_s: float) -> list[Signals]:
    """The logs with the drive rate at each instant instead of its mean over the central
    difference's two periods. That mean is omega(t_k) + (1 / 2T) int_-T^T alpha(t_k + y) (T - |y|)
    sgn(y) dy; the command's part of the acceleration alpha jumps each period (it is held), which
    makes the difference a noise of about 0.02 deg/s, as large as the AHRS's; it is taken out with
    the inertia and delay given (kg m^2, s): I^-1 (U2(t + T) - U2(t - T) - 2 T U1(t)) / 2T. (The
    stages' rates, done alike, moved no estimate: their part of the rotation is the coupling's, small.)"""
    inertia = np.array([inertia_axial, inertia_transverse, inertia_transverse])
    out = []
    for sig in sigs:
        at, t, dt = held_integrals(sig, delay_s), sig.t, sig.dt
        anti = np.zeros((len(t), 3))
        anti[1:-1] = ((at(t[2:])[0] - at(t[:-2])[0] - 2 * dt * at(t[1:-1])[1]) / (2 * dt))[:, 3:6]
        out.append(replace(sig, omega_v=sig.omega_v - anti / inertia))
    return out


def _kernel_mean(x: np.ndarray) -> np.ndarray:
    """The triangle-kernel mean of a signal linear between its samples: (x_k-1 + 4 x_k + x_k+1) / 6."""
    out = np.zeros_like(x)
    out[1:-1] = (x[:-2] + 4 * x[1:-1] + x[2:]) / 6
    return out


def _kernel_sign(w: np.ndarray, error_var: np.ndarray, sub: int = 20) -> np.ndarray:
    """The triangle-kernel mean of the friction's sign (n, 3) with w linear between its samples:
    its expectation given the rate's estimate w of error variance `error_var` (3,), erf(w / (sqrt2
    s)) with s^2 the error's variance plus the plant's tanh regularisation as a normal's (tanh(x /
    c) ~ erf(x / (sqrt2 c sqrt(2 / pi)))). Regressing on the expected sign, not the estimate's sign,
    keeps the friction unbiased where the rate passes zero (regression calibration)."""
    out = np.zeros_like(w)
    x = np.linspace(-1.0, 1.0, 2 * sub + 1)
    weight = 1.0 - np.abs(x)
    weight /= weight.sum()
    left, right = w[:-2], w[2:]
    mid = w[1:-1]
    scale = np.sqrt(2.0 * (error_var + 2.0 / math.pi * FRICTION_SMOOTHING**2))
    for xi, wi in zip(x, weight):
        v = mid + xi * (right - mid) if xi >= 0 else mid - xi * (left - mid)
        out[1:-1] += wi * special.erf(v / scale)
    return out


def dyn_rows(sig: Signals, true_rate: np.ndarray, error_var: np.ndarray, g: float) -> tuple[np.ndarray, np.ndarray]:
    """The rotational regressors (3 m, 8) and the translational one (3 m,) of the inner rows."""
    inner = sig.inner
    a = sig.accel_rot[inner]
    w = true_rate
    b = _kernel_mean(sig.gravity_dir)[inner] * g
    sgn = _kernel_sign(w, error_var)[inner]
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
    true_rates = [s.omega_v + slip + ou for s, slip, ou in zip(sigs, kin.slip_models, noise_est.ou)]
    sizes = [3 * (len(s.t) - 2) for s in sigs]
    # the rate's offset per log and axis: stage 1's bias takes the random slip's mean over the log
    # with the AHRS's bias, which the friction's switching at the true zero tells apart
    offsets = np.zeros((len(sigs), 3))

    def regressors(offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The rotational regressors, the translational one, and the rotational rows' derivatives
        by each offset per unit friction (3 m, 3 logs)."""
        rows = [dyn_rows(s, w + c, noise_est.ou_post_var, g) for s, w, c in zip(sigs, true_rates, offsets)]
        h = 1e-5
        d_sign = np.zeros((sum(sizes), 3 * len(sigs)))
        at = 0
        for j, (s, w, c) in enumerate(zip(sigs, true_rates, offsets)):
            ds = (_kernel_sign(w + c + h, noise_est.ou_post_var) - _kernel_sign(w + c - h, noise_est.ou_post_var))[s.inner] / (2 * h)
            for i in range(3):
                d_sign[at + i : at + sizes[j] : 3, 3 * j + i] = ds[:, i]
            at += sizes[j]
        return np.vstack([r[0] for r in rows]), np.concatenate([r[1] for r in rows]), d_sign

    x_rot, x_lin, d_sign = regressors(offsets)
    step = sigs[0].plant_dt
    delays = np.arange(0.0, MAX_DELAY_S + step / 2, step)
    commands = {float(d): np.vstack([delayed_kernel_mean(s, float(d))[s.inner] for s in sigs]) for d in delays}

    def offset_columns(theta: np.ndarray) -> np.ndarray:
        friction = np.tile(theta[5:8], len(sigs))
        return d_sign * friction[None, :]

    def fit(delay: float) -> tuple[float, float, np.ndarray, float, np.ndarray, np.ndarray]:
        u = commands[float(delay)]
        y_rot, y_lin = u[:, 3:6].reshape(-1), u[:, 0:3].reshape(-1)
        th, *_ = np.linalg.lstsq(x_rot, y_rot, rcond=None)
        mass = float(x_lin @ y_lin / (x_lin @ x_lin))
        return float(np.sum((y_rot - x_rot @ th) ** 2)), float(np.sum((y_lin - mass * x_lin) ** 2)), th, mass, y_rot, y_lin

    def search() -> tuple[np.ndarray, int, list]:
        fits = [fit(float(d)) for d in delays]
        ssr_rot = np.array([f[0] for f in fits])
        ssr_lin = np.array([f[1] for f in fits])
        score = ssr_rot / (ssr_rot.min() / x_rot.shape[0]) + ssr_lin / (ssr_lin.min() / len(x_lin))
        return score, int(np.argmin(score)), fits

    score, k, fits = search()
    for _ in range(4):  # Gauss-Newton on the offsets at the delay found
        theta, y_rot = fits[k][2], fits[k][4]
        x_full = np.hstack([x_rot, offset_columns(theta)])
        sol, *_ = np.linalg.lstsq(x_full, y_rot, rcond=None)
        offsets = offsets + sol[8:].reshape(len(sigs), 3)
        x_rot, x_lin, d_sign = regressors(offsets)
        score, k, fits = search()
        if np.max(np.abs(sol[8:])) < 1e-6:
            break
    _, _, theta, mass, y_rot, y_lin = fits[k]
    e_rot = y_rot - x_rot @ theta
    groups = np.repeat(np.concatenate([np.full(len(s.t) - 2, j) for j, s in enumerate(sigs)]), 3)
    lags = 3 * int(round(HAC_LAG_S / sigs[0].dt))
    cov = hac_covariance(np.hstack([x_rot, offset_columns(theta)]), e_rot, lags, groups)[:8, :8]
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
