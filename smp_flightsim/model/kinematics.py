"""Kinematics of the SMP, Eq. (1) of the paper, as compiled functions on plain arrays.

Frames and units are those of `params` (base frame Z up, ZYX Euler angles, SI). Every function
here is `numba.njit`-compiled and callable from Python alike: the simulated plant, the
controllers and the tests use the same implementation of each equation.

Conventions (NOTES.md section 1):
- Wheel centre i sits at q_i [cos a_i, sin a_i] at height h; the cockpit centre P0 is the
  circumcentre of the three wheel centres (Eq. 1, printed X and Y) at the height where every small
  sphere touches the cockpit sphere: Z = h + sqrt((R + r_s)^2 - (X - q1)^2 - Y^2) (the printed
  Z has a sign typo).
- Eq. (1c): the space-frame angular velocity produced by wheel i is
  r_w / (sqrt(2) R) (a_i - (n_i . a_i) n_i) q_dot_{i+3} with a_i = [cos a_i, sin a_i, 1] and n_i
  the unit vector from the cockpit centre to wheel i; [T] turns it into ZYX Euler rates.
- Eq. (1b) N_T as printed is dimensionally wrong. We use the normalised no-slip coupling
  omega = -(3 / |H|^2) [H x] M(q) q_dot_stages, H = sum_i R n_i, which is exact at symmetric stage
  positions (q1 = q2 = q3) and 5-11 % off elsewhere; `uncertainty.CouplingError` models that gap.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from functools import partial
from typing import Any, NamedTuple

import numpy as np
from numba import njit, typeof

from smp_flightsim.model.params import MechanicalParams

try:  # numba's dispatcher's own type check; private, so without it every call takes the dispatcher
    from numba._dispatcher import compute_fingerprint
except ImportError:  # pragma: no cover - only on a numba that moved it
    compute_fingerprint = None

_SQRT2 = np.sqrt(2.0)

# The `_into` kernels write into arrays they are given and allocate nothing, so they compile
# without numba's reference counting (`_nrt=False`): the plant's step calls them about 60000
# times per simulated minute, and NRT's out-of-line incref/decref calls on every array view and
# tuple member were half of its time. Such a kernel may not allocate, copy slices or return an
# array; the allocating functions beside them wrap them for callers outside the plant.
inplace = njit(cache=True, _nrt=False)


def compiled_entry(kernel: Any, *args: Any) -> Callable[..., Any]:
    """The compiled entry point of the numba `kernel` for the types of `args` (compiled or loaded
    from the cache if need be). Calling it skips numba's per-call typing of the arguments (about
    10 us for the plant's tuples of arrays); every later call must pass arguments of exactly these
    types (same array dtypes, dimensions and layouts), which nothing checks."""
    sig = tuple(typeof(a) for a in args)
    kernel.compile(sig)
    return kernel.overloads[sig].entry_point


class BoundKernel:
    """The numba `kernel` with its leading arguments `bound`, called as `bk(args)` with the rest
    as one tuple. Calls whose `args` have the numba types of `example` go to the compiled entry
    point (no per-call typing of `bound`, e.g. tuples of arrays: a few us); any others go through
    the dispatcher as usual. The check is numba's own type fingerprint of `args` (~0.3 us), which
    does not see byte order or ndarray subclasses, so the arrays must also be plain ndarrays of the
    example's (native) dtypes. Pickles by the kernel's module and name (a numba dispatcher pickled by
    value would compile again, uncached, wherever it is loaded)."""

    def __init__(self, kernel: Any, bound: tuple[Any, ...], example: tuple[Any, ...]) -> None:
        self._recipe = (kernel.py_func.__module__, kernel.py_func.__qualname__, bound, example)
        self._fingerprint = compute_fingerprint(example) if compute_fingerprint else None
        self._arrays = tuple((i, a.dtype) for i, a in enumerate(example) if isinstance(a, np.ndarray))
        self._entry = partial(compiled_entry(kernel, *bound, *example), *bound)
        self._dispatch = partial(kernel, *bound)

    def __reduce__(self) -> tuple[Callable[..., BoundKernel], tuple[Any, ...]]:
        return _bound_kernel, self._recipe

    def __call__(self, args: tuple[Any, ...]) -> Any:
        try:
            fits = self._fingerprint is not None and compute_fingerprint(args) == self._fingerprint
        except NotImplementedError:  # a value numba types the slow way
            fits = False
        if fits:
            for i, dtype in self._arrays:
                a = args[i]
                if type(a) is not np.ndarray or a.dtype is not dtype:
                    fits = False
                    break
        return self._entry(*args) if fits else self._dispatch(*args)


def _bound_kernel(module: str, name: str, bound: tuple[Any, ...], example: tuple[Any, ...]) -> BoundKernel:
    """A `BoundKernel` again, its kernel looked up by module and name (unpickling)."""
    return BoundKernel(getattr(importlib.import_module(module), name), bound, example)


class Geometry(NamedTuple):
    """The geometric part of `MechanicalParams` in the plain form the compiled code takes."""

    sphere_radius: float  # R, m
    contact_distance: float  # R + r_s, m
    wheel_height: float  # h, m
    wheel_radius: float  # r_w, m
    cos_a: np.ndarray  # (3,) cos of the stage angles
    sin_a: np.ndarray  # (3,) sin of the stage angles


def geometry(params: MechanicalParams) -> Geometry:
    """Pack `params` for the compiled kinematics."""
    a = np.asarray(params.stage_angles_rad, dtype=np.float64)
    return Geometry(
        params.sphere_radius_m,
        params.contact_distance_m,
        params.wheel_height_m,
        params.wheel_radius_m,
        np.cos(a),
        np.sin(a),
    )


@inplace
def cockpit_position_into(g: Geometry, q: np.ndarray, out: np.ndarray) -> None:
    """P0(q), Eq. (1) with the corrected Z: the cockpit centre (m) for stage positions q[0:3],
    written to out (3,).

    Raises nothing; gives NaN in Z when the stages are too far apart for the sphere to touch
    all three wheels (only outside the stage limits).
    """
    q1, q2, q3 = q[0], q[1], q[2]
    s = q1 * q2 + q2 * q3 + q3 * q1
    px = (q2 + q3) * (q1 * q1 - q2 * q3) / (2.0 * s)
    py = np.sqrt(3.0) * (q2 - q3) * (q1 * q1 + q2 * q3 + 2.0 * q1 * (q2 + q3)) / (6.0 * s)
    rho2 = (px - q1) ** 2 + py * py
    out[0] = px
    out[1] = py
    out[2] = g.wheel_height + np.sqrt(g.contact_distance**2 - rho2)


@njit(cache=True)
def cockpit_position(g: Geometry, q: np.ndarray) -> np.ndarray:
    """P0(q) as a new array (see `cockpit_position_into`)."""
    out = np.empty(3)
    cockpit_position_into(g, q, out)
    return out


@inplace
def _inv3_into(a: np.ndarray, out: np.ndarray) -> None:
    """Inverse of a 3x3 matrix by cofactors into out (no LAPACK call)."""
    out[0, 0] = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    out[0, 1] = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    out[0, 2] = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    out[1, 0] = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    out[1, 1] = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    out[1, 2] = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    out[2, 0] = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    out[2, 1] = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    out[2, 2] = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * out[0, 0] + a[0, 1] * out[1, 0] + a[0, 2] * out[2, 0]
    for i in range(3):
        for j in range(3):
            out[i, j] /= det


@inplace
def _matmul3_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a b for 3x3 matrices, written out (numba's @ calls BLAS, slow for 3x3)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j]


@inplace
def solve3_into(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = x with a x = b for a 3x3 a (Cramer's rule: no inverse); out may be b."""
    b0, b1, b2 = b[0], b[1], b[2]
    c00 = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    c01 = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    c02 = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    c10 = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    c11 = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    c12 = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    c20 = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    c21 = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    c22 = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * c00 + a[0, 1] * c10 + a[0, 2] * c20
    out[0] = (c00 * b0 + c01 * b1 + c02 * b2) / det
    out[1] = (c10 * b0 + c11 * b1 + c12 * b2) / det
    out[2] = (c20 * b0 + c21 * b1 + c22 * b2) / det


