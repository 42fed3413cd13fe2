"""Perceptual cueing: the cockpit's tilt chosen by optimisation so that what the pilot perceives on
the platform matches what the aircraft's pilot perceives (`--cueing perceptual`).

The decision is the tilt D (`cueing.tilt`: R_p = R_a D, f_p = D^T h, omega_p = D^T omega_a +
omega_D) on knots every 1 / `sample_hz` s. The translation is the washout's, within the box, taken
as given (it is in h); the rotation stage after this one keeps the attitude within the wheels'
capability, so nothing chosen here can exceed the rig. Over the knots it minimises
    sum_k dt [ |W_f (O * (f_p - f_a))_k|^2 + |W_w (C * (omega_p - omega_a))_k|^2
               + w_tilt |delta_k|^2 + w_rate |omega_D,k|^2 ]  + slack penalties
with O and C the otolith and canal models (`cueing.perception`, per axis, held over a knot
interval) run on the differences (the models are linear, so this is the perceived error, the
otoliths starting in the first difference's steady state and the canals at rest as in the report),
W_f and W_w the weights over the perception thresholds, and soft bounds: the perceived rate error
within `rate_margin` of the canal thresholds (beyond it at rho (s / thr)^2 + rho_1 s / thr per
second), the tilt rate |omega_D| within `tilt_rate_rad_s` per axis (the tilt-perception threshold,
3 deg/s; beyond it at rho (s / threshold)^2).

f_p and omega_p are not linear in D: each pass linearises them about the current tilt D_n
(D = D_n exp(eps), f_p ~ f_n + hat(f_n) eps, omega_p ~ omega_pn + hat(omega_pn) eps + eps_dot,
eps_dot by forward differences between knots), solves the quadratic programme in eps within a
trust region (|eps| <= trust per knot and axis) with Clarabel, and moves D_n to D_n exp(eps) when
that lowers the objective evaluated without linearising (`merit`), halving the trust region when it
does not: sequential quadratic programming from the tilt rule's D (`tilt.tilt_rule`), until the
step is below `tol_rad` (converged) or `max_passes` (said: `Plan.converged`).

The solver is Clarabel (clarabel.org; the `clarabel` package, an interior-point solver for convex
QPs and cones, Oxford Control Group): measured on this problem (the turn, 601 knots, 14 424
variables, 21 636 constraints), Clarabel 0.11.1 solved in 16 iterations and 0.46 s; piqp 0.7.0 in 72
iterations and 0.94 s; OSQP 1.1.3 (ADMM) stopped at its 20 000 iterations (14 s) without meeting
even 1e-3 (the weights span the thresholds' squares: ill-conditioned for a first-order method);
casadi/IPOPT and do-mpc (on casadi) are general nonlinear solvers for what is a sequence of convex
QPs here, and far heavier. The states of the perception models are variables, so the problem is
sparse and grows linearly with the knots.

Offline the whole flight is known and is the horizon (`plan_offline`: a preview of everything to
come). The defaults and why: `sample_hz` 10 (the canal's short constant is 0.1 s; the tilt moves
at a few deg/s, so knots every 0.1 s lose nothing the spline between them cannot give); weights 1
on the specific force and on the rotation, both per threshold (a threshold's worth of error on
either costs the same); w_tilt 0.02 per rad^2 (the tilt comes back to one to one when nothing is
gained by holding it: a sustained offset is otherwise free, the canals do not sense a constant
rate); w_rate 0.05 per (tilt threshold)^2 (smooth tilting); rho 20 and rho_1 3000, the perceived
rate error bounded at 0.8 of the canal thresholds: the linear term is an exact penalty (Nocedal &
Wright, 17.2): below its price the bound holds exactly, so no rotation is perceived that the
aircraft's pilot does not perceive where keeping that costs less than rho_1 per threshold-second
(a turn's roll-in), and a lower rho_1 lets a loop pay for rotation to keep the cockpit upright (no
reversed heave). The margin covers what the knots do not see (the spline between them, the
controller's tracking): measured on the platform, 0.9 let the turn's roll-in reach 3.02 deg/s of
perceived roll error (threshold 3.0), 0.8 keeps it below. docs/cueing.md has the measurements
(rho 50 without rho_1: 3.9 deg/s on the turn; the loop over rho_1 300, 1000, 3000).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from scipy import sparse
from scipy.spatial.transform import Rotation

from cueing.filters import controllable_form, zero_order_hold
from cueing.perception import CanalParams, OtolithParams
from cueing.tilt import TiltOffset, TiltParams, TiltState, offset_on_grid, tilt_rule, tilt_step
from smp_flightsim.files import Table, load_toml

RATE_THRESHOLD_RAD_S = (math.radians(3.0), math.radians(3.6), math.radians(2.6))  # Reid & Nahon's, as the report's
FORCE_THRESHOLD_M_S2 = (0.17, 0.17, 0.28)
SOLVED = ("Solved", "AlmostSolved")  # Clarabel's statuses of a solution


@dataclass(frozen=True)
class PerceptualParams:
    """Weights, thresholds, knot rate and solver settings of the optimiser (module docstring: the
    defaults and why). Units: rad/s, m/s^2, s, Hz; weights are dimensionless (per threshold^2)."""

    force_weight: tuple[float, float, float] = (1.0, 1.0, 1.0)  # surge, sway, heave
    rate_weight: tuple[float, float, float] = (1.0, 1.0, 1.0)  # roll, pitch, yaw
    tilt_weight: float = 0.02
    tilt_rate_weight: float = 0.05
    slack_weight: float = 20.0
    slack_linear_weight: float = 3000.0
    rate_threshold_rad_s: tuple[float, float, float] = RATE_THRESHOLD_RAD_S
    force_threshold_m_s2: tuple[float, float, float] = FORCE_THRESHOLD_M_S2
    rate_margin: float = 0.8  # the perceived rate error is kept below this share of the threshold
    tilt_rate_rad_s: float = math.radians(3.0)
    sample_hz: float = 10.0
    trust_rad: float = 0.5
    tol_rad: float = 2e-3
    max_passes: int = 30
    horizon_s: float = 3.0  # live only (`cueing.receding`): how far each plan looks ahead
    replan_s: float = 0.5  # live only: a plan is asked this often, to start this long after it is asked
    canal: CanalParams = field(default_factory=CanalParams)
    otolith: OtolithParams = field(default_factory=OtolithParams)

    def __post_init__(self) -> None:
        triples = (self.force_weight, self.rate_weight, self.rate_threshold_rad_s, self.force_threshold_m_s2)
        if not all(len(t) == 3 and all(v >= 0 and math.isfinite(v) for v in t) for t in triples):
            raise ValueError("perceptual weights and thresholds must be three non-negative numbers each")
        if not all(v > 0 for v in (*self.rate_threshold_rad_s, *self.force_threshold_m_s2)):
            raise ValueError("perceptual thresholds must be positive")
        scalars = (self.tilt_weight, self.tilt_rate_weight, self.slack_weight, self.slack_linear_weight)
        if not all(v >= 0 and math.isfinite(v) for v in scalars):
            raise ValueError("perceptual tilt, tilt-rate and slack weights must be non-negative")
        if not (0 < self.rate_margin <= 1 and 0 < self.tilt_rate_rad_s < 10 and 1 <= self.sample_hz <= 100):
            raise ValueError("perceptual rate_margin must lie in (0, 1], tilt_rate in (0, 10) rad/s, sample rate in [1, 100] Hz")
        if not (0 < self.trust_rad <= 1 and 0 < self.tol_rad < self.trust_rad and 1 <= self.max_passes <= 100):
            raise ValueError("perceptual trust region must lie in (0, 1] rad, the tolerance below it, passes in [1, 100]")
        if not (0.05 <= self.replan_s <= 10 and 2 * self.replan_s <= self.horizon_s <= 60 and self.horizon_s * self.sample_hz >= 2):
            raise ValueError("perceptual replan_s must lie in [0.05, 10] s and horizon_s in [2 replan_s, 60] s (two knots at least)")


class PerceptualFileError(ValueError):
    """A perceptual-cueing file that cannot be used; one line naming the file (and the line)."""


_DEG_KEYS = {"rate_threshold_deg_s": "rate_threshold_rad_s", "tilt_rate_deg_s": "tilt_rate_rad_s"}


def perceptual_params_from_dict(d: Mapping[str, object] | Table, base: PerceptualParams = PerceptualParams()) -> PerceptualParams:
    """Override `base` with a parsed file's keys: force_weight, rate_weight = [3 numbers],
    tilt_weight, tilt_rate_weight, slack_weight, slack_linear_weight, rate_margin, sample_hz, trust_rad,
    tol_rad, max_passes, force_threshold_m_s2 = [3], rate_threshold_deg_s = [3], tilt_rate_deg_s
    (degrees at this edge), horizon_s, replan_s (live)."""
    triples = ("force_weight", "rate_weight", "force_threshold_m_s2", "rate_threshold_deg_s")
    scalars = ("tilt_weight", "tilt_rate_weight", "slack_weight", "slack_linear_weight", "rate_margin", "sample_hz", "trust_rad", "tol_rad", "tilt_rate_deg_s",
               "horizon_s", "replan_s")
    t = Table.of(d).only(*triples, *scalars, "max_passes")
    changes: dict[str, object] = {}
    for key in triples:
        if key in t:
            three = t.numbers(key, 3)
            changes[_DEG_KEYS.get(key, key)] = tuple(math.radians(x) for x in three) if key in _DEG_KEYS else three
    for key in scalars:
        if key in t:
            one = t.number(key)
            changes[_DEG_KEYS.get(key, key)] = math.radians(one) if key in _DEG_KEYS else one
    if "max_passes" in t:
        changes["max_passes"] = int(t.number("max_passes"))
    return replace(base, **changes)  # type: ignore[arg-type]


def load_perceptual_params(path: str | Path, base: PerceptualParams = PerceptualParams()) -> PerceptualParams:
    """A perceptual-cueing file (the keys of `perceptual_params_from_dict`) over `base`;
    `PerceptualFileError` naming the file (and the line where known) on any problem."""
    return load_toml(Path(path), PerceptualFileError, lambda t: perceptual_params_from_dict(t, base))


@dataclass(frozen=True)
class _Model:
    """The perception models of the three axes as one discrete system x+ = A x + B u, y = C x."""

    a: sparse.csr_matrix
    b: sparse.csr_matrix
    c: sparse.csr_matrix
    steady: np.ndarray  # (states, 3): the state that holds a constant input, per unit input

    @property
    def order(self) -> int:
        return self.a.shape[0]


def _model(transfers: list[tuple[np.ndarray, np.ndarray]], dt_s: float) -> _Model:
    """The three axes' transfer functions (num, den in powers of s, `cueing.perception`'s) in
    controllable form, held over dt_s (`cueing.filters`), side by side."""
    blocks = []
    for num, den in transfers:
        num, den = np.asarray(num, dtype=np.float64) / den[0], np.asarray(den, dtype=np.float64) / den[0]
        num = np.trim_zeros(num, "f") if np.any(num) else np.zeros(1)
        a, b, c = controllable_form(num, den)
        ad, bd = zero_order_hold(a, b, dt_s)
        blocks.append((ad, bd[:, None], c[None, :]))
    a = sparse.block_diag([x[0] for x in blocks], format="csr")
    b = sparse.block_diag([x[1] for x in blocks], format="csr")
    c = sparse.block_diag([x[2] for x in blocks], format="csr")
    steady = np.linalg.solve(np.eye(a.shape[0]) - a.toarray(), b.toarray())
    return _Model(a, b, c, steady)


@functools.lru_cache(maxsize=8)
def _models(params: PerceptualParams, dt_s: float) -> tuple[_Model, _Model]:
    """The otoliths' and the canals' `_Model` held over dt_s (built once per parameters and step)."""
    return _model([params.otolith.transfer()] * 3, dt_s), _model([params.canal.transfer(i) for i in range(3)], dt_s)


@dataclass(frozen=True)
class Vestibular:
    """The perception models' states (`_model`'s coordinates: those of the continuous models, so one
    state serves every step size) run on the perceived errors, platform minus aircraft: otoliths on
    the specific force, canals on the body rate."""

    otolith: np.ndarray
    canal: np.ndarray

    @staticmethod
    def settled(params: PerceptualParams, force_error: np.ndarray) -> Vestibular:
        """The otoliths in the steady state of a specific-force error (3,), the canals at rest (how
        the offline plan and the report start)."""
        oto, can = _models(params, 1.0 / params.sample_hz)
        return Vestibular(oto.steady @ force_error, np.zeros(can.order))

    def step(self, params: PerceptualParams, force_error: np.ndarray, rate_error: np.ndarray, dt_s: float) -> Vestibular:
        """The states after dt_s of the errors (3,) each, held over it."""
        oto, can = _models(params, dt_s)
        return Vestibular(oto.a @ self.otolith + oto.b @ force_error, can.a @ self.canal + can.b @ rate_error)


def _hat_blocks(v: np.ndarray) -> np.ndarray:
    """(n, 3, 3) hat(v) for v (n, 3): hat(v) x = v x x."""
    z = np.zeros(len(v))
    return np.stack([np.stack([z, -v[:, 2], v[:, 1]], 1), np.stack([v[:, 2], z, -v[:, 0]], 1), np.stack([-v[:, 1], v[:, 0], z], 1)], 1)


def _block_diag(mats: np.ndarray) -> sparse.csr_matrix:
    """The (n r, n c) block diagonal of n blocks (n, r, c)."""
    n, r, c = mats.shape
    rows = (np.arange(n)[:, None, None] * r + np.arange(r)[None, :, None]) + np.zeros((1, 1, c), dtype=int)
    cols = (np.arange(n)[:, None, None] * c + np.arange(c)[None, None, :]) + np.zeros((1, r, 1), dtype=int)
    return sparse.csr_matrix((mats.ravel(), (rows.ravel(), cols.ravel())), shape=(n * r, n * c))


@dataclass(frozen=True)
class Plan:
    """The optimiser's result: the tilt on the knots (times, rotations), the passes it took, the
    last step (rad), the solver's status of the last pass, the total solve time (s), the objective
    (`merit`) and whether it converged (the step below `tol_rad`, or no smaller trusted step
    improving it) rather than stopping at `max_passes` or at a pass the solver failed (`solved`
    False: the status says how; the tilt is the best before it)."""

    knot_s: np.ndarray
    knots: Rotation
    passes: int
    last_step_rad: float
    status: str
    solve_s: float
    objective: float
    converged: bool

    @property
    def solved(self) -> bool:
        """Whether the last pass's quadratic programme was solved."""
        return self.status in SOLVED

    @staticmethod
    def failure(start_s: float, why: str) -> Plan:
        """No plan for the one asked to start at start_s, and why (the status)."""
        return Plan(np.array([start_s]), Rotation.identity(1), 0, math.inf, why, 0.0, math.inf, False)


