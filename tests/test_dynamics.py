"""Dynamics, Eq. (2): gravity as a potential gradient; energy conservation of the SO(3) plant, and
that it flies the paper's Euler-Lagrange equations."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from smp_flightsim.geometry import attitude as att
from smp_flightsim.model import dynamics as d
from smp_flightsim.model.params import MechanicalParams
from smp_flightsim.model.plant import InitialState, PlantParams, SimulatedPlant, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import EccentricMass, Uncertainty


def test_gravity_vector_is_gradient_of_potential():
    b = d.inertia(MechanicalParams())
    r_c = np.array([0.004, -0.003, -0.002])
    x = np.array([0.01, -0.02, 1.1, 0.4, -0.3, 1.2])
    eps = 1e-6
    grad = np.array([(d.potential_energy(b, x + eps * e, r_c) - d.potential_energy(b, x - eps * e, r_c)) / (2 * eps) for e in np.eye(6)])
    np.testing.assert_allclose(d.gravity_vector(b, x, r_c), grad, atol=1e-6)


def test_mass_matrix_rate_is_time_derivative():
    b = d.inertia(MechanicalParams(inertia_axial_kg_m2=60.0, inertia_transverse_kg_m2=90.0))
    x = np.array([0, 0, 1.1, 0.3, 0.5, 0.2])
    xd = np.array([0, 0, 0, 0.1, -0.4, 0.3])
    h = 1e-6
    fd = (d.mass_matrix(b, x + h * xd) - d.mass_matrix(b, x - h * xd)) / (2 * h)
    np.testing.assert_allclose(d.mass_matrix_rate(b, x, xd), fd, atol=1e-6)


def _energy_drift(mech: MechanicalParams, pose: np.ndarray, rate: tuple, seconds: float, u: np.ndarray | None = None) -> tuple[float, SimulatedPlant, list]:
    plant = SimulatedPlant(PlantParams(mechanical=mech, sensors=SensorParams.ideal()), seed=0)
    plant.reset(InitialState(tuple(pose), rate))
    b = d.inertia(mech)
    no_offset = np.zeros(3)
    e0 = d.body_energy(b, plant.buffers.x, plant.buffers.xd, no_offset)
    worst, attitudes = 0.0, []
    u = np.zeros(6) if u is None else u
    for _ in range(int(seconds * 50)):
        plant.advance(u, 20)
        worst = max(worst, abs(d.body_energy(b, plant.buffers.x, plant.buffers.xd, no_offset) - e0))
        attitudes.append(plant.buffers.x[3:7].copy())
    assert not any(plant.limit_counts().values())
    kinetic = d.body_energy(b, plant.buffers.x, plant.buffers.xd, no_offset) - d.body_energy(b, plant.buffers.x, np.zeros(6), no_offset)
    return worst / kinetic, plant, attitudes


@pytest.mark.parametrize("inertias", [(77.4, 77.4), (60.0, 95.0)])
def test_free_tumbling_through_every_attitude_conserves_energy(inertias):
    mech = MechanicalParams(inertia_axial_kg_m2=inertias[0], inertia_transverse_kg_m2=inertias[1], gravity_m_s2=0.0)
    pose = neutral_pose(mech)
    pose[3:7] = Rotation.from_euler("ZYX", [0.5, 0.1, 0.0]).as_quat(scalar_first=True)
    rate = (0.0, 0.0, 0.0, math.radians(0.5), math.radians(-20), math.radians(0.5))
    drift, plant, attitudes = _energy_drift(mech, pose, rate, 60.0)
    assert drift < 1e-9
    r = Rotation.from_quat(np.array(attitudes), scalar_first=True).as_matrix()
    assert np.max(np.abs(r[:, 2, 0])) > 0.995  # the nose through the vertical, where ZYX angles are singular
    assert np.min(r[:, 2, 2]) < -0.99  # and the cockpit upside down
    assert abs(np.linalg.norm(plant.buffers.x[3:7]) - 1.0) < 1e-12


def test_free_fall_conserves_energy_with_gravity():
    mech = MechanicalParams()
    pose = neutral_pose(mech)
    drift, plant, _ = _energy_drift(mech, pose, (0.02, 0.0, 0.15, 0.05, 0.0, 0.0), 0.03)
    assert drift < 1e-9
    assert plant.buffers.x[2] > pose[2]


def test_the_body_form_plant_flies_the_euler_lagrange_equations_of_eq_2():
    """Away from +/-90 deg pitch the SO(3) plant follows Eq. (2) in ZYX Euler angles (M_A, f and
    gravity of `dynamics`) under the same torque: tau = E^-T u (same power), integrated here with
    scipy at tight tolerance; with unequal inertias and a centre-of-mass offset so every term acts."""
    mech = MechanicalParams(inertia_axial_kg_m2=60.0, inertia_transverse_kg_m2=95.0)
    offset = (0.003, -0.002, -0.004)
    plant = SimulatedPlant(PlantParams(mechanical=mech, uncertainty=Uncertainty((EccentricMass(offset_body_m=offset),)), sensors=SensorParams.ideal()))
    eta0, eta_dot0 = np.array([0.2, -0.3, 0.4]), np.array([0.1, 0.05, -0.08])
    start = neutral_pose(mech)
    start[3:7] = Rotation.from_euler("ZYX", eta0[::-1]).as_quat(scalar_first=True)
    body0 = np.empty(3)
    att.body_from_euler_rates_into(eta0[0], eta0[1], eta_dot0, body0)
    plant.reset(InitialState(tuple(start), (0.0, 0.0, 0.0, *body0)))
    b = d.inertia(mech)
    tau = np.array([4.0, -3.0, 2.5])  # body torque, held
    weight = mech.mass_kg * mech.gravity_m_s2

    def euler_lagrange(_t: float, y: np.ndarray) -> np.ndarray:
        x, xd = np.r_[start[0:3], y[0:3]], np.r_[0.0, 0.0, 0.0, y[3:6]]
        e = np.empty((3, 3))
        for i in range(3):
            att.body_from_euler_rates_into(x[3], x[4], np.eye(3)[i], e[:, i])
        u = np.r_[0.0, 0.0, weight, e.T @ tau]  # the generalised force of the body torque
        acc = np.linalg.solve(d.mass_matrix(b, x), u - d.coriolis(b, x, xd) - d.gravity_vector(b, x, np.asarray(offset)))
        return np.r_[y[3:6], acc[3:6]]

    sol = solve_ivp(euler_lagrange, (0.0, 4.0), np.r_[eta0, eta_dot0], rtol=1e-11, atol=1e-12, dense_output=True)
    worst = 0.0
    for k in range(200):
        plant.advance(np.r_[0.0, 0.0, weight, tau], 20)
        eta = sol.sol(plant.time_s)[0:3]
        q_euler = Rotation.from_euler("ZYX", eta[::-1]).as_quat(scalar_first=True)
        worst = max(worst, att.geodesic(q_euler, plant.buffers.x[3:7]))
    assert abs(np.degrees(eta[1])) > 5 and worst < 1e-9  # it moved, and the two agree to integration tolerance
