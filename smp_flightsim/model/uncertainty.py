"""Kinematic (Delta_K) and dynamic (Delta_D) uncertainties of Eqs. (1)-(2), composable and scheduled.

Each component is a frozen dataclass, active on [start_s, stop_s). Components compose with `+`
into an `Uncertainty` (at most one component of each kind, so every setting has one meaning).
Values are SI and 6-vectors are [X, Y, Z, roll, pitch, yaw]: Delta_K in m/s (base frame) and
rad/s about the cockpit's body axes, Delta_D in N (base frame) and N m (body axes). The paper
states them for its Euler-angle pose; at zero attitude the two readings coincide. Sign convention
of the plant: twist = J q_dot + Delta_K and M v_dot = u - f - gravity - Delta_D, so a positive
Delta_D opposes positive u.

Randomness (`RandomSlip`) is drawn by the simulator from its seeded generator, never here.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from typing import Any, NamedTuple

import numpy as np

from smp_flightsim.files import Table
from smp_flightsim.geometry import attitude as att
from smp_flightsim.jit import inlined, inplace
from smp_flightsim.model.dynamics import Inertia
from smp_flightsim.model.kinematics import JacobianParts

Vec6 = tuple[float, float, float, float, float, float]
Vec3 = tuple[float, float, float]


def rotational_deg(roll: float, pitch: float, yaw: float) -> Vec6:
    """A 6-vector with zero translation and rotational entries given in degrees (-> rad)."""
    return (0.0, 0.0, 0.0, math.radians(roll), math.radians(pitch), math.radians(yaw))


@dataclass(frozen=True)
class _Scheduled:
    start_s: float = 0.0
    stop_s: float = math.inf

    def __post_init__(self) -> None:
        if not (self.start_s >= 0.0 and self.stop_s > self.start_s):
            raise ValueError(f"{type(self).__name__}: need 0 <= start_s < stop_s, got {self.start_s}, {self.stop_s}")
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if isinstance(v, float) and math.isnan(v):
                    raise ValueError(f"{type(self).__name__}.{f.name} is NaN")

    def window(self) -> np.ndarray:
        return np.array([self.start_s, self.stop_s])


@dataclass(frozen=True)
class KinematicStep(_Scheduled):
    """Constant Delta_K (Fig. 6a: [10, 10, 10] deg/s about the body axes after 10 s)."""

    value: Vec6 = (0.0,) * 6


@dataclass(frozen=True)
class WheelSlip(_Scheduled):
    """Slip proportional to wheel rate: the cockpit turns by (1 - s_i) of what wheel i implies.

    Delta_K[3:6] = -R^T W diag(s) q_dot[3:6] (W of Eq. 1c). Models worn urethane contacts (paper Sec. II-A).
    """

    fraction: Vec3 = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class TimeVaryingSlip(_Scheduled):
    """Sinusoidal Delta_K = amplitude sin(2 pi f (t - start_s) + phase)."""

    amplitude: Vec6 = (0.0,) * 6
    frequency_hz: float = 0.1
    phase_rad: float = 0.0


@dataclass(frozen=True)
class RandomSlip(_Scheduled):
    """Band-limited random Delta_K: an Ornstein-Uhlenbeck process per axis (seeded by the run).

    Stationary standard deviation `std` (SI per axis), correlation time `correlation_time_s`.
    """

    std: Vec6 = (0.0,) * 6
    correlation_time_s: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.correlation_time_s > 0:
            raise ValueError("RandomSlip.correlation_time_s must be positive")


@dataclass(frozen=True)
class EllipsoidalSphere(_Scheduled):
    """A flattened cockpit sphere (paper Sec. IV: distorted top and bottom, an ellipsoid).

    Semi-axes R, R, R (1 - flattening) along body x, y, z. A wheel touching the surface at body
    direction n drives it at radius rho(n) instead of R, so its angular-velocity contribution is
    scaled by R / rho(n): Delta_K[3:6] = R^T sum_i (R / rho_i - 1) W[:, i] q_dot[3 + i]. It changes
    as the cockpit turns. (The small change of the centre height is not modelled.)
    """

    flattening: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 0.0 <= self.flattening < 0.5:
            raise ValueError("EllipsoidalSphere.flattening must lie in [0, 0.5)")


@dataclass(frozen=True)
class CouplingError(_Scheduled):
    """The real translation-rotation coupling is (1 + fraction) C (the normalised coupling is 5-11 %
    off away from symmetric stage positions, docs/paper-notes.md, The coupling N_T): Delta_K[3:6] = fraction R^T C q_dot[0:3]."""

    fraction: float = 0.0


@dataclass(frozen=True)
class DynamicStep(_Scheduled):
    """Constant Delta_D (Fig. 6b: [6, 6, 6] N m on the rotational axes after 10 s)."""

    value: Vec6 = (0.0,) * 6


@dataclass(frozen=True)
class CoulombFriction(_Scheduled):
    """Friction force -torque_i sgn(rate_i) per axis, base-frame velocity and body rates (Fig. 7a:
    -3 sgn(p) N m on roll).

    sgn is regularised as tanh(x_dot / smoothing_rate) so the fixed-step integrator does not
    chatter at rest; smoothing_rate is in the axis' rate unit (rad/s or m/s).
    """

    torque: Vec6 = (0.0,) * 6
    smoothing_rate: float = 1e-3

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.smoothing_rate > 0:
            raise ValueError("CoulombFriction.smoothing_rate must be positive")


@dataclass(frozen=True)
class InertiaMismatch(_Scheduled):
    """The true mass properties differ from Table I by these amounts (Fig. 7b: +/-10 kg m^2 for an
    occupant). The controllers keep the nominal model."""

    axial_kg_m2: float = 0.0
    transverse_kg_m2: float = 0.0
    mass_kg: float = 0.0


@dataclass(frozen=True)
class EccentricMass(_Scheduled):
    """Centre of mass offset from the sphere centre, body axes (m): a gravity torque the
    controllers do not model (rho_D = 3 N m covers about 2 mm at 150 kg)."""

    offset_body_m: Vec3 = (0.0, 0.0, 0.0)


MAX_DELAY_S = 1.0


@dataclass(frozen=True)
class ControlDelay(_Scheduled):
    """A transport delay between the controller and the drives (computation, the fieldbus, the
    servo amplifiers): the force commanded at time t acts from t + delay_s, rounded to whole
    plant steps (`delay_steps`). Before the first command has come through, the first command
    acts (the loop is taken to have run before t = 0). The window is judged at the time the force
    acts: when it opens, the commands of the last delay_s act again; when it closes, they are
    skipped. The controllers' own delay compensation does not know it. (The hardware emulator
    refuses it: there, the link's delay is the emulator's `--delay-ms`.)"""

    delay_s: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (0.0 <= self.delay_s <= MAX_DELAY_S):
            raise ValueError(f"ControlDelay.delay_s must lie in [0, {MAX_DELAY_S}] s")

Component = (
    KinematicStep
    | WheelSlip
    | TimeVaryingSlip
    | RandomSlip
    | EllipsoidalSphere
    | CouplingError
    | DynamicStep
    | CoulombFriction
    | InertiaMismatch
    | EccentricMass
    | ControlDelay
)
COMPONENT_TYPES: dict[str, type] = {
    cls.__name__: cls
    for cls in (
        KinematicStep,
        WheelSlip,
        TimeVaryingSlip,
        RandomSlip,
        EllipsoidalSphere,
        CouplingError,
        DynamicStep,
        CoulombFriction,
        InertiaMismatch,
        EccentricMass,
        ControlDelay,
    )
}


@dataclass(frozen=True)
class Uncertainty:
    """A set of uncertainty components, at most one of each kind. Compose with `+`."""

    components: tuple[Component, ...] = ()
    name: str = "custom"

    def __post_init__(self) -> None:
        kinds = [type(c).__name__ for c in self.components]
        dup = {k for k in kinds if kinds.count(k) > 1}
        if dup:
            raise ValueError(f"uncertainty has more than one {', '.join(sorted(dup))}")

    def __add__(self, other: Uncertainty | Component) -> Uncertainty:
        extra = other.components if isinstance(other, Uncertainty) else (other,)
        return Uncertainty(self.components + extra, f"{self.name}+{getattr(other, 'name', type(other).__name__)}")

    def replacing(self, component: Component) -> Uncertainty:
        """A copy with `component` in place of the one of its kind (added if absent)."""
        kept = tuple(c for c in self.components if type(c) is not type(component))
        return Uncertainty(kept + (component,), f"{self.name}~{type(component).__name__}")

    def get(self, kind: type) -> Any:
        """The component of this kind, or None."""
        return next((c for c in self.components if isinstance(c, kind)), None)

    def describe(self) -> dict[str, Any]:
        """A JSON-ready description (for the run log's sidecar)."""
        return {
            "name": self.name,
            "components": [{"kind": type(c).__name__, **_jsonable(asdict(c))} for c in self.components],
        }

    @staticmethod
    def from_description(desc: dict[str, Any]) -> Uncertainty:
        """Inverse of `describe` (raises ValueError on an unknown kind or field)."""
        return Uncertainty(tuple(component_from_dict(item) for item in desc.get("components", [])), desc.get("name", "custom"))


def component_from_dict(item: Mapping[str, Any] | Table) -> Component:
    """One component from {"kind": NAME, field: value, ...} (a vector field a list of its length, a
    scalar one a number, infinity also as "inf", the sidecar's spelling); the table's error naming
    what is wrong."""
    t = Table.of(item)
    cls = COMPONENT_TYPES[t.text("kind", choices=COMPONENT_TYPES)]
    t.only("kind", *(f.name for f in fields(cls)))
    args: dict[str, Any] = {}
    for f in fields(cls):
        if f.name not in t:
            continue
        if isinstance(f.default, tuple):
            args[f.name] = t.numbers(f.name, len(f.default), infinite=True)
        else:
            args[f.name] = math.inf if t.data[f.name] == "inf" else t.number(f.name, infinite=True)
    return cls(**args)


def _jsonable(d: dict[str, Any]) -> dict[str, Any]:
    return {k: ("inf" if v == math.inf else v) for k, v in d.items()}


# --- presets -------------------------------------------------------------------------------------

RIG_DESCRIPTION = """\
The rig preset stands for the real SMP's uncertainties. The paper publishes no numbers for its
measured Delta_K (Fig. 5b shows a few deg/s), so each entry is an assumption with a reason:
- WheelSlip 3 % on every wheel: worn urethane contacts slip in proportion to drive speed.
- EllipsoidalSphere, 1 % flattening (8.8 mm on the 0.88 m radius): the paper's GFRP sphere is
  "slightly distorted" at top and bottom.
- CouplingError 8 %: the normalised coupling C is 5-11 % off away from symmetric stages (docs/paper-notes.md, The coupling N_T).
- RandomSlip 0.3 deg/s std per rotational axis, 2 s correlation: unmodelled contact effects.
- CoulombFriction 1.5 N m per rotational axis: half of Fig. 7's 3 N m, always present.
- EccentricMass 2 mm below the centre: what rho_D = 3 N m is sized for.
- InertiaMismatch +5 kg m^2 axial and transverse: an occupant (half of Fig. 7b's 10 kg m^2).
"""


def _presets() -> dict[str, Uncertainty]:
    return {
        "none": Uncertainty((), "none"),
        "rig": Uncertainty(
            (
                WheelSlip(fraction=(0.03, 0.03, 0.03)),
                EllipsoidalSphere(flattening=0.01),
                CouplingError(fraction=0.08),
                RandomSlip(std=rotational_deg(0.3, 0.3, 0.3), correlation_time_s=2.0),
                CoulombFriction(torque=(0.0, 0.0, 0.0, 1.5, 1.5, 1.5)),
                EccentricMass(offset_body_m=(0.0, 0.0, -0.002)),
                InertiaMismatch(axial_kg_m2=5.0, transverse_kg_m2=5.0),
            ),
            "rig",
        ),
        "fig6-kinematic": Uncertainty((KinematicStep(start_s=10.0, value=rotational_deg(10, 10, 10)),), "fig6-kinematic"),
        "fig6-dynamic": Uncertainty((DynamicStep(start_s=10.0, value=(0.0, 0.0, 0.0, 6.0, 6.0, 6.0)),), "fig6-dynamic"),
        "fig7-friction": Uncertainty((CoulombFriction(torque=(0.0, 0.0, 0.0, 3.0, 0.0, 0.0)),), "fig7-friction"),
        "fig7-inertia-plus": Uncertainty((InertiaMismatch(axial_kg_m2=10.0, transverse_kg_m2=10.0),), "fig7-inertia-plus"),
        "fig7-inertia-minus": Uncertainty((InertiaMismatch(axial_kg_m2=-10.0, transverse_kg_m2=-10.0),), "fig7-inertia-minus"),
        "time-varying-slip": Uncertainty(
            (TimeVaryingSlip(amplitude=rotational_deg(5, 0, 0), frequency_hz=0.5 / (2 * math.pi)),), "time-varying-slip"
        ),
    }


PRESETS: dict[str, Uncertainty] = _presets()


def preset(name: str) -> Uncertainty:
    """A named uncertainty preset; ValueError naming the choices for an unknown name."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown uncertainty preset {name!r}; choose from {', '.join(PRESETS)}") from None


# --- compiled form ---------------------------------------------------------------------------------


# Rows of `UncertaintyKernel.vec` (values, 6 columns; 3-vectors use the first 3) and of `.win`
# (each term's [start, stop) window, s). Two arrays rather than one per value: a compiled call
# copies every array of its tuple arguments (7 words each), and the plant's step calls the
# uncertainty terms with the kernel 8 times.
K_STEP, SLIP, SINE_AMP, OU_STD, D_STEP, FRICTION, D_INERTIA, COM_OFFSET, NO_COM_OFFSET = range(9)
W_K_STEP, W_SLIP, W_SINE, W_OU, W_FLAT, W_COUPLING, W_D_STEP, W_FRICTION, W_D_INERTIA, W_COM, W_DELAY = range(11)


class UncertaintyKernel(NamedTuple):
    """`Uncertainty` flattened for the compiled plant; a zero gain or empty window disables a term.

    vec (9, 6) rows: K_STEP (6), SLIP (3), SINE_AMP (6), OU_STD (6), D_STEP (6), FRICTION (6),
    D_INERTIA (3: mass kg, axial, transverse kg m^2), COM_OFFSET (3, m, body axes), NO_COM_OFFSET
    (3 zeros, the offset outside its window); win (11, 2) rows W_*: [start, stop) s."""

    vec: np.ndarray  # (9, 6)
    win: np.ndarray  # (11, 2)
    sine_freq_hz: float
    sine_phase: float
    ou_tau_s: float
    flattening: float
    coupling: float
    friction_rate: float
    delay_s: float  # the control delay (`ControlDelay`)


_OFF = np.array([math.inf, math.inf])


def kernel(unc: Uncertainty) -> UncertaintyKernel:
    """Flatten `unc` for the compiled plant."""
    vec = np.zeros((9, 6))
    win = np.tile(_OFF, (11, 1))

    def part(kind: type, attr: str | None, row: int | None, w: int) -> None:
        c = unc.get(kind)
        if c:
            if attr is not None and row is not None:
                v = np.asarray(getattr(c, attr), dtype=np.float64).ravel()
                vec[row, : len(v)] = v
            win[w] = c.window()

    def scalar(kind: type, attr: str, default: float) -> float:
        c = unc.get(kind)
        return float(getattr(c, attr)) if c else default

    part(KinematicStep, "value", K_STEP, W_K_STEP)
    part(WheelSlip, "fraction", SLIP, W_SLIP)
    part(TimeVaryingSlip, "amplitude", SINE_AMP, W_SINE)
    part(RandomSlip, "std", OU_STD, W_OU)
    part(EllipsoidalSphere, None, None, W_FLAT)
    part(CouplingError, None, None, W_COUPLING)
    part(DynamicStep, "value", D_STEP, W_D_STEP)
    part(CoulombFriction, "torque", FRICTION, W_FRICTION)
    part(EccentricMass, "offset_body_m", COM_OFFSET, W_COM)
    part(ControlDelay, None, None, W_DELAY)
    im = unc.get(InertiaMismatch)
    if im:
        vec[D_INERTIA, 0:3] = (im.mass_kg, im.axial_kg_m2, im.transverse_kg_m2)
        win[W_D_INERTIA] = im.window()
    return UncertaintyKernel(
        vec, win,
        scalar(TimeVaryingSlip, "frequency_hz", 0.0), scalar(TimeVaryingSlip, "phase_rad", 0.0),
        scalar(RandomSlip, "correlation_time_s", 1.0),
        scalar(EllipsoidalSphere, "flattening", 0.0), scalar(CouplingError, "fraction", 0.0),
        scalar(CoulombFriction, "smoothing_rate", 1e-3), scalar(ControlDelay, "delay_s", 0.0),
    )  # fmt: skip


@inplace
def _on(win: np.ndarray, t: float) -> bool:
    return win[0] <= t < win[1]


@inplace
def _radius_excess(q: np.ndarray, n: np.ndarray, c2: float, b: np.ndarray) -> float:
    """R / rho - 1 for the contact in base-frame direction n (body direction b = R^T n, b (3,)
    scratch) on the ellipsoid with squared axis ratio c2."""
    att.rotate_inv_into(q, n, b)
    return np.sqrt(b[0] * b[0] + b[1] * b[1] + b[2] * b[2] / c2) - 1.0


@inlined
def kinematic_into(
    k: UncertaintyKernel, t: float, quat: np.ndarray, qd: np.ndarray, parts: JacobianParts, ou: np.ndarray, dk: np.ndarray, tmp: np.ndarray
) -> None:
    """dk (6,) = Delta_K at time t for the attitude quat, joint rates qd and the random-slip state
    ou: translation in the base frame, rotation about the body axes; tmp is (3,) scratch."""
    wr = dk[3:6]
    w0 = w1 = w2 = 0.0  # per-wheel scale of the wheel-driven rotation
    vec, win = k.vec, k.win
    if _on(win[W_SLIP], t):
        w0, w1, w2 = -vec[SLIP, 0], -vec[SLIP, 1], -vec[SLIP, 2]
    if k.flattening > 0.0 and _on(win[W_FLAT], t):
        c2 = (1.0 - k.flattening) ** 2
        w0 += _radius_excess(quat, parts.n[0], c2, tmp)
        w1 += _radius_excess(quat, parts.n[1], c2, tmp)
        w2 += _radius_excess(quat, parts.n[2], c2, tmp)
    a0, a1, a2 = w0 * qd[3], w1 * qd[4], w2 * qd[5]
    wm = parts.wheel
    cf = k.coupling if _on(win[W_COUPLING], t) else 0.0
    c = parts.coupling
    for i in range(3):  # base frame first
        wr[i] = wm[i, 0] * a0 + wm[i, 1] * a1 + wm[i, 2] * a2 + cf * (c[i, 0] * qd[0] + c[i, 1] * qd[1] + c[i, 2] * qd[2])
    att.rotate_inv_into(quat, wr, wr)
    for i in range(3):
        dk[i] = 0.0
    if _on(win[W_K_STEP], t):
        for i in range(6):
            dk[i] += vec[K_STEP, i]
    if _on(win[W_SINE], t):
        s = np.sin(2.0 * np.pi * k.sine_freq_hz * (t - win[W_SINE, 0]) + k.sine_phase)
        for i in range(6):
            dk[i] += vec[SINE_AMP, i] * s
    if _on(win[W_OU], t):
        for i in range(6):
            dk[i] += ou[i]


@inlined
def dynamic_into(k: UncertaintyKernel, t: float, xd: np.ndarray, dd: np.ndarray) -> None:
    """dd (6,) = the explicit part of Delta_D: step and Coulomb friction at the true twist xd."""
    for i in range(6):  # a loop, not dd[:] = 0.0 (a call of memset)
        dd[i] = 0.0
    vec, win = k.vec, k.win
    if _on(win[W_D_STEP], t):
        for i in range(6):
            dd[i] += vec[D_STEP, i]
    if _on(win[W_FRICTION], t):
        for i in range(6):
            r = xd[i] / k.friction_rate
            # An axis without friction (the rig's translations) adds 0.0 * tanh(r) = +-0.0, which
            # leaves dd[i] as it is (dd[i] is never -0.0: it starts at +0.0), unless r is NaN.
            if vec[FRICTION, i] != 0.0 or r != r:
                dd[i] += vec[FRICTION, i] * np.tanh(r)


@inlined
def true_inertia(k: UncertaintyKernel, nominal: Inertia, t: float) -> Inertia:
    """The plant's mass properties at time t (nominal, or nominal plus the mismatch)."""
    if _on(k.win[W_D_INERTIA], t):
        d = k.vec[D_INERTIA]
        return Inertia(
            nominal.mass + d[0],
            nominal.axial + d[1],
            nominal.transverse + d[2],
            nominal.gravity,
        )
    return nominal


@inplace
def whole_steps(delay_s: float, h: float) -> int:
    """A delay in whole plant steps of h seconds (rounded to the nearest)."""
    return int(delay_s / h + 0.5)


@inlined
def delay_steps(k: UncertaintyKernel, t: float, h: float) -> int:
    """The control delay at time t in whole plant steps of h seconds (0 outside its window)."""
    return whole_steps(k.delay_s, h) if _on(k.win[W_DELAY], t) else 0


def delay_buffer_rows(unc: Uncertainty, h: float) -> int:
    """Rows of the plant's command history: the longest delay in plant steps, plus one."""
    delay = unc.get(ControlDelay)
    return (whole_steps(delay.delay_s, h) if delay else 0) + 1


@inlined
def com_offset_on(k: UncertaintyKernel, t: float) -> bool:
    """Whether the centre-of-mass offset acts at time t (row COM_OFFSET, else NO_COM_OFFSET)."""
    return _on(k.win[W_COM], t)