def _rates(d: Rotation, dt: float) -> np.ndarray:
    """(N, 3) omega_D on the knots by forward differences (the last repeats)."""
    w = np.empty((len(d), 3))
    if len(d) > 1:
        w[:-1] = (d[:-1].inv() * d[1:]).as_rotvec() / dt
        w[-1] = w[-2]
    else:
        w[:] = 0.0
    return w


def _solve_pass(d: Rotation, felt: np.ndarray, f_a: np.ndarray, w_a: np.ndarray, dt: float, p: PerceptualParams,
                oto: _Model, can: _Model, trust_rad: np.ndarray, start: Vestibular | None = None) -> tuple[np.ndarray, str, float]:  # fmt: skip
    """One SQP pass about D (N knots): the step eps (N, 3) within trust_rad (N,) per knot and axis,
    the solver's status and its solve time (s); the models start in `start` (the first knot held:
    `plan_horizon`), else the otoliths in the first error's steady state and the canals at rest."""
    n = len(d)
    f_n = d.inv().apply(felt)
    w_d = _rates(d, dt)
    w_p = d.inv().apply(w_a) + w_d
    no, nc = oto.order, can.order
    # z = [eps (n, 3), x_o (n, no), x_c (n, nc), s_c (n, 3), s_t (n, 3)]; x at knot k before its input
    i_sc = (3 + no + nc) * n
    eye = sparse.eye
    shift = sparse.eye(n, n, -1, format="csr")  # row k takes k - 1
    diff = (sparse.eye(n, n, 1) - sparse.eye(n)).tolil()  # eps_k+1 - eps_k, the last row backward
    diff[n - 1, n - 2 : n] = [-1.0, 1.0] if n > 1 else [0.0]
    diff_e = sparse.kron(diff.tocsr() / dt, eye(3))
    hat_f, hat_w, hat_d = _block_diag(_hat_blocks(f_n)), _block_diag(_hat_blocks(w_p)), _block_diag(_hat_blocks(w_d))
    err_f, err_w = (f_n - f_a).ravel(), (w_p - w_a).ravel()
    de_f = hat_f  # d(f error)/d eps
    de_w = hat_w + diff_e  # d(rate error)/d eps
    # dynamics: x_k+1 = A x_k + B u_k for k = 0..n-2; x_0 = steady e_0 (otoliths), 0 (canals)
    first = sparse.csr_matrix(([1.0], ([0], [0])), shape=(n, n))
    bo, bc = sparse.kron(shift, oto.b), sparse.kron(shift, can.b)
    steady_o = sparse.kron(first, sparse.csr_matrix(oto.steady if start is None else np.zeros_like(oto.steady)))
    x0_o, x0_c = np.zeros(no * n), np.zeros(nc * n)
    if start is not None:
        x0_o[:no], x0_c[:nc] = start.otolith, start.canal

    def row(**blocks: sparse.spmatrix) -> sparse.csr_matrix:
        """One group of constraints over all of z from its non-zero blocks (eps, xo, xc, sc, st)."""
        widths = {"eps": 3 * n, "xo": no * n, "xc": nc * n, "sc": 3 * n, "st": 3 * n}
        height = next(iter(blocks.values())).shape[0]
        return sparse.hstack([blocks.get(k, sparse.csr_matrix((height, w))) for k, w in widths.items()], format="csr")

    eq_o = row(eps=-(bo @ de_f) - steady_o @ de_f, xo=eye(no * n) - sparse.kron(shift, oto.a))
    eq_c = row(eps=-(bc @ de_w), xc=eye(nc * n) - sparse.kron(shift, can.a))
    b_eq = np.concatenate([bo @ err_f + steady_o @ err_f + x0_o, bc @ err_w + x0_c])
    # soft bounds: |C_c x_c| <= margin thr + s_c; |omega_D + hat(omega_D) eps + eps_dot| <= tilt + s_t
    cc = sparse.kron(eye(n), can.c)
    thr_w = np.tile(np.asarray(p.rate_threshold_rad_s) * p.rate_margin, n)
    dt_w = hat_d + diff_e
    s3 = eye(3 * n)
    a_in = sparse.vstack([row(xc=cc, sc=-s3), row(xc=-cc, sc=-s3), row(eps=dt_w, st=-s3), row(eps=-dt_w, st=-s3)])
    tilt = np.full(3 * n, p.tilt_rate_rad_s)
    u_in = np.concatenate([thr_w, thr_w, tilt - w_d.ravel(), tilt + w_d.ravel()])
    a_box = row(eps=eye(3 * n))
    a_pos = sparse.hstack([sparse.csr_matrix((6 * n, i_sc)), eye(6 * n)])
    a_le = sparse.vstack([a_in, a_box, -a_box, -a_pos], format="csc")  # a_le z <= b_le
    box = np.repeat(trust_rad, 3)
    b_le = np.concatenate([u_in, box, box, np.zeros(6 * n)])
    # cost, per knot dt: (C_o x_o)^T W_f (C_o x_o) + (C_c x_c)^T W_w (C_c x_c) + w_tilt |delta_n + eps|^2
    # + w_rate |omega_D + (hat(omega_D) + diff) eps|^2 / tilt^2 + rho (s_c / thr_w)^2 + rho (s_t / tilt)^2
    wf = np.asarray(p.force_weight) / np.asarray(p.force_threshold_m_s2) ** 2
    ww = np.asarray(p.rate_weight) / np.asarray(p.rate_threshold_rad_s) ** 2
    co = sparse.kron(eye(n), oto.c)
    p_o = co.T @ sparse.diags(np.tile(wf, n)) @ co
    p_c = cc.T @ sparse.diags(np.tile(ww, n)) @ cc
    delta_n = d.as_rotvec().ravel()
    wr = p.tilt_rate_weight / p.tilt_rate_rad_s**2
    p_e = p.tilt_weight * eye(3 * n) + wr * (dt_w.T @ dt_w)
    q_e = p.tilt_weight * delta_n + wr * (dt_w.T @ w_d.ravel())
    rho_c = p.slack_weight / np.tile(np.asarray(p.rate_threshold_rad_s), n) ** 2
    rho_t = np.full(3 * n, p.slack_weight / p.tilt_rate_rad_s**2)
    pm = sparse.block_diag([p_e, p_o, p_c, sparse.diags(rho_c), sparse.diags(rho_t)], format="csc") * (2.0 * dt)
    lin_c = p.slack_linear_weight / np.tile(np.asarray(p.rate_threshold_rad_s), n)  # per (s_c / thr), exact-penalty style
    q = np.concatenate([q_e * 2.0 * dt, np.zeros((no + nc) * n), lin_c * dt, np.zeros(3 * n)])
    return _solve_qp(sparse.triu(pm, format="csc"), q, sparse.vstack([eq_o, eq_c], format="csc"), b_eq, a_le, b_le, 3 * n)


