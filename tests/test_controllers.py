"""DOB-SMC, I-SMC and cascade PID on SO(3) and in the paper's Euler forms: interface, forms,
wind-up, determinism, the short way round."""

import math
import pickle
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smp_flightsim.closedloop.loop import SimConfig, simulate
from smp_flightsim.closedloop.metrics import tracking_errors
from smp_flightsim.closedloop.reference import Hold, Sinusoid
from smp_flightsim.control.dob_smc import DobSmc, DobSmcEuler, DobSmcLevant
from smp_flightsim.control.estimator import STATE_SIZE as EST_SIZE
from smp_flightsim.control.interface import Measurement, ReferenceSample
from smp_flightsim.control.ismc import Ismc, IsmcEuler
from smp_flightsim.control.observer import ObserverParams
from smp_flightsim.control.pid import CascadePid, CascadePidEuler
from smp_flightsim.control.registry import FACTORIES, make_controller
from smp_flightsim.model.plant import InitialState, PlantParams, neutral_pose
from smp_flightsim.model.sensors import SensorParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.paper.experiments import RunSpec, run_scenario
from smp_flightsim.paper.scenario import builtin_scenarios

SCENARIOS = builtin_scenarios()
SINE = Sinusoid(amplitude=(0, 0, 0, math.radians(30), 0, 0), frequency_hz=0.05)


def _meas(flags: int = 0) -> Measurement:
    pose = neutral_pose(PlantParams().mechanical)
    pose[3:7] = Rotation.from_euler("x", 0.1).as_quat(scalar_first=True)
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


@pytest.mark.parametrize(
    ("controller", "integral"),
    [(DobSmc(), slice(EST_SIZE, EST_SIZE + 6)), (DobSmcLevant(), slice(25, 31)), (Ismc(), slice(0, 6)), (CascadePid(), slice(0, 6)), (DobSmcEuler(), slice(30, 36)), (IsmcEuler(), slice(6, 12)),
     (CascadePidEuler(), slice(6, 12))],  # fmt: skip
)
def test_integral_frozen_while_drives_saturate(controller, integral):
    state = controller.initial_state(_meas(), _ref())
    _, free = controller.step(state, _meas(0), _ref(), 0.02)
    _, held = controller.step(state, _meas(1), _ref(), 0.02)
    assert np.array_equal(held.values[integral], state.values[integral])
    assert not np.array_equal(free.values[integral], state.values[integral])


def test_sigma_starts_at_zero_when_initialised():
    log = run_scenario(RunSpec(SCENARIOS["step-roll"], DobSmc()))
    # the integral starts for the estimate the first step makes of the first sample
    assert np.allclose([log.data[f"sigma{i}"][0] for i in range(1, 7)], 0.0, atol=1e-6)
    log = run_scenario(RunSpec(SCENARIOS["step-roll"], DobSmc(init_sigma_zero=False)))
    assert log.data["sigma4"][0] == pytest.approx(DobSmc().gains.c1 * math.radians(60), rel=1e-3)  # c1 e0, e0 seen through the AHRS


def test_consistent_forms_reject_time_varying_slip_better_than_printed():
    plant = PlantParams(uncertainty=preset("time-varying-slip"), sensors=SensorParams.ideal())
    errs = {}
    for c in (DobSmc(), DobSmcEuler(), DobSmcEuler.printed()):
        errs[c.name] = tracking_errors(simulate(c, SINE, plant, SimConfig(30.0)), t_from_s=10.0)["roll"]
    for name in ("dob-smc", "dob-smc-euler"):
        assert errs[name].rmse < 0.3 * errs["dob-smc-printed"].rmse
        assert errs[name].emax < 0.3 * errs["dob-smc-printed"].emax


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


@pytest.mark.parametrize("name", ["dob-smc", "dob-smc-printed", "i-smc-encoder", "pid", "pid-euler"])
def test_arrays_of_other_layouts_give_the_same_command(name):
    """The compiled step takes C-contiguous native float64; strided, read-only and big-endian
    inputs are converted at its edge and give the same bits."""

    def strided(a: np.ndarray) -> np.ndarray:
        out = np.zeros((len(a), 2))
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
    pose = m.pose.copy()
    pose[0:3] += noise[0, 0:3]
    meas = Measurement(0.0, pose, noise[1], m.q + 0.1 * noise[2], noise[3], 0)
    ref = ReferenceSample(r.pose, 1e-2 * rng.standard_normal(6), 1e-2 * rng.standard_normal(6))
    state = c.initial_state(meas, ref)
    expected, _ = c.step(state, meas, ref, 0.02)
    for f in (strided, readonly, lambda a: a.astype(">f8")):
        other = Measurement(0.0, f(meas.pose), f(meas.rate), f(meas.q), f(meas.qdot), 0)
        cmd, _ = c.step(state, other, ReferenceSample(f(ref.pose), f(ref.rate), f(ref.accel)), 0.02)
        assert cmd.u.tobytes() == expected.u.tobytes()


