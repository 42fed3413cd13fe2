"""The perceptual mode on a stream (`cueing.receding`, `live.planner`): a receding horizon on
simulated time (deterministic), its bounds, its fallbacks when a plan is late or fails, and the
worker process that solves the plans live."""

from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest

from cueing.chain import Cueing
from cueing.perception import perceived_rotation, perceived_specific_force
from cueing.perceptual import RATE_THRESHOLD_RAD_S, PerceptualParams, Plan, Vestibular
from cueing.receding import InlinePlanner, PlanRequest
from cueing.tilt import TiltParams, felt_one_to_one
from cueing.washout import CueSample, CueSeries, WashoutParams
from smp_flightsim.closedloop.platform import platform_chain, smp_platform
from smp_flightsim.control.registry import make_controller
from smp_flightsim.live.cueing import LiveCueing
from smp_flightsim.live.netfdm import encode
from smp_flightsim.live.planner import WorkerPlanner
from smp_flightsim.live.run import run_live
from smp_flightsim.live.sender import sine_roll_samples
from smp_flightsim.live.telemetry import ScriptedTelemetry
from smp_flightsim.model.plant import PlantParams
from smp_flightsim.model.uncertainty import preset
from smp_flightsim.realtime.clock import SteppedClock
from tests.test_cueing_modes import DT, G, _felt, _turn


class _Late:
    """Each plan delivered `delay` polls after it was asked (or never, with `fail`: a failed plan)."""

    def __init__(self, params: PerceptualParams, delay: int = 0, fail_after_s: float = math.inf) -> None:
        self.inline, self.delay, self.fail_after_s = InlinePlanner(params), delay, fail_after_s
        self._queue: list[tuple[int, Plan]] = []

    def submit(self, request: PlanRequest) -> None:
        if request.start_s >= self.fail_after_s:
            self._queue.append((self.delay, Plan.failure(request.start_s, "NumericalError")))
            return
        self.inline.submit(request)
        plan = self.inline.poll()
        assert plan is not None
        self._queue.append((self.delay, plan))

    def poll(self) -> Plan | None:
        self._queue = [(n - 1, p) for n, p in self._queue]
        if self._queue and self._queue[0][0] < 0:
            return self._queue.pop(0)[1]
        return None

    def close(self) -> None:
        pass


def _stream(series: CueSeries, planner: object, params: PerceptualParams = PerceptualParams()) -> dict[str, object]:
    """The chain's `step` on each sample, the plans asked of `planner` (as `LiveCueing` does)."""
    chain = platform_chain(WashoutParams(), DT, cueing=Cueing("perceptual", perceptual=params))
    first = CueSample(series.body_to_ned[0], series.specific_force_body_m_s2[0], G, series.body_rates_rad_s[0], series.body_accel_rad_s2[0])
    state = chain.initial_state(first)
    pose, rate, accel, tilt, notes = [], [], [], [], []
    for k in range(len(series)):
        s = CueSample(series.body_to_ned[k], series.specific_force_body_m_s2[k], G, series.body_rates_rad_s[k], series.body_accel_rad_s2[k])
        out, state = chain.step(state, s, plan=planner.poll())  # type: ignore[attr-defined]
        if out.request is not None:
            planner.submit(out.request)  # type: ignore[attr-defined]
        if out.note is not None:
            notes.append((k * DT, out.note))
        pose.append(out.pose)
        rate.append(out.rate)
        accel.append(out.accel)
        tilt.append(state.receding.steer)
    p, w, a = np.array(pose), np.array(rate), np.array(accel)
    f_p = felt_one_to_one(p[:, 3:7], a[:, 0:3], series.gravity_m_s2)
    return {"pose": p, "w_p": w[:, 3:6], "f_p": f_p, "notes": notes, "tilt_rate": np.array([t.rate for t in tilt]),
            "tilt_angle": np.array([2 * math.atan2(np.linalg.norm(t.quat[1:4]), abs(t.quat[0])) for t in tilt])}  # fmt: skip


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(x**2)))


@pytest.fixture(scope="module")
def turn() -> CueSeries:
    return _turn()


@pytest.fixture(scope="module")
def streamed(turn: CueSeries) -> dict[str, object]:
    return _stream(turn, InlinePlanner(PerceptualParams()))


