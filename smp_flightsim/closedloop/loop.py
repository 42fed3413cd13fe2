"""The closed loop: the one place where reference, controller, plant and log are wired.

The plant runs at `PlantParams.plant_rate_hz` (default 1 kHz); the controller at
`SimConfig.control_rate_hz` (default 50 Hz, the rig's cRIO rate) with its command held between
calls (zero-order hold). The plant rate must be a whole multiple of the control rate. Time is
the step count times the step: nothing here reads a clock, so a run replays bit-exactly.

One loop, compiled: `SEGMENT_STEPS` control steps a call, each the sensors, the controller's
kernel (`control.registry.controller_step`, compiled for the controller's kind), the log row
writer and the plant's step; between calls the finished rows go to the log and `on_row`. Every
controller of `control.registry` flies here, and the rig link runs the same kernels from Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any, NamedTuple

import numpy as np

from smp_flightsim import __version__
from smp_flightsim.closedloop.reference import ReferenceTrajectory, sample
from smp_flightsim.control.interface import COMMAND_SIZE, DK_HAT, SIGMA, Controller, Measurement, ReferenceSample, U
from smp_flightsim.control.registry import controller_step, kind
from smp_flightsim.jit import kernel, literally
from smp_flightsim.jit.entry import cached_entry
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, advance_reserved, neutral_pose
from smp_flightsim.model.sensors import assemble_measurement
from smp_flightsim.runlog import COLUMNS, RunLog
from smp_flightsim.runlog.rows import AT, record, reference_table


@dataclass(frozen=True)
class SimConfig:
    """Run length, control rate and seed."""

    duration_s: float
    control_rate_hz: float = 50.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.duration_s > 0 and math.isfinite(self.duration_s)):
            raise ValueError("duration_s must be positive and finite")
        if not (self.control_rate_hz > 0 and math.isfinite(self.control_rate_hz)):
            raise ValueError("control_rate_hz must be positive")

    @staticmethod
    def check_rates(plant_rate_hz: float, control_rate_hz: float) -> None:
        """ValueError unless the plant rate is a whole multiple of the control rate."""
        substeps(plant_rate_hz, control_rate_hz)


def substeps(plant_rate_hz: float, control_rate_hz: float) -> int:
    """Plant steps per control step; ValueError unless the ratio is a whole number."""
    n = round(plant_rate_hz / control_rate_hz)
    if n < 1 or abs(n * control_rate_hz - plant_rate_hz) > 1e-9 * plant_rate_hz:
        raise ValueError(f"plant rate {plant_rate_hz:g} Hz must be a whole multiple of the control rate {control_rate_hz:g} Hz")
    return n


def control_period(plant_rate_hz: float, control_rate_hz: float) -> float:
    """The control period (s): a whole number of plant steps (`substeps`)."""
    return substeps(plant_rate_hz, control_rate_hz) / plant_rate_hz


def control_times(duration_s: float, dt_s: float) -> np.ndarray:
    """The control steps' times (s) in a run of duration_s: k dt_s for k = 0, 1, ... below duration_s
    (a step that ends the run to within 1e-9 of a period is not one)."""
    return np.arange(int(math.floor(duration_s / dt_s + 1e-9))) * dt_s


SEGMENT_STEPS = 50  # control steps per call of the compiled loop


class LoopRows(NamedTuple):
    """The rows a call of the compiled loop flies: the log's rows (their time and reference cells
    filled; `record` writes the rest at the columns `at`, its Euler memory `near` (2, 3) carried
    from call to call) and the absolute reference, one row each (pose (n, 7), rate and accel (n, 6))."""

    table: np.ndarray
    at: np.ndarray
    near: np.ndarray
    pose: np.ndarray
    rate: np.ndarray
    accel: np.ndarray


class LoopController(NamedTuple):
    """A compiled controller's arguments (`control.interface.KernelController`): its nominal model,
    gains, state (advanced in place) and step (s); `out` receives each step's command (`COMMAND_SIZE`)."""

    geometry: Any
    inertia: Any
    params: np.ndarray
    state: np.ndarray
    dt_s: float
    out: np.ndarray


