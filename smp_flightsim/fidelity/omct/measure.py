"""Flying and measuring the objective motion cueing test (the package docstring): each run through
the product's chain and its Fourier coefficients, the responses with their noise and amplitude
dependence, the runs' checks and the whole test."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from cueing.washout import Washout, aircraft_to_platform_axes
from smp_flightsim.closedloop.flight import initial_state, reference_from_trajectory
from smp_flightsim.closedloop.loop import SimConfig, control_times, simulate
from smp_flightsim.closedloop.platform import platform_limits
from smp_flightsim.control.registry import make_controller
from smp_flightsim.fidelity.motion import head_motion, specific_force_at_head
from smp_flightsim.fidelity.omct.design import (
    INPUTS,
    NEIGHBOURS,
    ROTATIONS,
    TRANSLATIONS,
    Case,
    OmctConfig,
    Plan,
    RotationAllowance,
    _axis,
    _kind,
    aircraft_motion,
    cases,
    plan,
    rotation_allowance,
)
from smp_flightsim.model.params import GRAVITY_M_S2
from smp_flightsim.model.plant import PlantParams, describe_flags
from smp_flightsim.model.rig import resolve
from smp_flightsim.pool import parallel_map
from smp_flightsim.runlog.columns import QUAT

# name -> (input, output: "rate" or "force", output axis 0..2 forward-left-up)
RESPONSES: dict[str, tuple[str, str, int]] = {
    "roll": ("roll", "rate", 0), "pitch": ("pitch", "rate", 1), "yaw": ("yaw", "rate", 2),
    "surge": ("surge", "force", 0), "sway": ("sway", "force", 1), "heave": ("heave", "force", 2),
    "pitch->surge": ("pitch", "force", 0), "roll->sway": ("roll", "force", 1),
    "surge->pitch": ("surge", "rate", 1), "sway->roll": ("sway", "rate", 0),
}  # fmt: skip
DIRECT = INPUTS
CROSS = ("pitch->surge", "roll->sway", "surge->pitch", "sway->roll")
UNITS = {"rate": "rad/s", "force": "m/s^2"}
RESOLVED_NOISE_SHARE = 0.1  # a gain is resolved when its noise estimate is at most this share of it
AMPLITUDE_BOUND = 0.02  # |H / H_small - 1| beyond this by more than 3 noise estimates: flagged amplitude-dependent
LINEAR_SHARE_WARN = 0.2  # a translational limit used beyond this in the measurement window is warned about (tanh: > 1 %)
TRANSLATION_LIMITS = ("washout_input", "position", "velocity", "acceleration")


def fourier_coefficient(t_s: np.ndarray, y: np.ndarray, omega_rad_s: float) -> complex | np.ndarray:
    """The complex amplitude c of y's component at w over the samples, y ~ m + Re(c e^{j w t})
    (a sin(w t + phi) gives a e^{j (phi - pi/2)}), by least squares on [1, cos, sin]: over whole
    periods the Fourier coefficient (2 / N) sum y e^{-j w t}, and exact for a sinusoid plus a
    constant also when a period is not a whole number of samples. y (n,) -> () or (n, k) -> (k,)."""
    wt = omega_rad_s * np.asarray(t_s, dtype=np.float64)
    basis = np.column_stack([np.ones_like(wt), np.cos(wt), np.sin(wt)])
    coef = np.linalg.lstsq(basis, np.asarray(y, dtype=np.float64), rcond=None)[0]
    return coef[1] - 1j * coef[2]


def bin_frequencies(p: Plan) -> np.ndarray:
    """w, then the noise bins w (M + k) / M for k in `NEIGHBOURS` (rad/s)."""
    return p.omega_rad_s * np.array([1.0] + [(p.periods + k) / p.periods for k in NEIGHBOURS])


@dataclass(frozen=True)
class CaseMeasurement:
    """One run (its input, fraction and amplitude, `Case`): the coefficients at `bin_frequencies`
    (rows) of the aircraft's and the platform's rates (columns 0-2, rad/s) and specific force (3-5,
    m/s^2), cockpit axes; its checks: control steps with a limit flag and which, the largest cue gap
    (rad), and the peak share of each limit (name -> share) over the run and over the measurement
    window."""

    input: str | None
    fraction: float
    amplitude: float
    omega_rad_s: float
    aircraft: np.ndarray  # (1 + len(NEIGHBOURS), 6) complex
    platform: np.ndarray  # (1 + len(NEIGHBOURS), 6) complex
    limit_steps: int
    limits_hit: tuple[str, ...]
    cue_gap_max_rad: float
    shares_run: dict[str, float]
    shares_window: dict[str, float]


def _coefficients(t: np.ndarray, y: np.ndarray, bins: np.ndarray) -> np.ndarray:
    return np.array([fourier_coefficient(t, y, w) for w in bins])


def force_coefficients(
    t_s: np.ndarray, force: np.ndarray, gravity: np.ndarray, bins_rad_s: np.ndarray, dt_s: float
) -> np.ndarray:
    """(bins, 3) the coefficients of the platform's specific force (n, 3) at each bin frequency,
    its inertial part (force - gravity, the latter R^T g e_z) divided by sinc(w dt): what
    central differences of the velocity (`head_motion`) took off a sine's acceleration."""
    sinc = np.sin(bins_rad_s * dt_s) / (bins_rad_s * dt_s)
    g = _coefficients(t_s, gravity, bins_rad_s)
    return g + (_coefficients(t_s, force, bins_rad_s) - g) / sinc[:, None]


