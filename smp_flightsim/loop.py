"""The closed loop: the one place where reference, controller, plant and log are wired.

The plant runs at `PlantParams.plant_rate_hz` (default 1 kHz); the controller at
`SimConfig.control_rate_hz` (default 50 Hz, the rig's cRIO rate) with its command held between
calls (zero-order hold). The plant rate must be a whole multiple of the control rate. Time is
the step count times the step: nothing here reads a clock, so a run replays bit-exactly.

Every controller runs in the Python loop of `simulate` except DOB-SMC itself (the default), whose
steps after the first run compiled, `SEGMENT_STEPS` at a time: the same kernels (sensors,
`step_kernel`, the row writer, the plant's step) in the same order, so the numbers are the same
(the tests compare both loops bit for bit). That loop calls `step_kernel`, not `DobSmc.step`: a
subclass (or a patched `step`) takes the Python loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from numba import njit

from smp_flightsim import __version__
from smp_flightsim.control.dob_smc import DobSmc, DobSmcState, step_kernel
from smp_flightsim.control.interface import Controller, Measurement
from smp_flightsim.control.observer import ObserverState
from smp_flightsim.model.kinematics import BoundKernel
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, advance_reserved, neutral_pose
from smp_flightsim.model.sensors import assemble_measurement
from smp_flightsim.reference import ReferenceTrajectory, SampledReference, sample
from smp_flightsim.runlog import COLUMNS, INDEX, REF_ACCEL_COLUMNS, REF_RATE_COLUMNS, RunLog, RunLogWriter

_DEG = 180.0 / math.pi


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


@njit(cache=True)
def pose_to_log(cells: np.ndarray, pose: np.ndarray) -> None:
    """Write poses (..., 6) in SI into log cells (..., 6): metres as they are, radians in degrees."""
    cells[..., 0:3] = pose[..., 0:3]
    cells[..., 3:6] = pose[..., 3:6] * _DEG


@njit(cache=True)
def _record(
    at: np.ndarray, row: np.ndarray, x: np.ndarray, meas: np.ndarray, q: np.ndarray, qd: np.ndarray, u: np.ndarray,
    flags: int, dk: np.ndarray, motor_factor: np.ndarray, dk_hat: np.ndarray, sigma: np.ndarray,
) -> int:
    """Write the plant's and the command's cells of one log row; `at` holds the first columns of
    x, meas, q, qdot, u, limit_flags, dk, qa, dk_hat and sigma. Returns 1 (nothing written) if u
    is not finite, 2 if the plant state x is not finite, else 0."""
    if not np.isfinite(u).all():
        return 1
    pose_to_log(row[at[0] : at[0] + 6], x)
    pose_to_log(row[at[1] : at[1] + 6], meas)
    row[at[2] : at[2] + 6] = q
    row[at[3] : at[3] + 6] = qd
    row[at[4] : at[4] + 6] = u
    row[at[5]] = flags
    row[at[6] : at[6] + 6] = dk
    row[at[7] : at[7] + 6] = motor_factor * qd
    row[at[8] : at[8] + 6] = dk_hat
    row[at[9] : at[9] + 6] = sigma
    return 0 if np.isfinite(x).all() else 2


SEGMENT_STEPS = 50  # control steps per call of the compiled loop


@njit(cache=True)
def _dob_smc_segment(
    k0: int, k1: int, table: np.ndarray, at: np.ndarray, ref_pose: np.ndarray, ref_rate: np.ndarray, ref_accel: np.ndarray,
    dt_c: float, prm: Any, z0: np.ndarray, z1: np.ndarray, z2: np.ndarray, q_prev: np.ndarray, integral: np.ndarray,
    pk: Any, uk: Any, sk: Any, b: Any, w: Any, ou_on: bool, u_buf: np.ndarray, h: float, n_sub: int, noise: np.ndarray,
    first: int, rows_per: int, flags: int, motor_factor: np.ndarray, pose: np.ndarray, rate: np.ndarray,
) -> tuple[int, int, int, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Control steps k0 .. k1 - 1 of `simulate` with DOB-SMC, compiled: the same kernels in the
    same order as the Python loop (sensors, `step_kernel`, the row writer, `advance_reserved`).
    Returns (the step it stopped at, 0 or the row writer's error code there, the limit bits, and
    the controller state z0, z1, z2, q_prev, integral)."""
    for k in range(k0, k1):
        assemble_measurement(pk.geo, b.enc_pos, b.enc_vel, b.imu, pose, rate)
        q, qdot = b.enc_pos.copy(), b.enc_vel.copy()
        u, sigma, integral, z0, z1, z2 = step_kernel(
            *prm, z0, z1, z2, q_prev, pose, q, qdot, ref_pose[k], ref_rate[k], ref_accel[k], integral, flags != 0, dt_c
        )
        q_prev = q
        bad = _record(at, table[k], b.x, pose, b.q, b.qd, u, flags, b.dk, motor_factor, z1, sigma)
        if bad != 0:
            return k, bad, flags, z0, z1, z2, q_prev, integral
        u_buf[:] = u
        flags = advance_reserved(pk, uk, sk, b, w, u_buf, h, n_sub, noise, first + (k - k0) * rows_per, ou_on)
    return k1, 0, flags, z0, z1, z2, q_prev, integral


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

    `on_row` receives each finished row (log units), e.g. for progress or a live view; with
    DOB-SMC, in bursts of `SEGMENT_STEPS` rows after the compiled loop has flown them.
    """
    n_sub = substeps(plant_params.plant_rate_hz, config.control_rate_hz)
    dt_c = n_sub / plant_params.plant_rate_hz
    n = int(math.floor(config.duration_s / dt_c + 1e-9))
    t = np.arange(n) * dt_c
    plant = SimulatedPlant(plant_params, seed=config.seed)
    plant.reset(initial)
    ref = sample(reference, t, neutral_pose(plant_params.mechanical))
    table = np.full((n, len(COLUMNS)), np.nan)
    table[:, 0] = t
    for start, values in ((INDEX["ref_x_m"], ref.pose), (INDEX[REF_RATE_COLUMNS[0]], ref.rate), (INDEX[REF_ACCEL_COLUMNS[0]], ref.accel)):
        pose_to_log(table[:, start : start + 6], values)
    b = plant.buffers
    pose, rate = np.empty(6), np.empty(6)
    flags = 0
    state: Any = None
    firsts = ("x_m", "meas_x_m", "q1_m", "q1dot_m_s", "u1", "limit_flags", "dk1", "qa1_rad_s", "dk_hat1", "sigma1")
    at = np.array([INDEX[c] for c in firsts])
    motor_factor = plant_params.mechanical.motor_rate_factors()  # Eq. (13)
    z6 = np.zeros(6)
    record = BoundKernel(_record, (at,), (np.zeros(len(COLUMNS)), b.x, pose, b.q, b.qd, z6, 0, b.dk, motor_factor, z6, z6))
    empty = np.full(6, np.nan)  # the cells of what a controller does not report
    k = 0
    while k < n:
        if k > 0 and type(controller) is DobSmc:  # the default controller: the compiled loop, same numbers
            k1 = min(n, k + SEGMENT_STEPS)
            k, flags, state = _run_dob_smc(controller, state, plant, table, at, ref, k, k1, dt_c, n_sub, flags, motor_factor, pose, rate, t, log, on_row)
            continue
        plant.measure(pose, rate)
        meas = Measurement(float(t[k]), pose.copy(), rate.copy(), b.enc_pos.copy(), b.enc_vel.copy(), flags)
        rk = ref.at(k)
        if k == 0:
            state = controller.initial_state(meas, rk)
        cmd, state = controller.step(state, meas, rk, dt_c)
        u = np.asarray(cmd.u, dtype=np.float64)
        row = table[k]
        dk_hat = empty if cmd.dk_hat is None else np.asarray(cmd.dk_hat, dtype=np.float64)
        sigma = empty if cmd.sigma is None else np.asarray(cmd.sigma, dtype=np.float64)
        bad = record((row, b.x, pose, b.q, b.qd, u, flags, b.dk, motor_factor, dk_hat, sigma)) if u.shape == (6,) else 1
        if bad:
            raise _failure(bad, controller, float(t[k]))
        if log is not None:
            log.write(row)
        if on_row is not None:
            on_row(row)
        flags = plant.advance(u, n_sub)
        k += 1
    meta = run_metadata(controller, plant_params, config)
    meta["limit_counts"] = plant.limit_counts()
    return RunLog(log.path if log else None, meta, {c: table[:, j] for j, c in enumerate(COLUMNS)})  # type: ignore[arg-type]


def _failure(code: int, controller: Controller[Any], t_s: float) -> FloatingPointError:
    """The error for the row writer's code 1 (non-finite command) or 2 (diverged plant)."""
    if code == 1:
        return FloatingPointError(f"controller {controller.name} returned a non-finite command at t = {t_s:.3f} s")
    return FloatingPointError(f"the plant state diverged at t = {t_s:.3f} s")


