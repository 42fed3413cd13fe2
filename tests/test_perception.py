"""The vestibular models (cueing.perception): their transfer functions as published, and what a
pilot feels in the classic cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cueing.perception import CanalParams, OtolithParams, perceived_rotation, perceived_specific_force, response

DT = 0.01


def _steady_sine_response(run, axis: int, omega: float) -> complex:
    """The complex gain of run (n, 3) -> (n, 3) on `axis` for a unit sine at omega, from the Fourier
    coefficients over whole periods after ten adaptation times."""
    period = 2 * math.pi / omega
    t = np.arange(0.0, 400.0 + 10 * period, DT)
    u = np.zeros((len(t), 3))
    u[:, axis] = np.sin(omega * t)
    y = run(u)[:, axis]
    n_per = int(round(period / DT))
    keep = slice(len(t) - 5 * n_per, len(t))
    ref = np.exp(-1j * omega * t[keep])
    return complex(2 * np.mean(y[keep] * ref) / (2 * np.mean(u[keep, axis] * ref)))


@pytest.mark.parametrize("omega", [0.05, 0.3, 1.0, 5.0])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_canals_follow_their_transfer_function(axis, omega):
    measured = _steady_sine_response(lambda u: perceived_rotation(u, DT), axis, omega)
    expected = complex(response(*CanalParams().transfer(axis), np.array([omega]))[0]) * np.exp(-0.5j * omega * DT)  # the hold's half step
    assert abs(measured) == pytest.approx(abs(expected), rel=0.01)
    assert math.degrees(abs(np.angle(measured / expected))) < 1.0


@pytest.mark.parametrize("omega", [0.05, 0.3, 1.0, 5.0])
def test_otoliths_follow_their_transfer_function(omega):
    measured = _steady_sine_response(lambda u: perceived_specific_force(u, DT), 0, omega)
    expected = complex(response(*OtolithParams().transfer(), np.array([omega]))[0]) * np.exp(-0.5j * omega * DT)
    assert abs(measured) == pytest.approx(abs(expected), rel=0.01)
    assert math.degrees(abs(np.angle(measured / expected))) < 1.0


def test_the_transfer_functions_are_the_published_ones():
    num, den = CanalParams().transfer(2)  # yaw: T_L = 10.2 s
    w = np.array([0.01, 0.5, 3.0])
    s = 1j * w
    np.testing.assert_allclose(response(num, den, w), 10.2 * 30 * s**2 / ((1 + 10.2 * s) * (1 + 0.1 * s) * (1 + 30 * s)), rtol=1e-12)
    num, den = OtolithParams().transfer()
    young_meiry = 1.5 * (s + 0.076) / ((s + 0.19) * (s + 1.5))  # Young & Meiry (1968) with rounded constants
    np.testing.assert_allclose(response(num, den, w), young_meiry, rtol=0.02)


def test_a_steady_rotation_fades_and_stopping_it_feels_like_turning_the_other_way():
    t = np.arange(0.0, 90.0, DT)
    w = np.zeros((len(t), 3))
    w[t < 60.0, 2] = 1.0  # a 60 s turn at 1 rad/s in yaw, then stop
    felt = perceived_rotation(w, DT)[:, 2]
    assert felt[int(1.0 / DT)] > 0.8  # felt at once
    assert abs(felt[int(40.0 / DT)]) < 0.15  # after four long time constants hardly at all (the adaptation even undershoots)
    after = felt[int(61.0 / DT)]
    assert after < -0.5 and abs(after) > 3 * abs(felt[int(59.0 / DT)])  # the post-rotation illusion: turning the other way
    assert np.all(np.abs(perceived_rotation(np.zeros((100, 3)), DT)) == 0.0)


def test_sustained_specific_force_is_felt_at_the_otolith_gain_and_onsets_overshoot():
    t = np.arange(0.0, 60.0, DT)
    f = np.tile([0.0, 0.0, 9.81], (len(t), 1))
    f[t >= 10.0, 0] = 1.0  # a step of surge after sitting still in 1 g
    felt = perceived_specific_force(f, DT)
    np.testing.assert_allclose(felt[:, 2], 0.4 * 9.81, rtol=1e-9)  # sitting in 1 g from the start
    surge = felt[:, 0]
    assert np.all(surge[t < 10.0] == 0.0)
    assert surge.max() > 0.5 and surge[-1] == pytest.approx(0.4, rel=0.02)  # the lead makes the onset stronger than the steady cue


def _step_response(num: list[float], den: list[float], t: np.ndarray) -> np.ndarray:
    """The unit-step response of num(s) / den(s) written out by residues (simple poles): the
    inverse Laplace transform of num / (s den) is sum over its poles p of num(p) / (s den)'(p) e^(p t)."""
    sden = np.polymul(den, [1.0, 0.0])
    poles = np.roots(sden)
    return np.real(sum(np.polyval(num, p) / np.polyval(np.polyder(sden), p) * np.exp(p * t) for p in poles))


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_canals_step_response_is_the_analytic_one(axis):
    """A step of angular velocity is held exactly by the zero-order hold: the discrete model gives
    the continuous response at every sample, felt at once and washed out over T_L."""
    t = np.arange(0.0, 120.0, DT)
    w = np.zeros((len(t), 3))
    w[:, axis] = 1.0
    p = CanalParams()
    tl, ts, ta = p.t_long_s[axis], p.t_short_s, p.t_adapt_s
    exact = _step_response([tl * ta, 0.0, 0.0], list(np.polymul(np.polymul([tl, 1.0], [ts, 1.0]), [ta, 1.0])), t)
    np.testing.assert_allclose(perceived_rotation(w, DT)[:, axis], exact, rtol=0, atol=5e-8)  # round-off: poles within 1e-3 of z = 1
    assert exact[int(1.0 / DT)] > 0.8 and exact[int(3 * tl / DT)] < 0.1


def test_the_otoliths_step_response_is_the_analytic_one():
    """From rest (zero specific force), a unit step: the lead overshoots, then the gain K remains."""
    t = np.arange(0.0, 60.0, DT)
    f = np.zeros((len(t), 3))
    f[:, 1] = 1.0
    p = OtolithParams()
    exact = _step_response([p.gain * p.tau_lead_s, p.gain], list(np.polymul([p.tau_long_s, 1.0], [p.tau_short_s, 1.0])), t)
    felt = perceived_specific_force(np.vstack([np.zeros((1, 3)), f]), DT)[1:, 1]  # sat still first: the step comes at t = 0
    np.testing.assert_allclose(felt, exact, rtol=0, atol=1e-8)
    assert exact.max() > 1.5 * p.gain and exact[-1] == pytest.approx(p.gain, rel=1e-3)


@pytest.mark.parametrize("bad", [np.zeros((5, 2)), np.full((5, 3), np.nan), np.zeros(3)])
def test_bad_input_is_a_clear_error(bad):
    with pytest.raises(ValueError, match=r"shaped \(n, 3\)"):
        perceived_rotation(bad, DT)
    with pytest.raises(ValueError, match="positive step"):
        perceived_specific_force(np.zeros((5, 3)), 0.0)
    with pytest.raises(ValueError, match="positive"):
        CanalParams(t_long_s=(6.1, -1.0, 10.2))
