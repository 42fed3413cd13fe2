"""The objective motion cueing test (`smp_flightsim.fidelity.omct`, `launch.py omct`).

Tolerances of the measured responses (dob-smc, rig preset, seed 0; deterministic), each widened by
three of the point's own noise estimates (`Response.noise`: what the platform's noise leaves in
the coefficient), so that a point the noise swamps cannot pass or fail by chance of its value:

rotation (roll, pitch, yaw) against 1:1, and pitch->surge, roll->sway against the aircraft's own:
    w <= 4 rad/s: gain within +/-1.5 %, phase within +/-1.5 deg (measured: within 0.4 %, 0.1 deg)
    15.85 rad/s:  gain 0.97..1.15, phase -10..+2 deg (measured 1.069..1.084, -4.1..-4.8 deg: the
                  controller peaks; the peak grows with the amplitude, 1.02 at a fifth of it)
translation (surge, sway, heave) against the washout's design H(s) = 0.6 s^3 / ((s + 2.5)^2 (s + 0.25)),
continuous, whose discretisation by zero-order hold delays it by w dt / 2 (dt = 20 ms):
    0.1 rad/s:    gain within +/-15 %, phase within +/-5 deg (measured: heave 0.3 %, sway -10 % at
                  2.4 noise estimates, surge 59 % of the design, within one: noise-bound)
    1, 3.98 rad/s: gain within +/-3 %, phase -(w dt / 2 + 2 deg)..+2 deg (measured: within 0.8 %,
                  -0.3..-2.6 deg)
    15.85 rad/s:  gain 0.85..1.05, phase -(w dt / 2 + 3 deg)..+3 deg (measured 0.918..0.969,
                  -1.7..-3.4 deg: the stages' tracking)
The same checks fail for a washout scale of 0.5 or 0.7 in the design, and for the measured
responses delayed by one control step (`test_the_checks_can_fail`).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import launch
from cueing.washout import WashoutParams
from smp_flightsim.commands import omct as omct_command
from smp_flightsim.fidelity.motion import specific_force_at_head
from smp_flightsim.fidelity.omct import (
    CROSS,
    FREQUENCIES_RAD_S,
    INPUTS,
    RESPONSES,
    ROTATIONS,
    TRANSLATIONS,
    CaseMeasurement,
    OmctConfig,
    OmctResult,
    Response,
    assemble,
    designed_translation,
    force_coefficients,
    fourier_coefficient,
    rotation_allowance,
    run_omct,
    to_json,
)
from smp_flightsim.model.params import GRAVITY_M_S2
from smp_flightsim.warmup import ensure_compiled

DT = OmctConfig().dt_s  # the control step, 20 ms
TESTED = (FREQUENCIES_RAD_S[0], FREQUENCIES_RAD_S[5], FREQUENCIES_RAD_S[8], FREQUENCIES_RAD_S[11])  # 0.1, 1, 3.98, 15.85 rad/s


@pytest.fixture(scope="module")
def measured() -> OmctResult:
    ensure_compiled()  # a cold cache compiles on three processes rather than in this one
    return run_omct(OmctConfig(frequencies_rad_s=TESTED), jobs=2)


def _band(name: str, omega: float) -> tuple[float, float, float, float]:
    """(gain low, gain high, phase low, phase high) of the measured / expected ratio (module docstring)."""
    zoh = math.degrees(omega * DT / 2.0)
    if name in TRANSLATIONS:
        if omega < 0.5:
            return 0.85, 1.15, -5.0, 5.0
        if omega < 5.0:
            return 0.97, 1.03, -zoh - 2.0, 2.0
        return 0.85, 1.05, -zoh - 3.0, 3.0
    if omega < 5.0:
        return 0.985, 1.015, -1.5, 1.5
    return 0.97, 1.15, -10.0, 2.0


def failures(name: str, freqs: tuple[float, ...], h: np.ndarray, noise: np.ndarray, expected: np.ndarray) -> list[str]:
    """The points of h (per unit input, noise its estimate) outside `_band` around expected, each band
    widened by three noise estimates."""
    out = []
    for w, hk, nk, ek in zip(freqs, h, noise, expected):
        g_lo, g_hi, p_lo, p_hi = _band(name, w)
        ratio = hk / ek
        slack = 3.0 * nk / abs(ek)
        phase = math.degrees(math.remainder(float(np.angle(ratio)), 2.0 * math.pi))
        phase_slack = math.degrees(min(math.pi, 3.0 * nk / max(abs(hk), 1e-300)))
        if not (g_lo - slack <= abs(ratio) <= g_hi + slack and p_lo - phase_slack <= phase <= p_hi + phase_slack):
            out.append(f"{name} at {w:.3g} rad/s: gain ratio {abs(ratio):.4f}, phase {phase:+.2f} deg (noise {nk / abs(ek):.2%})")
    return out


def _compared(r: OmctResult) -> list[tuple[str, Response, np.ndarray]]:
    """The responses with an expected curve: the direct ones and the rotations' cross-couplings."""
    out = []
    for n in ROTATIONS + TRANSLATIONS + ("pitch->surge", "roll->sway"):
        resp = r.responses[n]
        assert resp.expected is not None
        out.append((n, resp, resp.expected))
    return out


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
    bad = [f for name, resp, expected in _compared(measured) for f in failures(name, TESTED, resp.h, resp.noise, expected)]
    assert not bad, bad
    for name, resp, _ in _compared(measured):  # the tight bands were checked on resolved points: the noise does not decide them
        assert resp.resolved[1:].all(), (name, resp.noise / resp.gain)