def measure(case: Case) -> CaseMeasurement:
    """Fly one case through the product's chain and analyse it (package docstring); a pure task
    (`parallel_map`)."""
    cfg, p = case.config, case.plan
    dt = cfg.dt_s
    duration = p.duration_s(dt)
    grid = control_times(duration, dt)
    tr = aircraft_motion(case.input, p.omega_rad_s, case.amplitude, grid)
    res, ref = reference_from_trajectory(tr, cfg.washout, duration, cfg.control_rate_hz, cfg.plant_rate_hz, cfg.cueing)
    rig = resolve(cfg.uncertainty)
    plant = PlantParams(uncertainty=rig.uncertainty, sensors=rig.sensors, plant_rate_hz=cfg.plant_rate_hz)
    config = SimConfig(duration, cfg.control_rate_hz, cfg.seed)
    log = simulate(make_controller(cfg.controller), ref, plant, config, initial_state(ref, plant))
    hm = head_motion(log)
    if hm.aircraft_rate_rad_s is None or hm.aircraft_force_m_s2 is None or len(hm.time_s) != len(log.data["time_s"]):
        raise AssertionError("the run log lost some of the aircraft's motion (aircraft_* columns or rows)")
    t = hm.time_s
    win = (t >= p.settle_s - 1e-9) & (t < p.settle_s + p.measure_s - 1e-9)
    tw = t[win]
    bins = bin_frequencies(p)
    aircraft = _coefficients(tw, np.hstack([hm.aircraft_rate_rad_s, hm.aircraft_force_m_s2])[win], bins)
    n = len(t)
    gravity = specific_force_at_head(log.array(QUAT), np.zeros((n, 3)), hm.platform_rate_rad_s, np.zeros((n, 3)))  # R^T g e_z
    force = force_coefficients(tw, hm.platform_force_m_s2[win], gravity[win], bins, dt)
    platform = np.hstack([_coefficients(tw, hm.platform_rate_rad_s[win], bins), force])
    flags = np.nan_to_num(log.data["limit_flags"]).astype(np.int64)
    wo = Washout(cfg.washout, platform_limits(), dt)
    lim = wo.limits
    down = np.array([0.0, 0.0, GRAVITY_M_S2])
    a_ned = Rotation.from_quat(tr.quaternion_wxyz, scalar_first=True).apply(tr.specific_force_body_m_s2) + down
    series = {  # each (n, 3) in its limit's units, and the limit; the washout's input as it scales it (heading 0)
        "washout_input": (np.asarray(cfg.washout.scale) * aircraft_to_platform_axes(a_ned), wo.input_limit),
        "position": (res.pose[:, 0:3], np.asarray(lim.position_m)),
        "velocity": (res.rate[:, 0:3], np.asarray(lim.velocity_m_s)),
        "acceleration": (res.accel[:, 0:3], np.asarray(lim.acceleration_m_s2)),
    }  # fmt: skip
    assert ref.rotation is not None
    demand = ref.rotation.result.demand
    shares_run = {k: float(np.max(np.abs(v) / lim_k)) for k, (v, lim_k) in series.items()}
    shares_run |= {"wheel_rate": float(demand[:, 0].max()), "wheel_accel": float(demand[:, 1].max())}
    shares_window = {k: float(np.max(np.abs(v[win]) / lim_k)) for k, (v, lim_k) in series.items()}
    shares_window |= {"wheel_rate": float(demand[win, 0].max()), "wheel_accel": float(demand[win, 1].max())}
    mask = int(np.bitwise_or.reduce(flags))
    return CaseMeasurement(case.input, case.fraction, case.amplitude, p.omega_rad_s, aircraft, platform, int(np.count_nonzero(flags)), tuple(describe_flags(mask)),
                           float(np.max(ref.rotation.result.gap_rad)), shares_run, shares_window)  # fmt: skip