@pytest.mark.parametrize("name", ["dob-smc", "i-smc-encoder", "pid", "dob-smc-printed"])
def test_a_controller_that_has_stepped_still_pickles(name):
    c = make_controller(name)
    state = c.initial_state(_meas(), _ref())
    cmd, _ = c.step(state, _meas(), _ref(), 0.02)
    again, _ = pickle.loads(pickle.dumps(c)).step(state, _meas(), _ref(), 0.02)  # as `experiments.parallel_map` sends it
    assert again.u.tobytes() == cmd.u.tobytes()


@dataclass(frozen=True)
class SteadyRoll:
    """Roll at a constant rate about the body x axis, without end (a reference Euler angles cannot wrap)."""

    rate_rad_s: float

    def offsets(self, t_s: np.ndarray):  # type: ignore[no-untyped-def]
        n = len(t_s)
        quat = Rotation.from_rotvec(np.outer(self.rate_rad_s * t_s, [1.0, 0.0, 0.0])).as_quat(scalar_first=True)
        rate = np.zeros((n, 6))
        rate[:, 3] = self.rate_rad_s
        return np.hstack([np.zeros((n, 3)), quat]), rate, np.zeros((n, 6))


@pytest.mark.parametrize("name", ["dob-smc", "i-smc", "pid", "computed-torque-pd"])
def test_so3_controllers_roll_on_without_limit(name):
    """Three whole turns at 20 deg/s: the attitude error stays small all the way round."""
    log = simulate(make_controller(name), SteadyRoll(math.radians(20.0)), PlantParams(uncertainty=preset("rig")), SimConfig(54.0),
                   InitialState(rate=(0.0, 0.0, 0.0, math.radians(20.0), 0.0, 0.0)))  # fmt: skip
    e = tracking_errors(log, t_from_s=2.0)["attitude"]
    assert e.emax < (40.0 if name == "pid" else 1.0)  # the PID of Eq. (14) lags a ramp by design (about 1.3 s)
    assert np.ptp(np.unwrap(np.radians(log.data["roll_deg"]))) > math.radians(1000)


@pytest.mark.parametrize(("target_deg", "turn_deg"), [(170.0, 170.0), (-170.0, -170.0), (190.0, -170.0), (350.0, -10.0)])
def test_the_short_way_round(target_deg, turn_deg):
    """A roll step goes the short way: to 170 deg positively, to 190 deg (= -170) negatively, and to
    350 deg (= -10) by 10 deg, not 350: no unwinding."""
    log = simulate(DobSmc(), Hold((0, 0, 0, math.radians(target_deg), 0, 0)), PlantParams(uncertainty=preset("rig")), SimConfig(8.0))
    roll = np.degrees(np.unwrap(np.radians(log.data["roll_deg"])))
    assert roll[-1] == pytest.approx(turn_deg, abs=6.0)  # most of the way there (a 170 deg step saturates the wheels for 5 s)
    assert np.all(roll * np.sign(turn_deg) > -1.0)  # never the other way


def test_unknown_controller_and_form():
    with pytest.raises(ValueError, match="choose from"):
        make_controller("lqr")
    with pytest.raises(ValueError, match="form"):
        DobSmcEuler(form="other")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="printed observer is the Euler form's"):
        DobSmcLevant(observer=ObserverParams.printed())


@pytest.mark.parametrize("name", ["dob-smc", "dob-smc-euler", "dob-smc-printed"])
def test_every_form_reports_the_slip_estimate_as_body_rates(name):
    """Held at 40 deg roll and 30 deg pitch under Fig. 6a's 10 deg/s about each body axis, the
    logged estimate dk_hat matches the true body-rate slip dk in every form (the Euler forms'
    estimate, an Euler rate, is turned by E)."""
    hold = Hold((0, 0, 0, math.radians(40), math.radians(30), 0))
    log = simulate(make_controller(name), hold, PlantParams(uncertainty=preset("fig6-kinematic"), sensors=SensorParams.ideal()), SimConfig(25.0),
                   InitialState.from_euler((*neutral_pose(PlantParams().mechanical)[0:3], math.radians(40), math.radians(30), 0.0)))  # fmt: skip
    late = log.data["time_s"] > 20
    for i in (4, 5, 6):
        assert np.degrees(np.mean(log.data[f"dk{i}"][late])) == pytest.approx(10.0, abs=0.05)
        assert np.degrees(np.mean(log.data[f"dk_hat{i}"][late])) == pytest.approx(10.0, abs=1.0)