class LoopPlant(NamedTuple):
    """The simulated plant's arguments (`model.plant`): its kernels, buffers and scratch, the held
    command's buffer, whether the slip is random, the step h (s) and steps per control step, the
    noise rows one control step draws, and the motor-rate factors of Eq. (13) for the log; `pose`
    and `rate` receive each control step's measurement."""

    kernel: Any
    uncertainty: Any
    sensors: Any
    buffers: Any
    work: Any
    u: np.ndarray
    ou_on: bool
    h_s: float
    substeps: int
    rows_per: int
    motor_factor: np.ndarray
    pose: np.ndarray
    rate: np.ndarray


@kernel
def _segment(kind: int, k0: int, k1: int, rows: LoopRows, c: LoopController, p: LoopPlant, noise: np.ndarray, first: int,
             flags: int) -> tuple[int, int, int]:  # fmt: skip
    """Control steps k0 .. k1 - 1: sensors, the controller (`kind`, `control.registry`), the row,
    the plant (its noise from row `first` of `noise` on; `flags` the limit bits of the last step).
    Returns (the step it stopped at, 0 or the row writer's error code there, the limit bits)."""
    b, out = p.buffers, c.out
    for k in range(k0, k1):
        assemble_measurement(p.kernel.geo, b.enc_pos, b.enc_vel, b.imu, p.pose, p.rate)
        out[DK_HAT] = np.nan
        out[SIGMA] = np.nan
        controller_step(literally(kind), c.geometry, c.inertia, c.params, c.state, p.pose, p.rate, b.enc_pos, b.enc_vel, flags != 0,
                        rows.pose[k], rows.rate[k], rows.accel[k], c.dt_s, out)  # fmt: skip
        bad = record(rows.at, rows.table[k], rows.near, b.x, b.xd, p.pose, p.rate, b.q, b.qd, out[U], out[DK_HAT], out[SIGMA], flags, b.dk,
                     p.motor_factor)  # fmt: skip
        if bad != 0:
            return k, bad, flags
        p.u[:] = out[U]
        flags = advance_reserved(p.kernel, p.uncertainty, p.sensors, b, p.work, p.u, p.h_s, p.substeps, noise, first + (k - k0) * p.rows_per,
                                 p.ou_on)  # fmt: skip
    return k1, 0, flags


class ClosedLoop:
    """The simulated closed loop, flown a stretch of control steps at a time (`control_steps`): `simulate`
    flies a whole reference through it in segments, the live loop one control period at a time.
    TypeError for a controller without a compiled kernel."""

    def __init__(self, controller: Controller[Any], plant_params: PlantParams, control_rate_hz: float, seed: int, initial: InitialState,
                 first_reference: ReferenceSample) -> None:  # fmt: skip
        self.kind = kind(controller)
        self.controller = controller
        self.n_sub = substeps(plant_params.plant_rate_hz, control_rate_hz)
        self.dt_s = self.n_sub / plant_params.plant_rate_hz
        self.plant = SimulatedPlant(plant_params, seed=seed)
        self.plant.reset(initial)
        b = self.plant.buffers
        self._pose, self._rate = np.empty(7), np.empty(6)
        self.plant.measure(self._pose, self._rate)
        meas = Measurement(0.0, self._pose.copy(), self._rate.copy(), b.enc_pos.copy(), b.enc_vel.copy(), 0)
        geo, inertia = controller.model
        self._c = LoopController(geo, inertia, controller.params_array, controller.initial_state(meas, first_reference).values, self.dt_s,
                                 np.full(COMMAND_SIZE, np.nan))  # fmt: skip
        pk, uk, sk, b, w, u, ou_on = self.plant.kernel_args
        self._p = LoopPlant(pk, uk, sk, b, w, u, ou_on, self.plant.dt_s, self.n_sub, self.plant.rows_per_advance(self.n_sub),
                            plant_params.mechanical.motor_rate_factors(), self._pose, self._rate)  # fmt: skip
        self._flags = 0
        self._entry: Any = None
        self.steps = 0  # control steps flown

    def control_steps(self, table: np.ndarray, near: np.ndarray, ref_pose: np.ndarray, ref_rate: np.ndarray, ref_accel: np.ndarray) -> FloatingPointError | None:
        """One control step per row of table (its time and reference cells filled; the reference
        absolute, C-contiguous rows), writing the rest of each row; near (2, 3) is `record`'s Euler
        memory, carried from call to call. On a non-finite command or a diverged plant the rows
        before it are written (`steps` counts them) and the error is returned."""
        n = len(table)
        noise, first = self.plant.reserve(n, self.n_sub)
        args = (0, n, LoopRows(table, AT, near, ref_pose, ref_rate, ref_accel), self._c, self._p, noise, first, self._flags)
        self._entry = self._entry or cached_entry(_segment, args, self.kind)
        k_end, bad, self._flags = self._entry(self.kind, *args)
        self.steps += k_end
        return _failure(bad, self.controller, float(table[k_end, 0])) if bad else None


