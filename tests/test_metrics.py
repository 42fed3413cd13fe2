"""Metrics on synthetic logs with known answers."""

import math

import numpy as np
import pytest

from smp_flightsim.closedloop.metrics import convergence_time, finite_time_bound, lag_s, reaching_time, tracking_errors
from smp_flightsim.runlog import RunLog
from smp_flightsim.runlog.columns import V1_COLUMNS
from smp_flightsim.runlog.rows import upgrade_v1


def synthetic(t: np.ndarray, ref_roll: np.ndarray, roll: np.ndarray, sigma=None) -> RunLog:
    """A log whose attitudes are rolls (given in degrees, as a version-1 log holds them), with the
    quaternion and error columns derived as the reader derives them."""
    data = {c: np.zeros_like(t) for c in V1_COLUMNS}
    data["time_s"] = t
    data["ref_roll_deg"] = ref_roll
    data["roll_deg"] = roll
    if sigma is not None:
        data["sigma4"] = sigma
    return RunLog(None, {}, upgrade_v1(data))  # type: ignore[arg-type]


def test_rmse_emax_and_window():
    t = np.arange(0, 10, 0.02)
    log = synthetic(t, np.ones_like(t), np.where(t < 5, 0.0, 0.9))
    e = tracking_errors(log, t_from_s=5.0)["roll"]
    assert e.rmse == pytest.approx(0.1) and e.emax == pytest.approx(0.1)
    assert tracking_errors(log, t_from_s=5.0)["attitude"].emax == pytest.approx(0.1)
    assert tracking_errors(log)["roll"].emax == pytest.approx(1.0)


def test_lag_of_a_delayed_sine():
    t = np.arange(0, 60, 0.02)
    log = synthetic(t, np.sin(0.5 * t), np.sin(0.5 * (t - 0.13)))
    assert lag_s(log, "roll") == pytest.approx(0.13, abs=0.005)
    assert lag_s(synthetic(t, np.ones_like(t), np.ones_like(t)), "roll") is None


def test_convergence_time():
    t = np.arange(0, 10, 0.02)
    log = synthetic(t, np.zeros_like(t), np.exp(-t))
    assert convergence_time(log, "roll", 0.05) == pytest.approx(-math.log(0.05), abs=0.021)


def test_finite_time_bound_matches_eqs_11_12():
    sigma0 = np.array([3.35, 0.0, 0.0])
    m, k1, p = 77.4, 4.0, 27 / 29
    v1 = 0.5 * m * 3.35**2
    alpha = k1 * (2 / m) ** ((p + 1) / 2)
    assert finite_time_bound(sigma0, m, k1, p) == pytest.approx(2 * v1 ** ((1 - p) / 2) / ((1 - p) * alpha))


def test_reaching_time():
    t = np.arange(0, 10, 0.02)
    log = synthetic(t, t * 0, t * 0, sigma=np.maximum(1.0 - t / 4, 0.0))
    assert reaching_time(log, ("sigma4",)) == pytest.approx(3.82, abs=0.03)