def unwrapped_phase_deg(h: np.ndarray) -> np.ndarray:
    """The phase (deg) of responses h over increasing frequency, continuous from the highest
    frequency's (in (-180, 180]) down; 0 where h is 0."""
    return np.where(np.asarray(h) == 0, 0.0, np.degrees(np.unwrap(np.angle(np.asarray(h))[::-1])[::-1]))


def phase_near_deg(h: np.ndarray, reference_deg: np.ndarray | None) -> np.ndarray:
    """The phase (deg) of h on the branch nearest reference_deg (so that a noisy point cannot
    wander by whole turns); in (-180, 180] without a reference."""
    wrapped = np.degrees(np.angle(np.asarray(h)))
    return wrapped if reference_deg is None else wrapped + 360.0 * np.round((reference_deg - wrapped) / 360.0)


@dataclass(frozen=True)
class Response:
    """One response over the frequencies: h (null run removed), raw (not), noise (its estimate,
    per unit input), expected (the ideal, designed or aircraft's response; None where that is
    0, the translational cross-couplings), aircraft (the aircraft's own, for a cross-coupling);
    small and small_noise the same as h and noise at `OmctConfig.small_fraction` of the
    amplitude; units of the gain."""

    name: str
    units: str
    h: np.ndarray
    raw: np.ndarray
    noise: np.ndarray
    expected: np.ndarray | None
    expected_label: str
    aircraft: np.ndarray | None
    small: np.ndarray
    small_noise: np.ndarray

    @property
    def dependence(self) -> np.ndarray:
        """|h / small - 1|, the amplitude dependence (0 where both are 0, inf where only small is)."""
        d = np.abs(self.h - self.small)
        return np.divide(d, np.abs(self.small), out=np.where(d == 0.0, 0.0, np.inf), where=self.small != 0)

    @property
    def dependence_noise(self) -> np.ndarray:
        """The noise estimate of `dependence`: h's and small's relative noise estimates added in
        quadrature, times |h / small| (inf where small is 0)."""
        a = np.abs(self.small)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(a > 0, np.hypot(self.noise / a, np.abs(self.h) * self.small_noise / a**2), np.inf)

    @property
    def amplitude_dependent(self) -> np.ndarray:
        """Where the gain is resolved at both amplitudes and `dependence` is beyond
        `AMPLITUDE_BOUND` by more than three of its noise estimates (flagged `!`)."""
        return self._both_resolved & (self.dependence - 3.0 * self.dependence_noise > AMPLITUDE_BOUND)

    @property
    def dependence_resolved(self) -> np.ndarray:
        """Where the noise does not decide the dependence's side of the bound: flagged, or the gain
        resolved at both amplitudes and the dependence within `AMPLITUDE_BOUND` by more than three
        noise estimates (else `*`)."""
        return self.amplitude_dependent | (
            self._both_resolved & (self.dependence + 3.0 * self.dependence_noise <= AMPLITUDE_BOUND)
        )

    @property
    def _both_resolved(self) -> np.ndarray:
        return self.resolved & (self.small_noise <= RESOLVED_NOISE_SHARE * np.abs(self.small))

    @property
    def gain(self) -> np.ndarray:
        return np.abs(self.h)

    @property
    def expected_phase_deg(self) -> np.ndarray | None:
        return None if self.expected is None else unwrapped_phase_deg(self.expected)

    @property
    def phase_deg(self) -> np.ndarray:
        """On the branch of the expected curve's phase (`phase_near_deg`)."""
        return phase_near_deg(self.h, self.expected_phase_deg)

    @property
    def raw_phase_deg(self) -> np.ndarray:
        return phase_near_deg(self.raw, self.expected_phase_deg)

    @property
    def small_phase_deg(self) -> np.ndarray:
        return phase_near_deg(self.small, self.expected_phase_deg)

    @property
    def resolved(self) -> np.ndarray:
        """Where the noise estimate is at most `RESOLVED_NOISE_SHARE` of the gain."""
        return self.noise <= RESOLVED_NOISE_SHARE * self.gain


