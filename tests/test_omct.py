"""The objective motion cueing test (`smp_flightsim.fidelity.omct`, `launch.py omct`).

Tolerances of the measured responses (dob-smc, rig preset, seed 0; deterministic) at the rule's
amplitudes, each widened by three of the point's own noise estimates (`Response.noise`: what the
platform's noise leaves in the coefficient), so that the noise does not make a point fail:

rotation (roll, pitch, yaw) against 1:1, and pitch->surge, roll->sway against the aircraft's own:
    w <= 4 rad/s: gain within +/-1.5 %, phase within +/-1.5 deg (measured: within 0.4 %, 0.02 deg)
    15.85 rad/s:  gain 1.04..1.12, phase -7..-2 deg (measured 1.069..1.084, -4.1..-4.8 deg: the
                  controller peaks, and more so the larger the amplitude: see below)
translation (surge, sway, heave) against the washout's design H(s) = 0.6 s^3 / ((s + 2.5)^2 (s + 0.25)),
continuous, whose position and velocity outputs lag it by half a control step (w dt / 2, dt = 20 ms):
    0.1 rad/s:    gain within +/-15 %, phase within +/-5 deg (measured: heave -0.4 %, -0.1 deg;
                  surge and sway untested, below)
    1, 3.98 rad/s: gain within +/-3 %, phase -w dt / 2 +/- 1.5 deg (measured: within 0.8 %,
                  -0.4..-0.9 and -2.5..-2.6 deg against -0.57 and -2.28)
    15.85 rad/s:  gain 0.88..1.01, phase -5..0 deg (measured 0.957..0.971, -3.9..-4.7 deg: the
                  half step, -9.1 deg, is not there; it fails)
A point is checked only where three noise estimates are at most the band's half-width in gain and
in phase; elsewhere the noise, not the band, would decide, and the point is untested (not passed).
Checked: every point but surge and sway at 0.1 rad/s (three noise estimates are 5.5 and 5.7 deg of
phase), 30 of 32.
The same checks fail for a washout scale of 0.5 or 0.7 in the design, for the measured responses
delayed by one control step, and for the translations delayed by half a step (`test_the_checks_can_fail`).

Amplitude dependence (|H / H_small - 1|, H_small at a quarter of the amplitude): flagged at 15.85
rad/s for every direct response and the rotational cross-couplings (measured 6.3..10.5 %, noise
<= 0.7 %), nowhere else among the tested frequencies; the rotations' decided within 2 % at 0.1, 1
and 3.98 rad/s (measured <= 0.7 %); the translational cross-couplings, noise, never decided.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import launch
from cueing.rotation import FeasibilityParams
from cueing.washout import WashoutParams
from smp_flightsim.closedloop.warmup import ensure_compiled
from smp_flightsim.commands import omct as omct_command
from smp_flightsim.fidelity.motion import specific_force_at_head
from smp_flightsim.fidelity.omct.design import (
    FREQUENCIES_RAD_S,
    INPUTS,
    NEIGHBOURS,
    ROTATIONS,
    TRANSLATIONS,
    OmctConfig,
    rotation_allowance,
)
from smp_flightsim.fidelity.omct.measure import (
    CROSS,
    DIRECT,
    LINEAR_SHARE_WARN,
    RESPONSES,
    TRANSLATION_LIMITS,
    CaseMeasurement,
    OmctResult,
    Response,
    amplitude_warning,
    assemble,
    force_coefficients,
    fourier_coefficient,
    run_omct,
)
from smp_flightsim.fidelity.omct.output import render_tables, to_json
from smp_flightsim.model.params import GRAVITY_M_S2

DT = OmctConfig().dt_s  # the control step, 20 ms
TESTED = (FREQUENCIES_RAD_S[0], FREQUENCIES_RAD_S[5], FREQUENCIES_RAD_S[8], FREQUENCIES_RAD_S[11])  # 0.1, 1, 3.98, 15.85 rad/s
COMPARED = ROTATIONS + TRANSLATIONS + ("pitch->surge", "roll->sway")  # the responses with an expected curve
UNTESTED = {("surge", TESTED[0]), ("sway", TESTED[0])}  # the points the noise leaves unchecked (module docstring)


@pytest.fixture(scope="module")
def measured() -> OmctResult:
    ensure_compiled()  # a cold cache compiles on three processes rather than in this one
    return run_omct(OmctConfig(frequencies_rad_s=TESTED), jobs=2)


def _band(name: str, omega: float) -> tuple[float, float, float, float]:
    """(gain low, gain high, phase low, phase high in deg) of the measured / expected ratio (module docstring)."""
    half_step = math.degrees(omega * DT / 2.0)
    if name in TRANSLATIONS:
        if omega < 0.5:
            return 0.85, 1.15, -5.0, 5.0
        if omega < 5.0:
            return 0.97, 1.03, -half_step - 1.5, -half_step + 1.5
        return 0.88, 1.01, -5.0, 0.0
    if omega < 5.0:
        return 0.985, 1.015, -1.5, 1.5
    return 1.04, 1.12, -7.0, -2.0


def verdict(name: str, omega: float, h: complex, noise: float, expected: complex) -> str | None:
    """ "untested" where three noise estimates exceed the band's half-width in gain or phase, else
    None when h (per unit input, noise its estimate) lies in `_band` around expected widened by
    three noise estimates, else what failed."""
    g_lo, g_hi, p_lo, p_hi = _band(name, omega)
    ratio = h / expected
    slack = 3.0 * noise / abs(expected)
    phase_slack = math.degrees(min(math.pi, 3.0 * noise / max(abs(h), 1e-300)))
    if slack > (g_hi - g_lo) / 2.0 or phase_slack > (p_hi - p_lo) / 2.0:
        return "untested"
    phase = math.degrees(math.remainder(float(np.angle(ratio)), 2.0 * math.pi))
    if g_lo - slack <= abs(ratio) <= g_hi + slack and p_lo - phase_slack <= phase <= p_hi + phase_slack:
        return None
    return f"{name} at {omega:.3g} rad/s: gain ratio {abs(ratio):.4f}, phase {phase:+.2f} deg (noise {noise / abs(expected):.2%})"


def verdicts(name: str, h: np.ndarray, noise: np.ndarray, expected: np.ndarray) -> dict[float, str | None]:
    return {w: verdict(name, w, hk, nk, ek) for w, hk, nk, ek in zip(TESTED, h, noise, expected)}


def failures(name: str, h: np.ndarray, noise: np.ndarray, expected: np.ndarray) -> list[str]:
    return [v for v in verdicts(name, h, noise, expected).values() if v not in (None, "untested")]


def _expected(resp: Response) -> np.ndarray:
    assert resp.expected is not None
    return resp.expected


def test_fourier_coefficient_is_exact_for_a_sine_plus_a_constant() -> None:
    w = 2.7  # a period of 116.4 samples at 50 Hz, and a window of no whole number of periods
    t = np.arange(0.0, 17.3, DT)
    y = 7.0 + 2.5 * np.sin(w * t + 0.3)
    assert fourier_coefficient(t, y, w) == pytest.approx(2.5 * np.exp(1j * (0.3 - math.pi / 2.0)), abs=1e-12)
    u = np.column_stack([np.cos(w * t), 0.8 * np.cos(w * t - math.radians(40.0)) - 3.0])
    c = fourier_coefficient(t, u, w)
    assert c.shape == (2,)
    assert abs(c[1] / c[0]) == pytest.approx(0.8, abs=1e-12)
    assert math.degrees(float(np.angle(c[1] / c[0]))) == pytest.approx(-40.0, abs=1e-10)


def test_the_acceleration_correction_undoes_central_differences_exactly() -> None:
    w = FREQUENCIES_RAD_S[-1]
    t = np.arange(0.0, 20.0, DT)
    vel = np.zeros((len(t), 3))
    vel[:, 0] = 0.01 * np.sin(w * t)  # acceleration 0.01 w cos(w t): coefficient 0.01 w, real
    n = len(t)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    force = specific_force_at_head(quat, np.gradient(vel, t, axis=0), np.zeros((n, 3)), np.zeros((n, 3)))  # as `head_motion` does
    gravity = np.tile([0.0, 0.0, GRAVITY_M_S2], (n, 1))
    inner = slice(1, n - 1)  # central differences only
    c = force_coefficients(t[inner], force[inner], gravity[inner], np.array([w]), DT)[0]
    assert c[0] == pytest.approx(0.01 * w, rel=1e-9, abs=1e-12)
    assert abs(c[1]) < 1e-12 and abs(c[2]) < 1e-9
    raw = fourier_coefficient(t[inner], force[inner, 0], w)
    assert abs(raw) / (0.01 * w) == pytest.approx(math.sin(w * DT) / (w * DT), rel=1e-9)  # what was corrected: 1.7 %


def test_translation_follows_the_washout_design_and_rotation_is_one_to_one(measured: OmctResult) -> None:
    results = {(n, w): v for n in COMPARED for w, v in verdicts(n, measured.responses[n].h, measured.responses[n].noise,
                                                               _expected(measured.responses[n])).items()}  # fmt: skip
    bad = [v for v in results.values() if v not in (None, "untested")]
    assert not bad, bad
    assert {k for k, v in results.items() if v == "untested"} == UNTESTED
    assert sum(v is None for v in results.values()) == len(COMPARED) * len(TESTED) - len(UNTESTED) == 30


def test_the_noise_makes_a_point_untested_not_passed(measured: OmctResult) -> None:
    resp = measured.responses["heave"]
    e = _expected(resp)
    v = verdicts(
        "heave", resp.h * 2.0, np.abs(e) * np.array([1.0, 0.001, 0.001, 1.0]), e
    )  # twice the gain; noise as large as it at 0.1, 15.85
    assert v[TESTED[0]] == v[TESTED[3]] == "untested"
    assert v[TESTED[1]] not in (None, "untested") and v[TESTED[2]] not in (None, "untested")  # where the noise is small, it fails


def test_the_runs_stayed_within_their_bounds(measured: OmctResult) -> None:
    """No limit flag, no cue gap; in the measurement window each run's binding limit at its share
    (the steady state the rule designs for, within 2 %), the other stage's limits hardly used; the
    start transient as the docstring says (heave at 3.98 rad/s, 13.5 % of the position limit)."""
    cfg, fp = measured.config, FeasibilityParams()
    assert measured.warnings == ()
    assert all(m.limit_steps == 0 and m.limits_hit == () and m.cue_gap_max_rad == 0.0 for m in measured.measurements)
    for m in measured.measurements:
        what = (m.input, m.fraction, m.omega_rad_s)
        if m.input is None:
            assert max(m.shares_run.values()) == 0.0, what
            continue
        if m.input in TRANSLATIONS:
            binding = max(m.shares_window[k] for k in TRANSLATION_LIMITS) / (cfg.limit_share * m.fraction)
            assert 0.98 <= binding <= 1.02, (what, binding)
            assert max(m.shares_window["wheel_rate"], m.shares_window["wheel_accel"]) < 0.05, what
        else:
            wheels = max(
                m.shares_window["wheel_rate"] / (1.0 - fp.rate_margin), m.shares_window["wheel_accel"] / (1.0 - fp.accel_margin)
            )
            binding = wheels / (cfg.rotation_share * m.fraction)
            at_max_angle = m.amplitude == pytest.approx(m.fraction * cfg.max_angle_rad, rel=1e-12)
            assert (binding <= 1.02) if at_max_angle else (0.98 <= binding <= 1.02), (what, binding)
            assert max(m.shares_run[k] for k in TRANSLATION_LIMITS) < 1e-6, what
    transient = max(measured.measurements, key=lambda m: max(m.shares_run[k] for k in TRANSLATION_LIMITS))
    assert (transient.input, transient.fraction, transient.omega_rad_s) == ("heave", 1.0, TESTED[2])
    assert 0.12 < transient.shares_run["position"] < 0.15 < LINEAR_SHARE_WARN


def test_the_amplitude_dependence_is_flagged_where_it_is_measured(measured: OmctResult) -> None:
    flagged = set(measured.amplitude_dependent)
    assert flagged == {(n, TESTED[-1]) for n in DIRECT + ("pitch->surge", "roll->sway")}, flagged
    for n in ROTATIONS + ("pitch->surge", "roll->sway"):
        resp = measured.responses[n]
        assert resp.dependence_resolved[:3].all() and (resp.dependence[:3] < 0.01).all(), (n, resp.dependence)
        assert 0.05 < resp.dependence[3] < 0.08, (n, resp.dependence)
    for n in TRANSLATIONS:
        assert 0.07 < measured.responses[n].dependence[3] < 0.13, (n, measured.responses[n].dependence)
    for n in ("surge->pitch", "sway->roll"):
        assert not measured.responses[n].dependence_resolved.any(), n
    warning = amplitude_warning(measured)
    assert warning is not None and warning.startswith("8 of 40 points") and "exit status stays 0" in warning


def test_the_checks_can_fail(measured: OmctResult) -> None:
    for scale in (0.5, 0.7):
        for name in TRANSLATIONS:
            resp, axis = measured.responses[name], RESPONSES[name][2]
            wrong = np.asarray(WashoutParams(scale=(scale,) * 3).designed_response(axis, np.array(TESTED)))
            assert failures(name, resp.h, resp.noise, wrong), (name, scale)
    step = np.exp(-1j * np.array(TESTED) * DT)  # the output one control step later
    for name in COMPARED:
        resp = measured.responses[name]
        assert failures(name, resp.h * step, resp.noise, _expected(resp)), name
    for name in TRANSLATIONS:  # half a step later: what the washout's position output lags by
        resp = measured.responses[name]
        bad = failures(name, resp.h * np.sqrt(step), resp.noise, _expected(resp))
        assert any("15.8 rad/s" in b for b in bad), (name, bad)


def _fake(cfg: OmctConfig, small_factor: float = 1.0, small_noise: float = 0.0, limit_steps: int = 0) -> list[CaseMeasurement]:
    """Measurements of an ideal platform (it does what the aircraft does, no noise); at the small
    amplitude its output times small_factor, with small_noise (per unit output) in every noise
    bin; limit_steps on the first run."""
    out = []
    shares = {k: 0.0 for k in ("washout_input", "position", "velocity", "acceleration", "wheel_rate", "wheel_accel")}
    for w in cfg.frequencies_rad_s:
        for name, fraction in [(None, 1.0)] + [(n, f) for n in INPUTS for f in (1.0, cfg.small_fraction)]:
            c = np.zeros((1 + len(NEIGHBOURS), 6), dtype=complex)
            if name is not None:
                c[0, INPUTS.index(name)] = (
                    0.01 * fraction * (1.0 + 1j)
                )  # the input; the tilt's gravity +/- j g / w per unit rate:
                if name == "pitch":
                    c[0, 3] = c[0, 1] * 1j * GRAVITY_M_S2 / w
                if name == "roll":
                    c[0, 4] = c[0, 0] * -1j * GRAVITY_M_S2 / w
            platform = c.copy()
            if fraction != 1.0:
                platform *= small_factor
                platform[1:] = small_noise * np.abs(c[0])
            steps, limit_steps = limit_steps, 0
            out.append(CaseMeasurement(name, fraction, 0.0 if name is None else 0.01 * fraction, w, c, platform, steps,
                                       ("position",) if steps else (), 0.0, shares, shares))  # fmt: skip
    return out


def test_the_json_has_every_response_at_the_12_frequencies() -> None:
    cfg = OmctConfig()
    doc = to_json(assemble(cfg, _fake(cfg), rotation_allowance()))
    json.dumps(doc, allow_nan=False)
    assert len(doc["frequencies_rad_s"]) == 12
    assert doc["frequencies_rad_s"][0] == pytest.approx(0.1) and doc["frequencies_rad_s"][-1] == pytest.approx(15.8489, rel=1e-4)
    assert set(doc["responses"]) == set(INPUTS + CROSS)
    for name, r in doc["responses"].items():
        for key in ("gain", "phase_deg", "small_amplitude_gain", "amplitude_dependence", "amplitude_dependent"):
            assert len(r[key]) == 12, (name, key)
        assert all(math.isfinite(v) for v in r["gain"] + r["phase_deg"] + r["amplitude_dependence"]), name
        assert r["units"]
    assert doc["responses"]["pitch->surge"]["aircraft_gain"][5] == pytest.approx(GRAVITY_M_S2)  # g / w at 1 rad/s
    assert doc["responses"]["pitch->surge"]["phase_deg"][5] == pytest.approx(90.0)
    assert set(doc["inputs"]["pitch"]) == {"angle_amplitude_rad", "rate_amplitude_rad_s"}
    assert len(doc["inputs"]["heave"]["specific_force_amplitude_m_s2"]) == 12
    assert doc["amplitude_dependence"] == {"small_fraction": 0.25, "bound": 0.02, "flagged": [], "warning": None}
    assert doc["runs"]["count"] == 12 * 13


@pytest.mark.parametrize(("factor", "noise", "flagged", "decided"), [
    (1.05, 0.0, True, True),  # 4.8 %: beyond the bound
    (1.01, 0.0, False, True),  # 1.0 %: within it
    (1.03, 0.005, False, False),  # 2.9 % +/- 0.5 %: three noise estimates either side of the bound
    (1.05, 0.2, False, False),  # the small run's gain not resolved from its noise
])  # fmt: skip
def test_a_point_is_flagged_only_beyond_the_bound_and_its_noise(
    factor: float, noise: float, flagged: bool, decided: bool
) -> None:
    cfg = OmctConfig(frequencies_rad_s=(1.0,))
    r = assemble(cfg, _fake(cfg, small_factor=factor, small_noise=noise), rotation_allowance())
    for n in DIRECT:
        resp = r.responses[n]
        assert resp.dependence[0] == pytest.approx(abs(1.0 / factor - 1.0), rel=1e-9), n
        assert (bool(resp.amplitude_dependent[0]), bool(resp.dependence_resolved[0])) == (flagged, decided), n
    assert (amplitude_warning(r) is not None) == flagged
    rows = [
        line for line in render_tables(r).splitlines() if line.startswith("| 1.000 |")
    ]  # the direct and cross tables' rows
    assert len(rows) == 3 and [("!" in row) for row in rows[:2]] == [flagged, flagged]


def _one_line_error(capsys: pytest.CaptureFixture[str], argv: list[str], needle: str) -> None:
    assert launch.main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and err.startswith("error: ") and needle in err, err


def test_bad_input_is_one_line_and_exit_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _one_line_error(capsys, ["omct", "--jobs", "0", "--out", str(tmp_path / "a")], "--jobs")
    _one_line_error(capsys, ["omct", "--seed", "-1", "--out", str(tmp_path / "a")], "--seed")
    assert not (tmp_path / "a").exists()  # refused before anything was made
    (tmp_path / "a").write_text("a file")
    _one_line_error(capsys, ["omct", "--out", str(tmp_path / "a")], "is a file")


def test_the_command_writes_tables_json_and_bode_and_keeps_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out, extra = tmp_path / "out", tmp_path / "elsewhere" / "omct.json"
    one = (FREQUENCIES_RAD_S[11],)  # the shortest run of the 12
    assert omct_command.measure_into(OmctConfig(frequencies_rad_s=one), out, extra, 2) == 0  # amplitude-dependent points there, yet exit 0
    captured = capsys.readouterr()
    assert "| w rad/s | roll gain | roll phase deg | roll amp dep % |" in captured.out and "| 15.849 |" in captured.out
    assert "8 of 10 points depend on the input's amplitude" in captured.err and "exit status stays 0" in captured.err
    assert "exit status 1" not in captured.err
    assert {p.name for p in out.iterdir()} == {"omct.json", "omct-direct.png", "omct-cross.png"}
    doc = json.loads((out / "omct.json").read_text())
    assert doc == json.loads(extra.read_text())
    assert set(doc["responses"]) == set(RESPONSES) and doc["frequencies_rad_s"] == [pytest.approx(FREQUENCIES_RAD_S[11])]
    before = (out / "omct.json").read_text()
    _one_line_error(capsys, ["omct", "--out", str(out)], "already holds OMCT results")
    assert (out / "omct.json").read_text() == before


def test_a_failed_run_check_is_exit_1_and_says_why(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    def fake_run(cfg: OmctConfig, jobs: int) -> OmctResult:
        return assemble(cfg, _fake(cfg, limit_steps=3), rotation_allowance())

    monkeypatch.setattr(omct_command, "run_omct", fake_run)
    monkeypatch.setattr(omct_command, "write_bode", lambda r, out, baseline=None: [])  # the fake's zero cross-couplings have no log scale
    assert omct_command.measure_into(OmctConfig(frequencies_rad_s=(1.0,)), tmp_path / "out", None, 2) == 1
    err = capsys.readouterr().err
    assert "a platform limit acted on 3 control steps (position)" in err
    assert (
        "exit status 1: 1 run check(s) failed (a limit flag on a control step, a cue gap, or a translational limit beyond 20%"
        in err
    )
