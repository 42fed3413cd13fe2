"""The procedure that chooses the default DOB-SMC's gains (paper.tuning)."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import pytest

from smp_flightsim.closedloop.flight import SUITE_FLIGHTS
from smp_flightsim.closedloop.metrics import AxisError, Effort
from smp_flightsim.control.gains import DOB_SMC_TUNED, DobSmcTuning
from smp_flightsim.paper import tuning
from smp_flightsim.paper.experiments import RunScore
from smp_flightsim.paper.regress import SEEDS
from smp_flightsim.paper.scenario import builtin_scenarios

ROOT = Path(__file__).resolve().parents[1]


def test_the_training_set_is_not_the_test_set():
    names = {s.name for s in tuning.training_scenarios()}
    assert len(names) == 8
    assert not names & (set(builtin_scenarios()) | set(SUITE_FLIGHTS))
    assert not set(tuning.TRAINING_SEEDS) & (set(range(10)) | set(SEEDS))  # `paper --seeds 10` and regress


def test_the_shipped_default_is_a_grid_point():
    assert DOB_SMC_TUNED in tuning.grid()


def _score(name: str, rmse: float, emax: float, chatter: float, limit_steps: int = 0) -> RunScore:
    return RunScore(name, "c", {"roll": AxisError(rmse, emax)}, Effort(0, 0, 0, 0), {"roll": None}, {"roll": None}, 10 + limit_steps, limit_steps, chatter)


def test_cost_is_the_documented_sum_and_a_limit_hit_while_judged_rules_a_candidate_out():
    """Limit hits before the judged window (a step's start) count for nothing, one inside it rules out."""
    scen = [dataclasses.replace(tuning.training_scenarios()[0], commanded_axes=("roll",))]
    scores = {scen[0].name: [_score(scen[0].name, 0.1, 0.2, 4.0), _score(scen[0].name, 0.3, 0.5, 8.0), _score(scen[0].name, 0.2, 0.4, 6.0)]}
    expected = math.log(0.2) + math.log(0.4) + math.log(0.5) + math.log(6.0)
    assert tuning.cost(scores, scen) == pytest.approx(expected)
    scores[scen[0].name][1] = _score(scen[0].name, 0.3, 0.5, 8.0, limit_steps=1)
    assert tuning.cost(scores, scen) == math.inf


def test_the_default_beats_table_iii_gains_on_the_training_set():
    table_iii = DobSmcTuning(c1=3.2, c2_scale=1.0, k1_scale=1.0, jerk_density=DOB_SMC_TUNED.jerk_density)
    ranked = tuning.tune([table_iii, DOB_SMC_TUNED], seeds=(100,), jobs=2)
    assert ranked[0][1] == DOB_SMC_TUNED and ranked[0][0] < ranked[1][0] < math.inf


@pytest.mark.parametrize(("args", "message"), [(["--top", "0"], "--top"), (["--seeds", "9"], "--seeds"), (["--jobs", "0"], "--jobs")])
def test_tune_bad_options_are_one_line_exit_2(args, message):
    r = subprocess.run([sys.executable, str(ROOT / "launch.py"), "tune", *args], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 2 and message in r.stderr and len(r.stderr.strip().splitlines()) == 1