@dataclass(frozen=True)
class OmctResult:
    """The test's outcome: per frequency its `Plan`, per input its amplitudes (rad for a rotation's
    angle, m/s^2; the rule's, the small runs' are `small_fraction` of them), per name its
    `Response`, every run's `CaseMeasurement`, the checks' warnings (`check`: each makes the
    command exit 1)."""

    config: OmctConfig
    plans: tuple[Plan, ...]
    amplitudes: dict[str, np.ndarray]
    responses: dict[str, Response]
    measurements: tuple[CaseMeasurement, ...]
    warnings: tuple[str, ...]
    allowance: RotationAllowance

    @property
    def frequencies_rad_s(self) -> np.ndarray:
        return np.array([p.omega_rad_s for p in self.plans])

    @property
    def amplitude_dependent(self) -> list[tuple[str, float]]:
        """(response, w rad/s) of every point flagged amplitude-dependent (`Response.amplitude_dependent`)."""
        return [
            (n, float(w))
            for n, resp in self.responses.items()
            for w, bad in zip(self.frequencies_rad_s, resp.amplitude_dependent)
            if bad
        ]


def amplitude_warning(r: OmctResult) -> str | None:
    """One line on the points flagged amplitude-dependent, None when there are none: a property of
    the controlled platform, not a failure of the test (the command's exit status stays 0)."""
    bad = r.amplitude_dependent
    if not bad:
        return None
    points = len(r.responses) * len(r.plans)
    where = ", ".join(f"{n} at {w:.3g}" for n, w in bad)
    return (f"{len(bad)} of {points} points depend on the input's amplitude by more than {AMPLITUDE_BOUND:.0%} (|H / H_small - 1|, "
            f"H_small at {r.config.small_fraction:g} of the amplitude; marked !): {where} rad/s. The controlled platform is not linear "
            "there (the figures are the response at the stated amplitudes); a property of the controller and plant, not a failure of "
            "the test: the exit status stays 0 for it")  # fmt: skip


def _column(kind: str, axis: int) -> int:
    return axis + (3 if kind == "force" else 0)


def _response(runs: list[CaseMeasurement], null: list[CaseMeasurement], ucol: int, col: int) -> tuple[np.ndarray, ...]:
    """Per frequency (runs and their null runs): u (the input's coefficient, column ucol), y (the
    output's at every bin, column col, (n_freq, bins)), h = (y - y_null) / u at w and its noise
    estimate (the difference's rms over the noise bins, per unit input)."""
    u = np.array([m.aircraft[0, ucol] for m in runs])
    y = np.array([m.platform[:, col] for m in runs])
    d = y - np.array([m.platform[:, col] for m in null])
    return u, y, d[:, 0] / u, np.sqrt(np.mean(np.abs(d[:, 1:]) ** 2, axis=1)) / np.abs(u)


