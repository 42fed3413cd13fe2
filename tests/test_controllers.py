"""DOB-SMC, I-SMC and cascade PID: interface, forms, wind-up, determinism."""

import math
import pickle
import subprocess
import sys

import numpy as np
import pytest
from numba.core.errors import TypingError

from smp_flightsim.control.dob_smc import DobSmc
from smp_flightsim.control.interface import Measurement, ReferenceSample
from smp_flightsim.control.ismc import Ismc
from smp_flightsim.control.pid import CascadePid
from smp_flightsim.control.registry import FACTORIES, make_controller
from smp_flightsim.experiments import RunSpec, run_scenario
from smp_flightsim.loop import SimConfig, simulate
from smp_flightsim.metrics import tracking_errors
from smp_flightsim.model.plant import PlantParams, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.reference import Sinusoid
from smp_flightsim.scenario import builtin_scenarios

SCENARIOS = builtin_scenarios()
SINE = Sinusoid(amplitude=(0, 0, 0, math.radians(30), 0, 0), frequency_hz=0.05)


def _meas(flags: int = 0) -> Measurement:
    pose = neutral_pose(PlantParams().mechanical)
    pose[3] = 0.1
    return Measurement(0.0, pose, np.zeros(6), np.array([0.515] * 3 + [0.0] * 3), np.zeros(6), flags)


def _ref() -> ReferenceSample:
    pose = neutral_pose(PlantParams().mechanical)
    return ReferenceSample(pose, np.zeros(6), np.zeros(6))


@pytest.mark.parametrize("name", sorted(FACTORIES))
def test_every_controller_holds_the_weight_at_rest(name):
    c = make_controller(name)
    meas = _meas()
    meas = Measurement(0.0, _ref().pose, np.zeros(6), meas.q, np.zeros(6), 0)
    state = c.initial_state(meas, _ref())
    cmd, _ = c.step(state, meas, _ref(), 0.02)
    mech = PlantParams().mechanical
    assert cmd.u[2] == pytest.approx(mech.mass_kg * mech.gravity_m_s2, rel=1e-9)
    assert np.all(np.isfinite(cmd.u))


@pytest.mark.parametrize("controller", [DobSmc(), Ismc(), CascadePid()])
def test_integral_frozen_while_drives_saturate(controller):
    state = controller.initial_state(_meas(), _ref())
    _, free = controller.step(state, _meas(0), _ref(), 0.02)
    _, held = controller.step(state, _meas(1), _ref(), 0.02)
    integral = lambda s: s if isinstance(s, np.ndarray) else s.integral  # noqa: E731
    assert np.array_equal(integral(held), integral(state))
    assert not np.array_equal(integral(free), integral(state))


def test_sigma_starts_at_zero_when_initialised():
    log = run_scenario(RunSpec(SCENARIOS["step-roll"], DobSmc()))
    assert np.allclose([log.data[f"sigma{i}"][0] for i in range(1, 7)], 0.0, atol=1e-12)
    log = run_scenario(RunSpec(SCENARIOS["step-roll"], DobSmc(init_sigma_zero=False)))
    assert log.data["sigma4"][0] == pytest.approx(3.2 * math.radians(60), rel=1e-3)  # c1 e0, e0 seen through the AHRS


def test_consistent_form_rejects_time_varying_slip_better_than_printed():
    plant = PlantParams(uncertainty=preset("time-varying-slip"), sensors=SensorParams.ideal())
    errs = {}
    for c in (DobSmc(), DobSmc.printed()):
        errs[c.name] = tracking_errors(simulate(c, SINE, plant, SimConfig(30.0)), t_from_s=10.0)["roll"]
    assert errs["dob-smc"].rmse < 0.3 * errs["dob-smc-printed"].rmse
    assert errs["dob-smc"].emax < 0.3 * errs["dob-smc-printed"].emax


def test_observer_estimates_the_injected_slip():
    log = run_scenario(RunSpec(SCENARIOS["robust-kinematic"], DobSmc()))
    late = log.data["time_s"] > 20
    est = np.degrees(log.data["dk_hat4"][late])
    true = np.degrees(log.data["dk4"][late])
    assert np.mean(true) > 9.5  # 10 deg/s injected (plus the rig's own slip)
    assert abs(np.mean(est) - np.mean(true)) < 0.5


