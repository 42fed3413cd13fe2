"""The same closed loop written the way a plain scipy user would: solve_ivp between control steps.

Both sides fly 20 s of a 30 deg roll sinusoid with a computed-torque PD on the true state, the
plant of `model/plant.py` under the rig preset's deterministic uncertainties (slip, flattened
sphere, coupling error, friction, eccentric mass, inertia mismatch; the random slip left out so
both see the same plant), u held over each 20 ms control step. The scipy side calls the plant's
own compiled right-hand side (one implementation of each equation), so the ratio is that of the
integration scheme and its per-step Python overhead; its tolerance is tightened until its error
against a 20 kHz reference is no larger than ours at 1 kHz ("same accuracy").
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from smp_flightsim.model import plant as plant_module
from smp_flightsim.model.dynamics import coriolis, gravity_vector, inertia, mass_matrix
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import RandomSlip, Uncertainty, preset

MECH = MechanicalParams()
B = inertia(MECH)
UNC = Uncertainty(tuple(c for c in preset("rig").components if not isinstance(c, RandomSlip)), "rig-deterministic")
ZERO3 = np.zeros(3)
DT, T = 0.02, 20.0
W = 4.0


def _reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = neutral_pose(MECH)
    a, w = math.radians(30), 2 * math.pi * 0.05
    pose, rate, acc = n.copy(), np.zeros(6), np.zeros(6)
    pose[3], rate[3], acc[3] = a * math.sin(w * t), a * w * math.cos(w * t), -a * w * w * math.sin(w * t)
    return pose, rate, acc


def _control(t: float, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
    pose, rate, acc = _reference(t)
    a = acc + 2 * W * (rate - xd) + W * W * (pose - x)
    return mass_matrix(B, x) @ a + coriolis(B, x, xd) + gravity_vector(B, x, ZERO3)


def ours(plant_rate_hz: float = 1000.0) -> tuple[np.ndarray, float]:
    plant = SimulatedPlant(PlantParams(uncertainty=UNC, sensors=SensorParams.ideal(), plant_rate_hz=plant_rate_hz))
    n_sub = int(round(plant_rate_hz * DT))
    rolls = []
    t0 = time.perf_counter()
    for k in range(int(T / DT)):
        b = plant.buffers
        u = _control(k * DT, b.x.copy(), b.xd.copy())
        plant.advance(u, n_sub)
        rolls.append(plant.buffers.x[3])
    return np.array(rolls), time.perf_counter() - t0


def scipy_user(rtol: float) -> tuple[np.ndarray, float]:
    plant = SimulatedPlant(PlantParams(uncertainty=UNC, sensors=SensorParams.ideal()))
    pk, uk, work, ou, out = plant._pk, plant._uk, plant._work, np.zeros(6), np.empty((4, 6))

    def _rhs(t: float, s: np.ndarray, u: np.ndarray) -> np.ndarray:
        plant_module._derivative(pk, uk, work, t, s[0:6], s[6:12], s[12:18], u, ou, out, False)
        return out[0:3].flatten()  # x_dot, v_dot, q_dot

    s = np.concatenate([plant.buffers.x, plant.buffers.v, plant.buffers.q])
    rolls = []
    t0 = time.perf_counter()
    for k in range(int(T / DT)):
        x = s[0:6]
        xd = _rhs(k * DT, s, np.zeros(6))[0:6]
        u = _control(k * DT, x, xd)
        sol = solve_ivp(_rhs, (k * DT, (k + 1) * DT), s, args=(u,), rtol=rtol, atol=rtol * 1e-3, method="RK45")
        s = sol.y[:, -1]
        rolls.append(s[3])
    return np.array(rolls), time.perf_counter() - t0


def solve_ivp_ratio() -> dict[str, float]:
    ours(1000.0)  # compile
    truth, _ = ours(20000.0)
    mine, wall = ours(1000.0)
    err_ours = float(np.max(np.abs(mine - truth)))
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
        theirs, wall_scipy = scipy_user(rtol)
        err = float(np.max(np.abs(theirs - truth)))
        if err <= err_ours:
            break
    return {"ratio": wall_scipy / wall, "rtol": rtol, "error_ours_rad": err_ours, "error_scipy_rad": err, "ours_s": wall, "scipy_s": wall_scipy}