@inplace
def position_jacobian_into(g: Geometry, q: np.ndarray, p0: np.ndarray, m: np.ndarray, work: np.ndarray) -> None:
    """M(q) = dP0/dq1..3, Eq. (1a), exact (implicit differentiation of the circumcentre), into m
    (3, 3); work is (3, 3, 3) scratch.

    The circumcentre c and squared circumradius s solve |c - q_i u_i|^2 = s (i = 1..3);
    differentiating gives A [dc/dq_j; ds/dq_j] = 2 delta_ij (c - q_i u_i) . u_i with rows
    A_i = [2 (c - q_i u_i)^T, -1], and dZ/dq_j = -(ds/dq_j) / (2 (Z - h)).
    """
    a, b, a_inv = work[0], work[1], work[2]
    b[:, :] = 0.0
    for i in range(3):
        dx = p0[0] - q[i] * g.cos_a[i]
        dy = p0[1] - q[i] * g.sin_a[i]
        a[i, 0] = 2.0 * dx
        a[i, 1] = 2.0 * dy
        a[i, 2] = -1.0
        b[i, i] = 2.0 * (dx * g.cos_a[i] + dy * g.sin_a[i])
    _inv3_into(a, a_inv)
    _matmul3_into(a_inv, b, m)  # rows: dcx/dq, dcy/dq, ds/dq
    dz = p0[2] - g.wheel_height
    for j in range(3):
        m[2, j] = -m[2, j] / (2.0 * dz)


