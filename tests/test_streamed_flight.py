"""A flight flown as JSBSim streams it: the pieces give the numbers of the whole, in a forked
process or in this one, and failures on the way reach the caller."""

import json
import os

import numpy as np
import pytest

from aircraft.jsbsim_source import FlightError, YawUnwrap, stream
from aircraft.maneuver import resolve
from aircraft.trajectory import FlightTrajectory
from smp_flightsim import background, flight
from smp_flightsim.control.registry import make_controller
from smp_flightsim.flight import FlightSpec, Preparation, fly, fly_logged, prepare
from smp_flightsim.flight_reference import ReferenceBuilder, reference_from_trajectory
from smp_flightsim.runlog import read_run_log

SHORT = FlightSpec(resolve("dutch-roll").with_overrides(duration_s=12.0))


@pytest.fixture(scope="module")
def whole():
    return prepare(SHORT)


def _same_trajectory(a: FlightTrajectory, b: FlightTrajectory) -> None:
    for name, value in vars(a).items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(value, getattr(b, name)), name


def test_yaw_unwrap_in_pieces_is_numpys_over_the_whole():
    rng = np.random.default_rng(4)
    raw = np.mod(np.cumsum(rng.normal(0.0, 1.3, 2000)), 2 * np.pi) - np.pi  # many wraps, some steps near pi
    raw[[5, 6, 7]] = [3.0, -3.0, 3.0]
    for cuts in ([1000], [1, 2, 3, 500], list(range(7, 2000, 7)), []):
        unwrap = YawUnwrap()
        parts = [unwrap(p) for p in np.split(raw, cuts)]
        assert np.array_equal(np.concatenate(parts), np.unwrap(raw))


def test_jsbsim_pieces_of_any_size_join_into_the_same_flight():
    m = SHORT.maneuver
    one = FlightTrajectory.concatenate(list(stream(m, 10**6)))
    for steps in (1, 37, 120):
        pieces = list(stream(m, steps))
        assert len(pieces) == -(-len(one.time_s) // steps)
        _same_trajectory(FlightTrajectory.concatenate(pieces), one)


def test_the_reference_built_in_pieces_is_the_whole_flights(whole):
    tr, _, _, res, ref = whole
    again, ref_again = reference_from_trajectory(tr, SHORT.washout, SHORT.maneuver.duration_s)
    assert np.array_equal(again.pose, res.pose) and np.array_equal(ref_again.accel, ref.accel)
    for steps in (1, 5, 50, 333):
        builder = ReferenceBuilder(SHORT.washout, SHORT.maneuver.duration_s)
        cuts = range(0, len(tr.time_s), steps)
        pieces = [builder.add(tr.rows(slice(k, k + steps)), last=k + steps >= len(tr.time_s)) for k in cuts]
        assert [p.start for p in pieces] == list(np.cumsum([0] + [len(p.time_s) for p in pieces[:-1]]))
        for name in ("time_s", "pose", "rate", "accel"):
            assert np.array_equal(np.concatenate([getattr(p, name) for p in pieces]), getattr(ref, name)), (steps, name)
        assert np.array_equal(pieces[-1].washout_state.filter_state, res.final_state.filter_state)


@pytest.mark.parametrize("fork", [True, False])
def test_a_streamed_flight_is_the_prepared_flight(whole, fork, tmp_path):
    before = fly(SHORT, make_controller("dob-smc"), prepared=whole)
    with Preparation(SHORT, fork=fork) as source:
        assert source.forked is fork
        run, summary = fly_logged(SHORT, make_controller("dob-smc"), tmp_path / "run.csv", prepared=source)
    _same_trajectory(run.trajectory, whole[0])
    assert run.mode == whole[1]
    for name, column in before.log.data.items():
        assert np.array_equal(column, run.log.data[name], equal_nan=True), name
    back = read_run_log(tmp_path / "run.csv")
    assert back.meta["status"] == "complete" and back.meta["mode"]["period_s"] == pytest.approx(whole[1].period_s)
    assert np.array_equal(back.data["roll_deg"], before.log.data["roll_deg"])


def test_a_flight_that_fails_on_the_way_leaves_an_aborted_log(monkeypatch, tmp_path):
    real = flight.fly_jsbsim

    def diverging(m, steps):
        for k, piece in enumerate(real(m, steps)):
            if k == 3:
                raise FlightError("the flight diverged (NaN or infinity) at t = 3.50 s")
            yield piece

    monkeypatch.setattr(flight, "fly_jsbsim", diverging)  # the forked process inherits it
    with Preparation(SHORT, fork=True) as source, pytest.raises(FlightError, match="diverged"):
        fly_logged(SHORT, make_controller("pid"), tmp_path / "run.csv", prepared=source)
    side = json.loads((tmp_path / "run.json").read_text())
    assert side["status"] == "aborted" and "diverged" in side["reason"]
    assert 0 < side["rows"] <= 3 * 50


def test_a_bad_trim_is_raised_before_anything_is_written(tmp_path):
    spec = FlightSpec(resolve("phugoid").with_overrides(airspeed_kcas=30.0, duration_s=5.0))
    with Preparation(spec, fork=True) as source, pytest.raises(FlightError, match="does not trim"):
        fly_logged(spec, make_controller("pid"), tmp_path / "run.csv", prepared=source)
    assert not list(tmp_path.iterdir())


def _count(n: int):
    for k in range(n):
        yield k
    raise KeyError("after the last item")


def test_ahead_yields_in_order_then_raises_the_producers_error():
    for fork in (True, False):
        got = []
        with background.ahead(lambda: _count(500), fork) as items, pytest.raises(KeyError, match="after the last"):
            for k in items:
                got.append(k)
        assert got == list(range(500))


def _forever(pid_file):
    pid_file.write_text(str(os.getpid()))
    k = 0
    while True:
        yield k
        k += 1


def test_leaving_early_stops_the_process(tmp_path):
    pid_file = tmp_path / "pid"
    with background.ahead(lambda: _forever(pid_file), True) as items:
        assert next(items) == 0
    pid = int(pid_file.read_text())
    assert pid != os.getpid()
    with pytest.raises(ProcessLookupError):  # stopped and reaped
        os.kill(pid, 0)