def simulate(
    controller: Controller[Any],
    reference: ReferenceTrajectory,
    plant_params: PlantParams,
    config: SimConfig,
    initial: InitialState = InitialState(),
    on_row: Callable[[np.ndarray], None] | None = None,
) -> RunLog:
    """Run the closed loop and return its log (in memory; `logged.simulate_logged` writes it too).

    `on_row` receives each finished row (log units), in bursts of `SEGMENT_STEPS` rows after the
    compiled loop has flown them. TypeError for a controller without a compiled kernel.
    """
    t = control_times(config.duration_s, control_period(plant_params.plant_rate_hz, config.control_rate_hz))
    n = len(t)
    ref = sample(reference, t, neutral_pose(plant_params.mechanical))
    table, near = reference_table(t, ref.pose, ref.rate, ref.accel, ref.cue)
    loop = ClosedLoop(controller, plant_params, config.control_rate_hz, config.seed, initial, ref.at(0))
    k = 0
    while k < n:
        k1 = min(n, k + SEGMENT_STEPS)
        failure = loop.control_steps(table[k:k1], near, ref.pose[k:k1], ref.rate[k:k1], ref.accel[k:k1])
        k_end = loop.steps
        if on_row is not None:
            for row in table[k:k_end]:
                on_row(row)
        if failure is not None:
            raise failure
        k = k_end
    meta = run_metadata(controller, plant_params, config.control_rate_hz, config.seed, config.duration_s)
    meta["limit_counts"] = loop.plant.limit_counts()
    return RunLog(None, meta, {c: table[:, j] for j, c in enumerate(COLUMNS)})  # type: ignore[arg-type]


def _failure(code: int, controller: Controller[Any], t_s: float) -> FloatingPointError:
    """The error for the row writer's code 1 (non-finite command) or 2 (diverged plant)."""
    if code == 1:
        return FloatingPointError(f"controller {controller.name} returned a non-finite command at t = {t_s:.3f} s")
    return FloatingPointError(f"the plant state diverged at t = {t_s:.3f} s")


def run_metadata(controller: Controller[Any], plant_params: PlantParams, control_rate_hz: float, seed: int,
                 duration_s: float | None) -> dict[str, Any]:  # fmt: skip
    """The sidecar fields that describe a run on the simulated plant (without what was flown:
    scenario, maneuver, live); duration None for a run that lasts until it is stopped (`live`)."""
    return {
        "software_version": __version__,
        "controller": controller.describe(),
        "plant": "sim",
        "uncertainty": plant_params.uncertainty.describe(),
        "sensors": asdict(plant_params.sensors),
        "seed": seed,
        "plant_rate_hz": plant_params.plant_rate_hz,
        "control_rate_hz": control_rate_hz,
        "duration_s": duration_s,
    }