def test_the_receding_horizon_halves_the_perceived_sway_within_the_canal_thresholds(turn: CueSeries, streamed: dict[str, object]) -> None:
    """Live, on the predicted (held) signals: at least half of one-to-one's perceived sway error
    taken away, no rotation felt that the aircraft's pilot does not feel, the tilt within the tilt
    rule's rate and acceleration bounds, no note (every plan on time), and settled in the turn."""
    one = _felt("one-to-one", turn)
    pf = perceived_specific_force(streamed["f_p"], DT) - perceived_specific_force(one["f_a"], DT)  # type: ignore[arg-type]
    pw = perceived_rotation(streamed["w_p"], DT) - perceived_rotation(one["w_a"], DT)  # type: ignore[arg-type]
    assert _rms(pf[:, 1]) <= 0.5 * _rms(one["pf"][:, 1])
    assert np.all(np.max(np.abs(pw), axis=0) < np.asarray(RATE_THRESHOLD_RAD_S))
    bounds = TiltParams()
    w_d = streamed["tilt_rate"]
    assert np.linalg.norm(w_d, axis=1).max() <= bounds.rate_rad_s * (1 + 1e-9)  # type: ignore[arg-type]
    assert np.linalg.norm(np.diff(w_d, axis=0), axis=1).max() / DT <= bounds.accel_rad_s2 * (1 + 1e-9)  # type: ignore[arg-type]
    assert streamed["notes"] == []
    assert np.max(np.abs(pf[int(30 / DT) :, 1])) < 0.17  # settled: the sway felt in the held turn below the otoliths' threshold


def test_the_stream_replays_bit_for_bit(turn: CueSeries, streamed: dict[str, object]) -> None:
    again = _stream(turn, InlinePlanner(PerceptualParams()))
    assert np.array_equal(again["pose"], streamed["pose"])  # type: ignore[arg-type]


def test_a_late_plan_follows_the_previous_one_and_failed_plans_steer_back_to_one_to_one(turn: CueSeries,
                                                                                         streamed: dict[str, object]) -> None:  # fmt: skip
    """Plans a whole replan period late: said once per plan, the previous plan followed meanwhile
    (the tilt still reaches the bank). Plans that fail from 20 s on: said, then the plans run out
    and the cockpit steers back to no tilt within the tilt rule's bounds."""
    params = PerceptualParams()
    late = _stream(turn, _Late(params, delay=round(params.replan_s / DT) + 5))
    assert any("late: following the previous plan" in n for _, n in late["notes"])  # type: ignore[attr-defined]
    assert math.degrees(late["tilt_angle"][-1]) > 25.0  # type: ignore[index]
    failed = _stream(turn, _Late(params, fail_after_s=20.0))
    said = [n for _, n in failed["notes"]]  # type: ignore[attr-defined]
    assert any("the solver failed (NumericalError)" in n for n in said)
    assert sum("plans ran out" in n for n in said) == 1
    angle = failed["tilt_angle"]
    assert math.degrees(angle[int(19.9 / DT)]) > 25.0  # type: ignore[index]
    assert math.degrees(angle[-1]) < 0.1  # type: ignore[index]
    bounds = TiltParams()
    assert np.linalg.norm(failed["tilt_rate"], axis=1).max() <= bounds.rate_rad_s * (1 + 1e-9)  # type: ignore[arg-type]


def _answer(worker: WorkerPlanner) -> Plan | None:
    """The worker's answer to the request submitted last, polled until it comes (at most 120 s: a
    liveness bound that holds under load)."""
    deadline = time.monotonic() + 120.0
    got = worker.poll()
    while got is None and time.monotonic() < deadline:
        time.sleep(0.01)
        got = worker.poll()
    return got


def test_the_worker_solves_what_the_inline_planner_solves_and_a_dead_worker_is_a_failed_plan() -> None:
    """Liveness (a bound that holds under load, not a speed claim): the worker's plan is the inline
    planner's, bit for bit; killed, it answers the request with a failed plan, once."""
    params = PerceptualParams()
    tilt = math.radians(20.0)
    felt, force = np.array([0.0, G * math.sin(tilt), G * math.cos(tilt)]), np.array([0.0, 0.0, G])
    request = PlanRequest(0.5, np.array([1.0, 0.0, 0.0, 0.0]), felt, force, np.array([0.0, 0.0, 0.05]), None,
                          Vestibular.settled(params, felt - force), (felt - force, np.zeros(3)))  # fmt: skip
    inline = InlinePlanner(params)
    inline.submit(request)
    expected = inline.poll()
    assert expected is not None and expected.solved
    worker = WorkerPlanner(params)
    try:
        worker.submit(request)
        got = _answer(worker)
        assert got is not None
        assert np.array_equal(got.knots.as_quat(), expected.knots.as_quat())
        for pid in list(worker._pool._processes):  # noqa: SLF001 - the worker, killed as the OS would
            os.kill(pid, signal.SIGKILL)
        worker.submit(request)
        got = _answer(worker)
        assert got is not None and not got.solved and "died" in got.status
        worker.submit(request)
        assert worker.poll() is not None and worker.poll() is None  # one failure per request
    finally:
        worker.close()