def _solve_qp(p_upper: sparse.csc_matrix, q: np.ndarray, a_eq: sparse.csc_matrix, b_eq: np.ndarray, a_le: sparse.csc_matrix,
              b_le: np.ndarray, keep: int) -> tuple[np.ndarray, str, float]:  # fmt: skip
    """min 1/2 z^T P z + q^T z subject to a_eq z = b_eq and a_le z <= b_le with Clarabel; the
    first `keep` values of z (reshaped (-1, 3)), the status and the solve time (s); zeros (no
    step) when it found no solution."""
    import clarabel

    settings = clarabel.DefaultSettings()
    settings.verbose = False
    cones = [clarabel.ZeroConeT(a_eq.shape[0]), clarabel.NonnegativeConeT(a_le.shape[0])]
    solver = clarabel.DefaultSolver(p_upper, q, sparse.vstack([a_eq, a_le], format="csc"), np.concatenate([b_eq, b_le]), cones, settings)
    sol = solver.solve()
    x = np.asarray(sol.x)
    status = str(sol.status)
    if status not in SOLVED or not np.all(np.isfinite(x)):
        return np.zeros((keep // 3, 3)), status if status not in SOLVED else "NonFinite", float(sol.solve_time)
    return x[0:keep].reshape(-1, 3), status, float(sol.solve_time)


def merit(d: Rotation, felt: np.ndarray, f_a: np.ndarray, w_a: np.ndarray, dt: float, p: PerceptualParams, oto: _Model, can: _Model,
          start: Vestibular | None = None) -> float:  # fmt: skip
    """The objective the passes linearise, evaluated at the tilt D on the knots without
    linearising (the same models, weights and soft-bound penalties): a pass's step is kept only
    when it lowers this."""
    n = len(d)
    f_p = d.inv().apply(felt)
    w_d = _rates(d, dt)
    w_p = d.inv().apply(w_a) + w_d
    e_f, e_w = f_p - f_a, w_p - w_a
    ao, bo, co = oto.a.toarray(), oto.b.toarray(), oto.c.toarray()
    ac, bc, cc = can.a.toarray(), can.b.toarray(), can.c.toarray()
    xo, xc = (oto.steady @ e_f[0], np.zeros(can.order)) if start is None else (start.otolith, start.canal)
    yo, yc = np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        yo[k], yc[k] = co @ xo, cc @ xc
        xo, xc = ao @ xo + bo @ e_f[k], ac @ xc + bc @ e_w[k]
    wf = np.asarray(p.force_weight) / np.asarray(p.force_threshold_m_s2) ** 2
    ww = np.asarray(p.rate_weight) / np.asarray(p.rate_threshold_rad_s) ** 2
    thr = np.asarray(p.rate_threshold_rad_s)
    over_c = np.maximum(np.abs(yc) - thr * p.rate_margin, 0.0)
    over_t = np.maximum(np.abs(w_d) - p.tilt_rate_rad_s, 0.0)
    total = (np.sum(yo**2 * wf) + np.sum(yc**2 * ww) + p.tilt_weight * np.sum(d.as_rotvec() ** 2)
             + p.tilt_rate_weight / p.tilt_rate_rad_s**2 * np.sum(w_d**2) + p.slack_weight * np.sum((over_c / thr) ** 2)
             + p.slack_weight / p.tilt_rate_rad_s**2 * np.sum(over_t**2) + p.slack_linear_weight * np.sum(over_c / thr))  # fmt: skip
    return float(dt * total)


def plan_offline(time_s: np.ndarray, felt: np.ndarray, aircraft_force: np.ndarray, aircraft_rate: np.ndarray,
                 params: PerceptualParams = PerceptualParams()) -> Plan:  # fmt: skip
    """The tilt over a whole recording on the uniform grid time_s: the one-to-one felt force h
    (n, 3), the aircraft's specific force f_a (n, 3) and body rate (n, 3), platform body axes.
    Knots every 1 / sample_hz s (a whole number of grid steps) from the first sample to the last
    or just past it (the signals held there); SQP from the tilt rule (module docstring)."""
    dt_grid = float(time_s[1] - time_s[0]) if len(time_s) > 1 else 1.0 / params.sample_hz
    every = max(1, round(1.0 / params.sample_hz / dt_grid))
    dt = every * dt_grid
    count = max(2, -(-(len(time_s) - 1) // every) + 1)  # knots up to or past the last sample, one interval apart
    idx = np.minimum(np.arange(count) * every, len(time_s) - 1)  # the signals past the end held
    knot_s = time_s[0] + np.arange(count) * dt
    oto, can = _models(params, dt)
    d = Rotation.from_quat(tilt_rule(felt, aircraft_force, dt_grid, TiltParams(params.tilt_rate_rad_s)).quat[idx], scalar_first=True)
    return _sqp(knot_s, d, felt[idx], aircraft_force[idx], aircraft_rate[idx], params, oto, can)


def _sqp(knot_s: np.ndarray, d: Rotation, h: np.ndarray, fa: np.ndarray, wa: np.ndarray, params: PerceptualParams, oto: _Model, can: _Model,
         start: Vestibular | None = None) -> Plan:  # fmt: skip
    """The passes of the module docstring from the tilt d on the knots; from the models' `start`
    (a plan that continues the one being followed, `plan_horizon`) the first knot is held."""
    dt = float(knot_s[1] - knot_s[0])
    passes, step, status, spent, trust = 0, math.inf, "not run", 0.0, params.trust_rad
    best = merit(d, h, fa, wa, dt, params, oto, can, start)
    converged = False
    held = np.ones(len(knot_s))
    if start is not None:
        held[0] = 0.0
    while passes < params.max_passes:
        eps, status, t = _solve_pass(d, h, fa, wa, dt, params, oto, can, trust * held, start)
        spent += t
        passes += 1
        if status not in SOLVED:
            break  # the solver failed: the best tilt so far, not converged (`Plan.solved` says why)
        step = float(np.max(np.linalg.norm(eps, axis=1)))
        if step < params.tol_rad:
            converged = True
            break
        moved = d * Rotation.from_rotvec(eps)
        value = merit(moved, h, fa, wa, dt, params, oto, can, start)
        if value <= best:
            d, best = moved, value
            trust = min(params.trust_rad, 2.0 * trust) if step >= 0.99 * trust else trust
        else:  # the linearisation misled: a smaller step
            trust *= 0.5
            if trust < params.tol_rad:
                converged = True  # no step the model trusts improves it: a local optimum to the tolerance
                break
    return Plan(knot_s, d, passes, step, status, spent, best, converged)


def perceptual_tilt(time_s: np.ndarray, felt: np.ndarray, aircraft_force: np.ndarray, aircraft_rate: np.ndarray,
                    params: PerceptualParams = PerceptualParams()) -> tuple[TiltOffset, Plan]:  # fmt: skip
    """`plan_offline` on the grid, interpolated back onto it (`tilt.offset_on_grid`)."""
    plan = plan_offline(time_s, felt, aircraft_force, aircraft_rate, params)
    return offset_on_grid(plan.knot_s, plan.knots, time_s), plan


def plan_horizon(start_s: float, first: Rotation, start: Vestibular, felt: np.ndarray, aircraft_force: np.ndarray, aircraft_rate: np.ndarray,
                 warm: Rotation | None = None, params: PerceptualParams = PerceptualParams()) -> Plan:  # fmt: skip
    """The tilt over a receding horizon (live): knots every 1 / sample_hz s from start_s over
    `horizon_s`, the first held at `first` (where the tilt being followed will be at start_s), the
    signals (knots, 3) predicted over them (`cueing.receding`: held); SQP from `warm` (the plan
    being followed, on these knots) or, without one, from the tilt rule started at `first`. The
    models start in `start`, the pilot's vestibular state then (`cueing.receding` tracks it: with
    the canals at rest in each plan instead, each saw a held turn's yaw rate seen from the tilted
    cockpit as a fresh step and turned the cockpit about the felt force to cancel it, 33 deg over
    the c172x turn; settled in the present error instead, they let the roll-in reach 3.06 deg/s of
    perceived roll error)."""
    dt = 1.0 / params.sample_hz
    knot_s = start_s + np.arange(len(felt)) * dt
    oto, can = _models(params, dt)
    if warm is None:
        state, quats = TiltState(first.as_quat(scalar_first=True), np.zeros(3)), []
        for k in range(len(felt)):
            quats.append(state.quat)
            state = tilt_step(state, felt[k], aircraft_force[k], dt, TiltParams(params.tilt_rate_rad_s))[3]
        warm = Rotation.from_quat(np.array(quats), scalar_first=True)
    d = Rotation.concatenate([first, warm[1:]])
    return _sqp(knot_s, d, felt, aircraft_force, aircraft_rate, params, oto, can, start)