@njit(cache=True)
def position_jacobian(g: Geometry, q: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """M(q) as a new array (see `position_jacobian_into`)."""
    m = np.empty((3, 3))
    position_jacobian_into(g, q, p0, m, np.empty((3, 3, 3)))
    return m


@inplace
def attitude_trig_into(x: np.ndarray, sc: np.ndarray) -> None:
    """sc (2, 3) = sin and cos of the pose's attitude (phi, theta, psi) = x[3:6], computed once
    for all the terms of a plant step that need them."""
    for i in range(3):
        sc[0, i] = np.sin(x[3 + i])
        sc[1, i] = np.cos(x[3 + i])


@inplace
def euler_rate_matrix_into(st: float, ct: float, sp: float, cp: float, t: np.ndarray) -> None:
    """[T] of Eq. (1) into t (3, 3): space-frame angular velocity -> ZYX Euler rates (singular
    at theta = +/-90 deg); st, ct, sp, cp are sin and cos of theta and psi."""
    t[:, :] = 0.0
    t[0, 0] = cp / ct
    t[0, 1] = sp / ct
    t[1, 0] = -sp
    t[1, 1] = cp
    t[2, 0] = st * cp / ct
    t[2, 1] = st * sp / ct
    t[2, 2] = 1.0


@njit(cache=True)
def euler_rate_matrix(theta: float, psi: float) -> np.ndarray:
    """[T] as a new array (see `euler_rate_matrix_into`)."""
    t = np.empty((3, 3))
    euler_rate_matrix_into(np.sin(theta), np.cos(theta), np.sin(psi), np.cos(psi), t)
    return t


@inplace
def contact_directions_into(g: Geometry, q: np.ndarray, p0: np.ndarray, n: np.ndarray) -> None:
    """Rows n_i into n (3, 3): unit vectors from the cockpit centre towards small sphere i (base frame)."""
    for i in range(3):
        n[i, 0] = (q[i] * g.cos_a[i] - p0[0]) / g.contact_distance
        n[i, 1] = (q[i] * g.sin_a[i] - p0[1]) / g.contact_distance
        n[i, 2] = (g.wheel_height - p0[2]) / g.contact_distance


@njit(cache=True)
def contact_directions(g: Geometry, q: np.ndarray, p0: np.ndarray) -> np.ndarray:
    """The rows n_i as a new array (see `contact_directions_into`)."""
    n = np.empty((3, 3))
    contact_directions_into(g, q, p0, n)
    return n


@inplace
def _wheel_matrix_into(g: Geometry, n: np.ndarray, w: np.ndarray) -> None:
    """Columns w_i of Eq. (1c) before [T] into w: space-frame angular velocity per unit wheel rate (rad/rad)."""
    k = g.wheel_radius / (_SQRT2 * g.sphere_radius)
    for i in range(3):
        a0, a1, a2 = g.cos_a[i], g.sin_a[i], 1.0
        proj = n[i, 0] * a0 + n[i, 1] * a1 + n[i, 2] * a2
        w[0, i] = k * (a0 - proj * n[i, 0])
        w[1, i] = k * (a1 - proj * n[i, 1])
        w[2, i] = k * (a2 - proj * n[i, 2])


@inplace
def _coupling_matrix_into(g: Geometry, n: np.ndarray, m: np.ndarray, c: np.ndarray) -> None:
    """Space-frame angular velocity per unit stage rate into c, -(3/|H|^2) [H x] M (Eq. 1b, normalised).

    H = sum_i R n_i (m). Units: rad/s per m/s.
    """
    hx = g.sphere_radius * (n[0, 0] + n[1, 0] + n[2, 0])
    hy = g.sphere_radius * (n[0, 1] + n[1, 1] + n[2, 1])
    hz = g.sphere_radius * (n[0, 2] + n[1, 2] + n[2, 2])
    k = -3.0 / (hx * hx + hy * hy + hz * hz)
    for j in range(3):
        c[0, j] = k * (hy * m[2, j] - hz * m[1, j])
        c[1, j] = k * (hz * m[0, j] - hx * m[2, j])
        c[2, j] = k * (hx * m[1, j] - hy * m[0, j])


class JacobianParts(NamedTuple):
    """The blocks of J(q) at one configuration (all (3, 3))."""

    m: np.ndarray  # M(q), Eq. (1a)
    n_t: np.ndarray  # N_T(q) = [T] coupling, Eq. (1b)
    n_r: np.ndarray  # N_R(q) = [T] wheel matrix, Eq. (1c)
    wheel: np.ndarray  # wheel matrix without [T] (space frame)
    coupling: np.ndarray  # coupling without [T] (space frame)
    t: np.ndarray  # [T]
    n: np.ndarray  # rows: unit vectors from the cockpit centre to the small spheres (base frame)


@njit(cache=True)
def new_jacobian_parts() -> JacobianParts:
    """Uninitialised storage for `jacobian_parts_into`."""
    e = np.empty((7, 3, 3))
    return JacobianParts(e[0], e[1], e[2], e[3], e[4], e[5], e[6])


@inplace
def jacobian_parts_into(
    g: Geometry, q: np.ndarray, sc: np.ndarray, parts: JacobianParts, p0: np.ndarray, work: np.ndarray
) -> None:
    """All blocks of J(q) of Eq. (1) for stage positions q[0:3] and the attitude whose sines and
    cosines are sc (see `attitude_trig_into`; phi's are not used), into parts; p0 (3,) receives
    P0(q), work is (3, 3, 3) scratch."""
    cockpit_position_into(g, q, p0)
    position_jacobian_into(g, q, p0, parts.m, work)
    contact_directions_into(g, q, p0, parts.n)
    _wheel_matrix_into(g, parts.n, parts.wheel)
    _coupling_matrix_into(g, parts.n, parts.m, parts.coupling)
    euler_rate_matrix_into(sc[0, 1], sc[1, 1], sc[0, 2], sc[1, 2], parts.t)
    _matmul3_into(parts.t, parts.coupling, parts.n_t)
    _matmul3_into(parts.t, parts.wheel, parts.n_r)


@njit(cache=True)
def jacobian_parts(g: Geometry, q: np.ndarray, theta: float, psi: float) -> JacobianParts:
    """The blocks of J(q) as new arrays (see `jacobian_parts_into`)."""
    parts = new_jacobian_parts()
    sc = np.array([[0.0, np.sin(theta), np.sin(psi)], [1.0, np.cos(theta), np.cos(psi)]])
    jacobian_parts_into(g, q, sc, parts, np.empty(3), np.empty((3, 3, 3)))
    return parts


@njit(cache=True)
def jacobian(g: Geometry, q: np.ndarray, theta: float, psi: float) -> np.ndarray:
    """J(q) of Eq. (1), 6x6: x_dot = J(q) q_dot (+ Delta_K)."""
    parts = jacobian_parts(g, q, theta, psi)
    j = np.zeros((6, 6))
    j[0:3, 0:3] = parts.m
    j[3:6, 0:3] = parts.n_t
    j[3:6, 3:6] = parts.n_r
    return j


@inplace
def joint_rates_into(parts: JacobianParts, v: np.ndarray, qd: np.ndarray) -> None:
    """qd (6,) = J^-1 v using the block-triangular structure of J (qd must not be v)."""
    qs = qd[0:3]
    solve3_into(parts.m, v[0:3], qs)
    nt = parts.n_t
    for i in range(3):
        qd[3 + i] = v[3 + i] - (nt[i, 0] * qs[0] + nt[i, 1] * qs[1] + nt[i, 2] * qs[2])
    solve3_into(parts.n_r, qd[3:6], qd[3:6])


@njit(cache=True)
def joint_rates(parts: JacobianParts, v: np.ndarray) -> np.ndarray:
    """q_dot = J^-1 v as a new array."""
    qd = np.empty(6)
    joint_rates_into(parts, v, qd)
    return qd


@inplace
def pose_rates_into(parts: JacobianParts, qd: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = J q_dot (out must not be qd)."""
    m, nt, nr = parts.m, parts.n_t, parts.n_r
    for i in range(3):
        out[i] = m[i, 0] * qd[0] + m[i, 1] * qd[1] + m[i, 2] * qd[2]
        out[3 + i] = nt[i, 0] * qd[0] + nt[i, 1] * qd[1] + nt[i, 2] * qd[2] + nr[i, 0] * qd[3] + nr[i, 1] * qd[4] + nr[i, 2] * qd[5]


@njit(cache=True)
def pose_rates(parts: JacobianParts, qd: np.ndarray) -> np.ndarray:
    """J q_dot as a new array."""
    out = np.empty(6)
    pose_rates_into(parts, qd, out)
    return out


@njit(cache=True)
def stage_positions(g: Geometry, p0: np.ndarray) -> np.ndarray:
    """Inverse kinematics: stage positions q1..q3 (m) that put the cockpit centre at p0.

    Each small sphere must lie at horizontal distance rho = sqrt((R + r_s)^2 - (Z - h)^2) from
    (X, Y); along rail i that is q = u_i.c + sqrt((u_i.c)^2 - |c|^2 + rho^2). NaN where no
    such q exists (the centre is too low or too far off-axis).
    """
    out = np.empty(3)
    dz = p0[2] - g.wheel_height
    rho2 = g.contact_distance**2 - dz * dz
    c2 = p0[0] * p0[0] + p0[1] * p0[1]
    for i in range(3):
        uc = g.cos_a[i] * p0[0] + g.sin_a[i] * p0[1]
        disc = uc * uc - c2 + rho2
        if dz <= 0.0 or disc < 0.0:
            out[i] = np.nan
        else:
            out[i] = uc + np.sqrt(disc)
    return out


@inplace
def rotation_matrix_into(sc: np.ndarray, r: np.ndarray) -> None:
    """r (3, 3) = Rz(psi) Ry(theta) Rx(phi): body-frame vectors to base-frame vectors; sc (2, 3)
    holds the sines and cosines of (phi, theta, psi) (see `attitude_trig_into`)."""
    sf, st, sp = sc[0, 0], sc[0, 1], sc[0, 2]
    cf, ct, cp = sc[1, 0], sc[1, 1], sc[1, 2]
    r[0, 0] = cp * ct
    r[0, 1] = cp * st * sf - sp * cf
    r[0, 2] = cp * st * cf + sp * sf
    r[1, 0] = sp * ct
    r[1, 1] = sp * st * sf + cp * cf
    r[1, 2] = sp * st * cf - cp * sf
    r[2, 0] = -st
    r[2, 1] = ct * sf
    r[2, 2] = ct * cf


@njit(cache=True)
def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """R as a new array (see `rotation_matrix_into`)."""
    r = np.empty((3, 3))
    sc = np.array([[np.sin(phi), np.sin(theta), np.sin(psi)], [np.cos(phi), np.cos(theta), np.cos(psi)]])
    rotation_matrix_into(sc, r)
    return r


@inplace
def body_rates_into(phi: float, theta: float, euler_rates: np.ndarray, out: np.ndarray) -> None:
    """out (3,) = body-frame angular velocity (p, q, r) from ZYX Euler angles and their rates (rad/s)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, st = np.cos(theta), np.sin(theta)
    phd, thd, psd = euler_rates[0], euler_rates[1], euler_rates[2]
    out[0] = phd - psd * st
    out[1] = thd * cf + psd * ct * sf
    out[2] = -thd * sf + psd * ct * cf


@njit(cache=True)
def body_rates(phi: float, theta: float, euler_rates: np.ndarray) -> np.ndarray:
    """Body rates as a new array (see `body_rates_into`)."""
    out = np.empty(3)
    body_rates_into(phi, theta, euler_rates, out)
    return out


@njit(cache=True)
def euler_rates_from_body(phi: float, theta: float, pqr: np.ndarray) -> np.ndarray:
    """ZYX Euler rates from the body-frame angular velocity (inverse of `body_rates`)."""
    cf, sf = np.cos(phi), np.sin(phi)
    ct, tt = np.cos(theta), np.tan(theta)
    p, q, r = pqr[0], pqr[1], pqr[2]
    out = np.empty(3)
    out[0] = p + (q * sf + r * cf) * tt
    out[1] = q * cf - r * sf
    out[2] = (q * sf + r * cf) / ct
    return out