def test_live_flies_the_perceptual_mode_on_simulated_time() -> None:
    """`live --cueing perceptual` on simulated time (the inline planner): a rolling aircraft flown,
    parked at the end, no limit acted, no note, and it stays near one to one (its specific force is
    gravity's, which one to one already presents): the tilt below 0.5 deg, g sin 0.5 deg = 0.09
    m/s^2, half the otoliths' threshold (measured 0.15 deg: the washout's own sway on the roll)."""
    clock = SteppedClock(20_000_000)
    stream = [(round((t + 0.1) * 1e9), encode(s), ("127.0.0.1", 1)) for t, s in sine_roll_samples(10.0, 60.0, 10.0, 0.3)]
    cueing = LiveCueing(0.02, WashoutParams(), smp_platform(), cueing=Cueing("perceptual"))
    res = run_live(make_controller("dob-smc"), ScriptedTelemetry(stream, clock.now_ns), cueing, PlantParams(uncertainty=preset("rig")), clock,
                   should_stop=lambda t: "the test's end" if t >= 8.0 else None)  # fmt: skip
    assert cueing.finished and cueing.notes == []
    assert int(np.bitwise_or.reduce(res.log.data["limit_flags"].astype(int))) == 0
    assert np.nanmax(res.log.data["cue_tilt_deg"]) < 0.5
    assert res.log.rows > 400


def test_live_perceptual_tilts_in_a_turn_and_still_parks_level_when_telemetry_stops() -> None:
    """The c172x turn streamed (JSBSim) with 4 s of silence from 20 s and none after 40 s: the
    cockpit tilted while live; on each loss it holds and unwinds the tilt (a turn about the felt
    force would be kept by any plan: nothing felt changes); it resumes planning after the first (no
    note, the tilt back) and after the second parks level, so the run's park request ends it."""
    from aircraft.maneuver import resolve
    from smp_flightsim.closedloop.flight import FlightSpec, prepare
    from smp_flightsim.live.sender import netfdm_samples

    tr = prepare(FlightSpec(resolve("turn"))).trajectory
    stream = [(round((t + 0.1) * 1e9), encode(s), ("127.0.0.1", 1)) for t, s in netfdm_samples(tr, 60.0) if t < 20.0 or 24.0 <= t < 40.0]
    clock = SteppedClock(20_000_000)
    cueing = LiveCueing(0.02, WashoutParams(), smp_platform(), cueing=Cueing("perceptual"))
    res = run_live(make_controller("dob-smc"), ScriptedTelemetry(stream, clock.now_ns), cueing, PlantParams(uncertainty=preset("rig")), clock,
                   should_stop=lambda t: "the test's end" if t >= 50.0 else None,
                   stop_now=lambda: "never parked" if clock.now_ns() > 80e9 else None)  # fmt: skip
    assert cueing.finished and cueing.notes == []
    modes = [e.mode.name for e in cueing.events]
    assert modes == ["RESUMING", "LIVE", "HOLD", "PARKING", "RESUMING", "LIVE", "HOLD", "PARKING", "PARKED"], modes  # resumed while parking
    t, tilt = res.log.data["time_s"], res.log.data["cue_tilt_deg"]
    assert np.nanmax(tilt[t < 20.5]) > 10.0 and np.nanmax(tilt[(t > 30.0) & (t < 40.5)]) > 10.0
    assert int(np.bitwise_or.reduce(res.log.data["limit_flags"].astype(int))) == 0
    last = res.log.array(["ref_qw", "ref_qx", "ref_qy", "ref_qz"])[-1]
    assert 2 * math.degrees(math.acos(min(1.0, abs(last[0])))) < 0.5  # level, facing the base's X
