"""The interface every controller implements, and the values that cross it.

A controller is an immutable object holding its parameters; its state is an explicit value that
`initial_state` creates and `step` returns anew, so a run is a fold over time and replays
bit-exactly. Units are SI; frames are those of `model.params` and `geometry.attitude`: a pose is
[P0 (m, base frame), quaternion (w, x, y, z), body -> base], a twist [P0_dot (m/s, base frame),
omega (rad/s, body axes)]. The reference's angular rate and acceleration are in the *desired*
body frame (the frame of its own quaternion).

The shipped controllers are `KernelController`s: their step is one compiled kernel (`kernels`,
the controller's module), which the closed loop (`closedloop.loop`) calls in its compiled loop
(selected by the controller's kind, `control.registry`) and `step` calls from Python (the rig
link), so each equation has one implementation. Their state is a flat float64 array whose layout
each controller's module documents; their output one array of `COMMAND_SIZE`, laid out as `U`,
`DK_HAT` and `SIGMA` (the only place that layout is written; the kernels write by these names).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, ClassVar, Generic, Protocol, TypeVar

import numpy as np

from smp_flightsim.jit.entry import cached_entry
from smp_flightsim.model.dynamics import Inertia, inertia
from smp_flightsim.model.kinematics import Geometry, geometry
from smp_flightsim.model.params import MechanicalParams

S = TypeVar("S")

COMMAND_SIZE = 18  # a kernel's output array:
U = slice(0, 6)  # u = [F (N, base frame), tau (N m, body axes)]
DK_HAT = slice(6, 12)  # the Delta_K estimate (body rates; NaN where the controller has none)
SIGMA = slice(12, 18)  # the sliding variable (the controller's own coordinates; NaN where it has none)


@dataclass(frozen=True)
class Measurement:
    """What the controller sees at one control instant (sensor-derived, not the true state)."""

    time_s: float
    pose: np.ndarray  # (7,) P0 (m), quaternion (AHRS)
    rate: np.ndarray  # (6,) P0_dot from the encoders (m/s), body rates from the AHRS gyro (rad/s)
    q: np.ndarray  # (6,) encoder joint positions: m, rad
    qdot: np.ndarray  # (6,) encoder joint rates: m/s, rad/s
    limit_flags: int  # `model.plant.LimitFlag` bits of the last interval (drive saturation)


@dataclass(frozen=True)
class ReferenceSample:
    """The desired pose and its first two derivatives at one instant."""

    pose: np.ndarray  # (7,) P0_d, q_d
    rate: np.ndarray  # (6,) P0_d_dot, omega_d (desired body frame)
    accel: np.ndarray  # (6,) P0_d_ddot, omega_d_dot (desired body frame)


@dataclass(frozen=True)
class Command:
    """The controller's output: u = [F (N, base frame), tau (N m, body axes)], for
    observer-based controllers the Delta_K estimate, and for sliding-mode controllers the sliding
    variable sigma (None where a controller has none). A paper Euler-form controller's generalised
    torque is turned into the body torque it stands for (`attitude.generalised_to_body_torque_into`)."""

    u: np.ndarray  # (6,)
    dk_hat: np.ndarray | None = None
    sigma: np.ndarray | None = None


class Controller(Protocol, Generic[S]):
    """A tracking controller: `name`, `describe`, `initial_state` and a pure `step`."""

    name: str

    def describe(self) -> dict[str, Any]:
        """Name and gains, JSON-ready (for the run log's sidecar)."""
        ...

    def initial_state(self, meas: Measurement, ref: ReferenceSample) -> S:
        """The controller state before the first step."""
        ...

    def step(self, state: S, meas: Measurement, ref: ReferenceSample, dt_s: float) -> tuple[Command, S]:
        """One control step of dt_s seconds: the command to hold and the next state."""
        ...


@dataclass(frozen=True)
class KernelState:
    """A compiled controller's state: a flat float64 array (layout: the controller's module)."""

    values: np.ndarray


class KernelController:
    """Mixin for the shipped controllers (dataclasses with a `mechanical` field and a `name`): their
    compiled step and initialisation, `kernels` = (step, init) with the common signature below, and
    `kernel_params()` as the gains they read.

    step(geometry, inertia, params, state, pose (7,), twist (6,), q (6,), q_dot (6,), limited,
         ref pose (7,), ref rate (6,), ref accel (6,), dt, out (`COMMAND_SIZE`,)), state advanced in place;
    init: the same without limited, dt and out, the state before the first step into state.
    `reports` says which of dk_hat and sigma the controller fills (the others stay None / NaN)."""

    kernels: ClassVar[tuple[Any, Any]]
    state_size: ClassVar[int]
    reports: ClassVar[tuple[bool, bool]] = (False, False)
    euler_form: ClassVar[bool] = False  # one of the paper's forms on ZYX Euler angles (singular at pitch +/-90 deg)
    mechanical: MechanicalParams
    name: str

    def kernel_params(self) -> np.ndarray:
        """The controller's gains as the flat array its kernel reads."""
        raise NotImplementedError

    @cached_property
    def params_array(self) -> np.ndarray:
        return np.ascontiguousarray(self.kernel_params(), dtype=np.float64)

    @cached_property
    def model(self) -> tuple[Geometry, Inertia]:
        """The nominal model the controller uses (Table I), in the compiled code's form."""
        return geometry(self.mechanical), inertia(self.mechanical)

    def initial_state(self, meas: Measurement, ref: ReferenceSample) -> KernelState:
        geo, b = self.model
        st = np.zeros(self.state_size)
        args = (geo, b, self.params_array, st, _f(meas.pose), _f(meas.rate), _f(meas.q), _f(meas.qdot), _f(ref.pose), _f(ref.rate), _f(ref.accel))
        cached_entry(self.kernels[1], args)(*args)
        return KernelState(st)

    def step(self, state: KernelState, meas: Measurement, ref: ReferenceSample, dt_s: float) -> tuple[Command, KernelState]:
        geo, b = self.model
        st = state.values.copy()
        out = np.full(COMMAND_SIZE, np.nan)
        args = (geo, b, self.params_array, st, _f(meas.pose), _f(meas.rate), _f(meas.q), _f(meas.qdot), meas.limit_flags != 0,
                _f(ref.pose), _f(ref.rate), _f(ref.accel), float(dt_s), out)  # fmt: skip
        cached_entry(self.kernels[0], args)(*args)
        return Command(out[U].copy(), out[DK_HAT].copy() if self.reports[0] else None, out[SIGMA].copy() if self.reports[1] else None), KernelState(st)


def _f(a: np.ndarray) -> np.ndarray:
    """a as a C-contiguous native float64 array (what the compiled entry points take)."""
    return np.ascontiguousarray(a, dtype=np.float64)