def test_the_runs_stayed_linear(measured: OmctResult) -> None:
    assert measured.warnings == ()
    assert all(m.limit_steps == 0 and m.cue_gap_max_rad == 0.0 for m in measured.measurements)
    window = {k: max(m.shares_window[k] for m in measured.measurements) for k in measured.measurements[0].shares_window}
    assert max(window[k] for k in ("washout_input", "position", "velocity", "acceleration")) <= 0.1 + 1e-6
    assert window["wheel_rate"] <= 0.2 + 1e-6 and window["wheel_accel"] <= 0.15 + 1e-6  # 25 % of the stage's 80 % and 60 %


def test_the_checks_can_fail(measured: OmctResult) -> None:
    for scale in (0.5, 0.7):
        for name in TRANSLATIONS:
            resp, axis = measured.responses[name], RESPONSES[name][2]
            wrong = np.asarray(designed_translation(WashoutParams(scale=(scale,) * 3), axis, np.array(TESTED)))
            assert failures(name, TESTED, resp.h, resp.noise, wrong), (name, scale)
    step = np.exp(-1j * np.array(TESTED) * DT)  # the output one control step later
    for name, resp, expected in _compared(measured):
        assert failures(name, TESTED, resp.h * step, resp.noise, expected), name


def _fake(cfg: OmctConfig) -> list[CaseMeasurement]:
    """Measurements of an ideal platform (it does what the aircraft does, no noise)."""
    out = []
    shares = {k: 0.0 for k in ("washout_input", "position", "velocity", "acceleration", "wheel_rate", "wheel_accel")}
    for w in cfg.frequencies_rad_s:
        for name in (None,) + INPUTS:
            c = np.zeros((5, 6), dtype=complex)
            if name is not None:
                c[0, INPUTS.index(name)] = 0.01 * (1.0 + 1j)  # the input; the tilt's gravity +/- j g / w per unit rate:
                if name == "pitch":
                    c[0, 3] = c[0, 1] * 1j * GRAVITY_M_S2 / w
                if name == "roll":
                    c[0, 4] = c[0, 0] * -1j * GRAVITY_M_S2 / w
            out.append(CaseMeasurement(name, 0.0 if name is None else 0.01, w, c, c.copy(), 0, (), 0.0, shares, shares))
    return out


def test_the_json_has_every_response_at_the_12_frequencies() -> None:
    cfg = OmctConfig()
    doc = to_json(assemble(cfg, _fake(cfg), rotation_allowance()))
    json.dumps(doc, allow_nan=False)
    assert len(doc["frequencies_rad_s"]) == 12
    assert doc["frequencies_rad_s"][0] == pytest.approx(0.1) and doc["frequencies_rad_s"][-1] == pytest.approx(15.8489, rel=1e-4)
    assert set(doc["responses"]) == set(INPUTS + CROSS)
    for name, r in doc["responses"].items():
        assert len(r["gain"]) == len(r["phase_deg"]) == 12, name
        assert all(math.isfinite(v) for v in r["gain"] + r["phase_deg"]), name
        assert r["units"]
    assert doc["responses"]["pitch->surge"]["aircraft_gain"][5] == pytest.approx(GRAVITY_M_S2)  # g / w at 1 rad/s
    assert doc["responses"]["pitch->surge"]["phase_deg"][5] == pytest.approx(90.0)
    assert set(doc["inputs"]["pitch"]) == {"angle_amplitude_rad", "rate_amplitude_rad_s"}
    assert len(doc["inputs"]["heave"]["specific_force_amplitude_m_s2"]) == 12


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
    args = omct_command.OmctArgs(out=out, json_path=extra, jobs=2, frequencies_rad_s=one)
    assert omct_command.run(args) == 0
    printed = capsys.readouterr().out
    assert "| w rad/s | roll gain | roll phase deg |" in printed and "| 15.849 |" in printed
    assert {p.name for p in out.iterdir()} == {"omct.json", "omct-direct.png", "omct-cross.png"}
    doc = json.loads((out / "omct.json").read_text())
    assert doc == json.loads(extra.read_text())
    assert set(doc["responses"]) == set(RESPONSES) and doc["frequencies_rad_s"] == [pytest.approx(FREQUENCIES_RAD_S[11])]
    before = (out / "omct.json").read_text()
    _one_line_error(capsys, ["omct", "--out", str(out)], "already holds OMCT results")
    assert (out / "omct.json").read_text() == before
