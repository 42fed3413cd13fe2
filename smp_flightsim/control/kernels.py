"""Every shipped controller's compiled step behind one call, selected by the controller's kind.

`controller_step(kind, ...)` and `controller_init(kind, ...)` resolve, when compiled, to the one
controller `kind` names (a literal: `numba.literally`), so the closed loop's compiled loop and the
Python `step` of `interface.KernelController` run the same machine code, and a run compiles only
the controller it flies. The common signature of the kernels: (geometry, inertia, params, state,
pose (7,), twist (6,), q (6,), q_dot (6,), limited, ref pose (7,), ref rate (6,), ref accel (6,),
dt, out (18,) = u, Delta_K_hat, sigma); the init kernels take the same without limited, dt and out.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import literally, njit, typeof, types
from numba.core import errors
from numba.extending import overload

from smp_flightsim.compiled import signature_entry
from smp_flightsim.control import computed_torque, dob_smc, ismc, pid
from smp_flightsim.control.interface import KernelController, Measurement, ReferenceSample
from smp_flightsim.model.dynamics import Inertia
from smp_flightsim.model.kinematics import Geometry

OUT_SIZE = 18
KERNELS: dict[int, tuple[Any, Any]] = {  # kind: (step, init)
    dob_smc.KIND_SO3: (dob_smc.so3_step, dob_smc.so3_init),
    dob_smc.KIND_LEVANT: (dob_smc.levant_step, dob_smc.levant_init),
    ismc.KIND_SO3: (ismc.so3_step, ismc.so3_init),
    pid.KIND_SO3: (pid.so3_step, pid.so3_init),
    computed_torque.KIND: (computed_torque.step, computed_torque.init),
    dob_smc.KIND_EULER: (dob_smc.euler_step, dob_smc.euler_init),
    ismc.KIND_EULER: (ismc.euler_step, ismc.euler_init),
    pid.KIND_EULER: (pid.euler_step, pid.euler_init),
}


def _kernel(kind: Any, which: int) -> Any:
    if not isinstance(kind, types.IntegerLiteral) or kind.literal_value not in KERNELS:
        raise errors.TypingError(f"controller kind must be a literal of {sorted(KERNELS)}, got {kind}")
    return KERNELS[kind.literal_value][which]


def controller_step(kind: int, geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray,
                    q: np.ndarray, qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float,
                    out: np.ndarray) -> None:  # fmt: skip
    """One control step of the controller `kind` (module docstring); st advanced in place. Compiled code only."""
    raise NotImplementedError("controller_step is called from compiled code; from Python use `step`")


def controller_init(kind: int, geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray,
                    q: np.ndarray, qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    """The state of the controller `kind` before its first step, into st. Compiled code only."""
    raise NotImplementedError("controller_init is called from compiled code; from Python use `initial_state`")


@overload(controller_step)
def _step_overload(kind, geo, b, prm, st, pose, rate, q, qd, limited, rpose, rrate, racc, dt, out):  # type: ignore[no-untyped-def]
    kernel = _kernel(kind, 0)

    def impl(kind, geo, b, prm, st, pose, rate, q, qd, limited, rpose, rrate, racc, dt, out):  # type: ignore[no-untyped-def]
        kernel(geo, b, prm, st, pose, rate, q, qd, limited, rpose, rrate, racc, dt, out)

    return impl


@overload(controller_init)
def _init_overload(kind, geo, b, prm, st, pose, rate, q, qd, rpose, rrate, racc):  # type: ignore[no-untyped-def]
    kernel = _kernel(kind, 1)

    def impl(kind, geo, b, prm, st, pose, rate, q, qd, rpose, rrate, racc):  # type: ignore[no-untyped-def]
        kernel(geo, b, prm, st, pose, rate, q, qd, rpose, rrate, racc)

    return impl


@njit(cache=True)
def _step_entry(kind: int, geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray,
                q: np.ndarray, qd: np.ndarray, limited: bool, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray, dt: float,
                out: np.ndarray) -> None:  # fmt: skip
    controller_step(literally(kind), geo, b, prm, st, pose, rate, q, qd, limited, rpose, rrate, racc, dt, out)


@njit(cache=True)
def _init_entry(kind: int, geo: Geometry, b: Inertia, prm: np.ndarray, st: np.ndarray, pose: np.ndarray, rate: np.ndarray,
                q: np.ndarray, qd: np.ndarray, rpose: np.ndarray, rrate: np.ndarray, racc: np.ndarray) -> None:  # fmt: skip
    controller_init(literally(kind), geo, b, prm, st, pose, rate, q, qd, rpose, rrate, racc)


_ENTRIES: dict[tuple[str, int], Any] = {}


def literal_entry(kernel: Any, kind: int, example: tuple[Any, ...]) -> Any:
    """`compiled.signature_entry` of `kernel` for the literal `kind` and the types of `example`
    (the remaining arguments), looked up once per process and kind: every call passes the same
    types (the callers make them so, e.g. `_f`)."""
    key = (kernel.py_func.__qualname__, kind)
    if key not in _ENTRIES:
        _ENTRIES[key] = signature_entry(kernel, (types.literal(kind), *(typeof(a) for a in example)))
    return _ENTRIES[key]


def _check(c: KernelController) -> None:
    if c.kind not in KERNELS:
        raise ValueError(f"controller {c.name!r} has no compiled kernel (kind {c.kind})")


def initial_state(c: KernelController, meas: Measurement, ref: ReferenceSample) -> np.ndarray:
    """The controller's state array before its first step."""
    _check(c)
    geo, b = c.model
    st = np.zeros(c.state_size)
    args = (geo, b, c.params_array, st, _f(meas.pose), _f(meas.rate), _f(meas.q), _f(meas.qdot), _f(ref.pose), _f(ref.rate), _f(ref.accel))
    literal_entry(_init_entry, c.kind, args)(c.kind, *args)
    return st


def step(c: KernelController, st: np.ndarray, meas: Measurement, ref: ReferenceSample, dt_s: float) -> np.ndarray:
    """One step from Python: st advanced in place; returns out (18,) = u, Delta_K_hat, sigma."""
    _check(c)
    geo, b = c.model
    out = np.full(OUT_SIZE, np.nan)
    args = (geo, b, c.params_array, st, _f(meas.pose), _f(meas.rate), _f(meas.q), _f(meas.qdot), meas.limit_flags != 0,
            _f(ref.pose), _f(ref.rate), _f(ref.accel), float(dt_s), out)  # fmt: skip
    literal_entry(_step_entry, c.kind, args)(c.kind, *args)
    return out


def _f(a: np.ndarray) -> np.ndarray:
    """a as a C-contiguous native float64 array (what the compiled entry points take)."""
    return np.ascontiguousarray(a, dtype=np.float64)