def test_pid_as_torque_diverges_under_fig6_disturbance():
    scen = SCENARIOS["robust-dynamic"]
    acc = tracking_errors(run_scenario(RunSpec(scen, CascadePid())), scen.metric_from_s)["roll"]
    torque = tracking_errors(run_scenario(RunSpec(scen, CascadePid(output="torque", name="pid-torque"))), scen.metric_from_s)["roll"]
    assert acc.emax < 10.0 and torque.emax > 10 * acc.emax


def test_runs_are_deterministic():
    a = run_scenario(RunSpec(SCENARIOS["friction"], DobSmc(), seed=4))
    b = run_scenario(RunSpec(SCENARIOS["friction"], DobSmc(), seed=4))
    for col in ("u4", "roll_deg", "dk_hat4"):
        assert np.array_equal(a.data[col], b.data[col])


@pytest.mark.parametrize("name", ["dob-smc", "dob-smc-printed", "i-smc-encoder", "pid"])
def test_arrays_of_other_layouts_take_the_dispatcher_with_the_same_result(name):
    """Compiled controller steps skip numba's typing only for C-contiguous float64 arrays; strided or
    read-only inputs go through the dispatcher and must give the same bits."""

    def strided(a: np.ndarray) -> np.ndarray:
        out = np.zeros((6, 2))
        out[:, 0] = a
        return out[:, 0]

    def readonly(a: np.ndarray) -> np.ndarray:
        out = a.copy()
        out.setflags(write=False)
        return out

    c = make_controller(name)
    rng = np.random.default_rng(3)
    m, r = _meas(), _ref()
    noise = 1e-3 * rng.standard_normal((4, 6))
    meas = Measurement(0.0, m.pose + noise[0], noise[1], m.q + 0.1 * noise[2], noise[3], 0)
    ref = ReferenceSample(r.pose, 1e-2 * rng.standard_normal(6), 1e-2 * rng.standard_normal(6))
    state = c.initial_state(meas, ref)
    expected, _ = c.step(state, meas, ref, 0.02)
    for f in (strided, readonly):
        other = Measurement(0.0, f(meas.pose), f(meas.rate), f(meas.q), f(meas.qdot), 0)
        cmd, _ = c.step(state, other, ReferenceSample(f(ref.pose), f(ref.rate), f(ref.accel)), 0.02)
        assert cmd.u.tobytes() == expected.u.tobytes()
    big = lambda a: a.astype(">f8")  # noqa: E731  (numba's type fingerprint misses byte order)
    swapped = Measurement(0.0, big(meas.pose), big(meas.rate), big(meas.q), big(meas.qdot), 0)
    try:  # numba's dispatcher refuses big-endian arrays; the compiled entry point would read garbage
        cmd, _ = c.step(state, swapped, ref, 0.02)
    except TypingError:
        return
    assert cmd.u.tobytes() == expected.u.tobytes()


@pytest.mark.parametrize("name", ["dob-smc", "i-smc-encoder", "pid"])
def test_a_controller_that_has_stepped_still_pickles(name):
    c = make_controller(name)
    state = c.initial_state(_meas(), _ref())
    cmd, _ = c.step(state, _meas(), _ref(), 0.02)
    again, _ = pickle.loads(pickle.dumps(c)).step(state, _meas(), _ref(), 0.02)  # as `experiments.parallel_map` sends it
    assert again.u.tobytes() == cmd.u.tobytes()


def test_a_stepped_controller_unpickles_elsewhere_onto_the_modules_kernels():
    """Its compiled kernels travel by module and name, so another process uses its own (cached)
    ones instead of compiling copies of pickled functions."""
    c = make_controller("dob-smc")
    c.step(c.initial_state(_meas(), _ref()), _meas(), _ref(), 0.02)
    code = (
        "import pickle, sys; from smp_flightsim.control import dob_smc; c = pickle.loads(sys.stdin.buffer.read()); "
        "print(c._kernel._dispatch.func is dob_smc.step_kernel)"
    )
    out = subprocess.run([sys.executable, "-c", code], input=pickle.dumps(c), capture_output=True, timeout=300)
    assert out.stdout.decode().strip() == "True", out.stderr.decode()[-2000:]


def test_unknown_controller_and_form():
    with pytest.raises(ValueError, match="choose from"):
        make_controller("lqr")
    with pytest.raises(ValueError, match="form"):
        DobSmc(form="other")  # type: ignore[arg-type]
