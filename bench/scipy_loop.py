"""The same closed loop written the way a plain scipy user would: solve_ivp between control steps.

Both sides fly 20 s of a 30 deg roll sinusoid with a computed-torque PD on SO(3) on the true state, the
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

from smp_flightsim.control.so3 import HYSTERESIS, tracking_errors
from smp_flightsim.geometry.attitude import geodesic
from smp_flightsim.model import plant as plant_module
from smp_flightsim.model.dynamics import inertia, inverse_dynamics
from smp_flightsim.model.kinematics import jacobian_parts_into
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import RandomSlip, Uncertainty, preset

MECH = MechanicalParams()
B = inertia(MECH)
UNC = Uncertainty(tuple(c for c in preset("rig").components if not isinstance(c, RandomSlip)), "rig-deterministic")
DT, T = 0.02, 20.0
W = 4.0


def _reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = neutral_pose(MECH)
    a, w = math.radians(30), 2 * math.pi * 0.05
    roll = a * math.sin(w * t)
    pose, rate, acc = n.copy(), np.zeros(6), np.zeros(6)
    pose[3:7] = (math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0)
    rate[3], acc[3] = a * w * math.cos(w * t), -a * w * w * math.sin(w * t)
    return pose, rate, acc


def _control(t: float, x: np.ndarray, xd: np.ndarray) -> np.ndarray:
    """Computed-torque PD on SO(3) on the true state (`control.so3`)."""
    pose, rate, acc = _reference(t)
    e, ed, a_ff, u = np.empty(6), np.empty(6), np.empty(6), np.empty(6)
    tracking_errors(x, xd, pose, rate, acc, 1.0, HYSTERESIS, e, ed, a_ff)
    inverse_dynamics(B, a_ff + 2 * W * ed + W * W * e, xd[3:6], u)
    return u


def ours(plant_rate_hz: float = 1000.0) -> tuple[np.ndarray, float]:
    plant = SimulatedPlant(PlantParams(uncertainty=UNC, sensors=SensorParams.ideal(), plant_rate_hz=plant_rate_hz))
    n_sub = int(round(plant_rate_hz * DT))
    attitudes = []
    t0 = time.perf_counter()
    for k in range(int(T / DT)):
        b = plant.buffers
        u = _control(k * DT, b.x.copy(), b.xd.copy())
        plant.advance(u, n_sub)
        attitudes.append(plant.buffers.x[3:7].copy())
    return np.array(attitudes), time.perf_counter() - t0


def scipy_user(rtol: float) -> tuple[np.ndarray, float]:
    plant = SimulatedPlant(PlantParams(uncertainty=UNC, sensors=SensorParams.ideal()))
    pk, uk, work, ou = plant._pk, plant._uk, plant._work, np.zeros(6)

    def _rhs(t: float, s: np.ndarray, u: np.ndarray) -> np.ndarray:
        x, q = s[0:7].copy(), s[13:19].copy()
        x[3:7] /= np.linalg.norm(x[3:7])
        jacobian_parts_into(pk.geo, q, work.parts, work.p0, work.jac)
        plant_module._rhs(pk, uk, work.parts, work.forces, work.tmp, t, x, s[7:13].copy(), q, u, ou, work.kx[0], work.kv[0], work.kq[0], work.kdk[0],
                          work.ktw[0], False)  # fmt: skip
        return np.concatenate([work.kx[0], work.kv[0], work.kq[0]])  # pose, v and q derivatives

    s = np.concatenate([plant.buffers.x, plant.buffers.v, plant.buffers.q])
    attitudes = []
    t0 = time.perf_counter()
    for k in range(int(T / DT)):
        x = s[0:7].copy()
        x[3:7] /= np.linalg.norm(x[3:7])
        _rhs(k * DT, s, np.zeros(6))
        u = _control(k * DT, x, work.ktw[0].copy())
        sol = solve_ivp(_rhs, (k * DT, (k + 1) * DT), s, args=(u,), rtol=rtol, atol=rtol * 1e-3, method="RK45")
        s = sol.y[:, -1]
        attitudes.append(s[3:7] / np.linalg.norm(s[3:7]))
    return np.array(attitudes), time.perf_counter() - t0


def _max_angle(a: np.ndarray, b: np.ndarray) -> float:
    return max(geodesic(p, q) for p, q in zip(a, b))


def solve_ivp_ratio() -> dict[str, float]:
    ours(1000.0)  # compile
    truth, _ = ours(20000.0)
    mine, wall = ours(1000.0)
    err_ours = _max_angle(mine, truth)
    for rtol in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9):
        theirs, wall_scipy = scipy_user(rtol)
        err = _max_angle(theirs, truth)
        if err <= err_ours:
            break
    return {"ratio": wall_scipy / wall, "rtol": rtol, "error_ours_rad": err_ours, "error_scipy_rad": err, "ours_s": wall, "scipy_s": wall_scipy}