def assemble(cfg: OmctConfig, measured: list[CaseMeasurement], allowance: RotationAllowance) -> OmctResult:
    """The responses and checks from the runs' measurements (package docstring)."""
    by = {(m.input, m.fraction, m.omega_rad_s): m for m in measured}
    freqs, small = cfg.frequencies_rad_s, cfg.small_fraction
    amplitudes = {name: np.array([by[(name, 1.0, w)].amplitude for w in freqs]) for name in INPUTS}
    null = [by[(None, 1.0, w)] for w in freqs]
    responses: dict[str, Response] = {}
    for rname, (inp, kind, axis) in RESPONSES.items():
        col, ucol = _column(kind, axis), _column(_kind(inp), _axis(inp))
        u, y, h, noise = _response([by[(inp, 1.0, w)] for w in freqs], null, ucol, col)
        _, _, h_small, noise_small = _response([by[(inp, small, w)] for w in freqs], null, ucol, col)
        aircraft = np.array([by[(inp, 1.0, w)].aircraft[0, col] for w in freqs]) / u if rname in CROSS else None
        if rname in ROTATIONS:
            expected, label = np.ones(len(freqs), dtype=complex), "ideal 1:1"
        elif rname in TRANSLATIONS:
            expected, label = np.asarray(cfg.washout.designed_response(axis, np.array(freqs))), "washout design (continuous)"
        elif inp in ROTATIONS:
            expected, label = aircraft, "the aircraft's own"
        else:
            expected, label = None, "none: the aircraft's own is 0"
        units = f"({UNITS[kind]})/({UNITS[_kind(inp)]})"
        responses[rname] = Response(rname, units, h, y[:, 0] / u, noise, expected, label, aircraft, h_small, noise_small)
    plans = tuple(plan(w, cfg) for w in freqs)
    return OmctResult(cfg, plans, amplitudes, responses, tuple(measured), tuple(check(measured)), allowance)


def run_name(m: CaseMeasurement) -> str:
    return f"{m.input or 'null run'}{'' if m.fraction == 1.0 else f' at {m.fraction:g} of the amplitude'} at {m.omega_rad_s:.3g} rad/s"


def check(measured: list[CaseMeasurement]) -> list[str]:
    """One line per run that hit a limit (a limit flag on any control step), cut the aircraft's
    rotation (cue gap) or used a translational limit beyond `LINEAR_SHARE_WARN` while measured:
    the conditions that make the command exit 1."""
    out = []
    for m in sorted(measured, key=lambda m: (m.omega_rad_s, INPUTS.index(m.input) if m.input else -1, -m.fraction)):
        what = run_name(m)
        if m.limit_steps:
            out.append(f"{what}: a platform limit acted on {m.limit_steps} control steps ({', '.join(m.limits_hit)})")
        if m.cue_gap_max_rad > 1e-9:
            gap = math.degrees(m.cue_gap_max_rad)
            out.append(f"{what}: the rotation stage cut the aircraft's motion (cue gap up to {gap:.3g} deg)")
        over = ", ".join(f"{k} {v:.0%}" for k, v in m.shares_window.items() if v > LINEAR_SHARE_WARN and k in TRANSLATION_LIMITS)
        if over:
            out.append(f"{what}: beyond {LINEAR_SHARE_WARN:.0%} of a limit while measured ({over})")
    return out


def run_omct(cfg: OmctConfig = OmctConfig(), jobs: int = 2) -> OmctResult:
    """The test: every case in `jobs` processes (package docstring)."""
    allowance = rotation_allowance()
    todo = cases(cfg, allowance)
    warm_up = Case(None, 1.0, 0.0, Plan(max(cfg.frequencies_rad_s), 0.0, cfg.min_periods), cfg)
    measure(warm_up)  # compiled here, before the pool forks
    return assemble(cfg, parallel_map(measure, todo, jobs), allowance)