def _run_dob_smc(
    controller: DobSmc, state: DobSmcState, plant: SimulatedPlant, table: np.ndarray, at: np.ndarray, ref: SampledReference,
    k0: int, k1: int, dt_c: float, n_sub: int, flags: int, motor_factor: np.ndarray, pose: np.ndarray, rate: np.ndarray,
    t: np.ndarray, log: RunLogWriter | None, on_row: Callable[[np.ndarray], None] | None,
) -> tuple[int, int, DobSmcState]:
    """Steps k0 .. k1 - 1 with DOB-SMC in one compiled call, then their rows to the log and `on_row`;
    (the next step, the limit bits, the controller state)."""
    pk, uk, sk, b, w, u_buf, ou_on = plant.kernel_args
    noise, first = plant.reserve(k1 - k0, n_sub)
    o = state.observer
    k, bad, flags, z0, z1, z2, q_prev, integral = _dob_smc_segment(
        k0, k1, table, at, ref.pose, ref.rate, ref.accel, dt_c, controller.step_params, o.z0, o.z1, o.z2, o.q_prev,
        state.integral, pk, uk, sk, b, w, ou_on, u_buf, plant.dt_s, n_sub, noise, first, plant.rows_per_advance(n_sub), flags,
        motor_factor, pose, rate,
    )  # fmt: skip
    for row in table[k0:k]:
        if log is not None:
            log.write(row)
        if on_row is not None:
            on_row(row)
    if bad:
        raise _failure(bad, controller, float(t[k]))
    return k, flags, DobSmcState(ObserverState(z0, z1, z2, q_prev), integral)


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
