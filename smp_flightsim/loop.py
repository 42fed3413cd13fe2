"""The closed loop: the one place where reference, controller, plant and log are wired.

The plant runs at `PlantParams.plant_rate_hz` (default 1 kHz); the controller at
`SimConfig.control_rate_hz` (default 50 Hz, the rig's cRIO rate) with its command held between
calls (zero-order hold). The plant rate must be a whole multiple of the control rate. Time is
the step count times the step: nothing here reads a clock, so a run replays bit-exactly.

One loop, compiled: `SEGMENT_STEPS` control steps a call, each the sensors, the controller's
kernel (`control.kernels.controller_step`, compiled for the controller's kind), the log row
writer and the plant's step; between calls the finished rows go to the log and `on_row`. Every
controller that implements `control.interface.KernelController` (all the shipped ones) flies
here, and the rig link runs the same kernels from Python.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import literally, njit

from smp_flightsim import __version__
from smp_flightsim.control.interface import Controller, KernelController, Measurement
from smp_flightsim.control.kernels import OUT_SIZE, controller_step, literal_entry
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, advance_reserved, neutral_pose
from smp_flightsim.model.sensors import assemble_measurement
from smp_flightsim.reference import ReferenceTrajectory, sample
from smp_flightsim.runlog import COLUMNS, RunLog, RunLogWriter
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


SEGMENT_STEPS = 50  # control steps per call of the compiled loop


@njit(cache=True)
def _segment(
    kind: int, k0: int, k1: int, table: np.ndarray, at: np.ndarray, near: np.ndarray, ref_pose: np.ndarray, ref_rate: np.ndarray,
    ref_accel: np.ndarray, dt_c: float, geo: Any, inertia: Any, prm: np.ndarray, st: np.ndarray, pk: Any, uk: Any, sk: Any, b: Any,
    w: Any, ou_on: bool, u_buf: np.ndarray, h: float, n_sub: int, noise: np.ndarray, first: int, rows_per: int, flags: int,
    motor_factor: np.ndarray, pose: np.ndarray, rate: np.ndarray, out: np.ndarray,
) -> tuple[int, int, int]:
    """Control steps k0 .. k1 - 1: sensors, the controller, the row, the plant. Returns (the step
    it stopped at, 0 or the row writer's error code there, the limit bits)."""
    for k in range(k0, k1):
        assemble_measurement(pk.geo, b.enc_pos, b.enc_vel, b.imu, pose, rate)
        out[6:18] = np.nan
        controller_step(literally(kind), geo, inertia, prm, st, pose, rate, b.enc_pos, b.enc_vel, flags != 0, ref_pose[k], ref_rate[k],
                        ref_accel[k], dt_c, out)  # fmt: skip
        bad = record(at, table[k], near, b.x, b.xd, pose, rate, b.q, b.qd, out, flags, b.dk, motor_factor)
        if bad != 0:
            return k, bad, flags
        u_buf[:] = out[0:6]
        flags = advance_reserved(pk, uk, sk, b, w, u_buf, h, n_sub, noise, first + (k - k0) * rows_per, ou_on)
    return k1, 0, flags


def simulate(
    controller: Controller[Any],
    reference: ReferenceTrajectory,
    plant_params: PlantParams,
    config: SimConfig,
    initial: InitialState = InitialState(),
    log: RunLogWriter | None = None,
    on_row: Callable[[np.ndarray], None] | None = None,
) -> RunLog:
    """Run the closed loop and return its log (in memory; also written to `log` if given).

    `on_row` receives each finished row (log units), in bursts of `SEGMENT_STEPS` rows after the
    compiled loop has flown them. TypeError for a controller without a compiled kernel.
    """
    if not isinstance(controller, KernelController):
        raise TypeError(f"simulate flies compiled controllers (control.interface.KernelController); {type(controller).__name__} is not one")
    n_sub = substeps(plant_params.plant_rate_hz, config.control_rate_hz)
    dt_c = n_sub / plant_params.plant_rate_hz
    n = int(math.floor(config.duration_s / dt_c + 1e-9))
    t = np.arange(n) * dt_c
    plant = SimulatedPlant(plant_params, seed=config.seed)
    plant.reset(initial)
    ref = sample(reference, t, neutral_pose(plant_params.mechanical))
    table, near = reference_table(t, ref.pose, ref.rate, ref.accel, ref.cue)
    b = plant.buffers
    pose, rate = np.empty(7), np.empty(6)
    plant.measure(pose, rate)
    state = controller.initial_state(Measurement(0.0, pose.copy(), rate.copy(), b.enc_pos.copy(), b.enc_vel.copy(), 0), ref.at(0))
    st = state.values
    pk, uk, sk, _, w, u_buf, ou_on = plant.kernel_args
    geo, inertia = controller.model
    out = np.full(OUT_SIZE, np.nan)
    motor_factor = plant_params.mechanical.motor_rate_factors()  # Eq. (13)
    rows_per = plant.rows_per_advance(n_sub)
    flags, k, entry = 0, 0, None
    while k < n:
        k1 = min(n, k + SEGMENT_STEPS)
        noise, first = plant.reserve(k1 - k, n_sub)
        args = (k, k1, table, AT, near, ref.pose, ref.rate, ref.accel, dt_c, geo, inertia, controller.params_array, st, pk, uk, sk, b, w,
                ou_on, u_buf, plant.dt_s, n_sub, noise, first, rows_per, flags, motor_factor, pose, rate, out)  # fmt: skip
        entry = entry or literal_entry(_segment, controller.kind, args)
        k_end, bad, flags = entry(controller.kind, *args)
        for row in table[k:k_end]:
            if log is not None:
                log.write(row)
            if on_row is not None:
                on_row(row)
        if bad:
            raise _failure(bad, controller, float(t[k_end]))
        k = k_end
    meta = run_metadata(controller, plant_params, config)
    meta["limit_counts"] = plant.limit_counts()
    return RunLog(log.path if log else None, meta, {c: table[:, j] for j, c in enumerate(COLUMNS)})  # type: ignore[arg-type]


def _failure(code: int, controller: Controller[Any], t_s: float) -> FloatingPointError:
    """The error for the row writer's code 1 (non-finite command) or 2 (diverged plant)."""
    if code == 1:
        return FloatingPointError(f"controller {controller.name} returned a non-finite command at t = {t_s:.3f} s")
    return FloatingPointError(f"the plant state diverged at t = {t_s:.3f} s")


def run_metadata(controller: Controller[Any], plant_params: PlantParams, config: SimConfig) -> dict[str, Any]:
    """The sidecar fields that describe a simulated run (without scenario or maneuver names)."""
    return {
        "software_version": __version__,
        "controller": controller.describe(),
        "plant": "sim",
        "uncertainty": plant_params.uncertainty.describe(),
        "sensors": asdict(plant_params.sensors),
        "seed": config.seed,
        "plant_rate_hz": plant_params.plant_rate_hz,
        "control_rate_hz": config.control_rate_hz,
        "duration_s": config.duration_s,
    }
