"""The cueing modes (`cueing.tilt`, `cueing.perceptual`, `cueing.chain.Cueing`): the tilt's kinematics,
the tilt rule, and on a synthetic coordinated turn what the pilot perceives in each mode."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, RotationSpline

import launch
from cueing.chain import CUE_FORCE, CUE_RATE, CUE_TILT, Cueing, CueingFileError, load_cueing
from cueing.perception import perceived_rotation, perceived_specific_force
from cueing.perceptual import RATE_THRESHOLD_RAD_S, PerceptualParams
from cueing.tilt import TiltParams, apply_tilt, felt_one_to_one, least_rotation, offset_on_grid, tilt_rule, tilt_target
from cueing.washout import CueSample, CueSeries, WashoutParams
from smp_flightsim.closedloop.platform import platform_chain

DT = 0.02
G = 9.80665


def _turn(duration_s: float = 40.0, bank_deg: float = 30.0, roll_in_s: float = 3.0, speed_m_s: float = 50.0) -> CueSeries:
    """A coordinated level turn: level for 5 s, rolled in to bank over roll_in_s (a smooth
    1 - cos profile: the roll rate builds up as an aircraft's does, peaking at pi / 2 times the
    mean), then held; the specific force along the body's down axis (g / cos(bank), none
    sideways), heading rate g tan(bank) / V."""
    t = np.arange(0.0, duration_s, DT)
    s = np.clip((t - 5.0) / roll_in_s, 0.0, 1.0)
    phi = np.radians(bank_deg) * 0.5 * (1.0 - np.cos(math.pi * s))
    psi_dot = G * np.tan(phi) / speed_m_s
    psi = np.concatenate([[0.0], np.cumsum(0.5 * (psi_dot[1:] + psi_dot[:-1]) * DT)])
    r = Rotation.from_euler("ZYX", np.column_stack([psi, np.zeros_like(t), phi])).as_matrix()
    phi_dot = np.gradient(phi, DT)
    rates = np.column_stack([phi_dot, psi_dot * np.sin(phi), psi_dot * np.cos(phi)])
    force = np.column_stack([np.zeros_like(t), np.zeros_like(t), -G / np.cos(phi)])
    return CueSeries(r, force, np.full(len(t), G), rates, np.gradient(rates, DT, axis=0))


def _felt(mode: str, series: CueSeries, **kw: object) -> dict[str, np.ndarray]:
    """The chain's output in `mode` (no closed loop: the reference itself): raw and perceived
    specific force and body rate of the platform and of the aircraft, and the tilt."""
    res = platform_chain(WashoutParams(), DT, cueing=Cueing(mode, **kw)).run(series)  # type: ignore[arg-type]
    f_p = felt_one_to_one(res.pose[:, 3:7], res.accel[:, 0:3], series.gravity_m_s2)
    f_a = res.cue[:, CUE_FORCE]
    w_p, w_a = res.rate[:, 3:6], res.cue[:, CUE_RATE]
    return {"f_p": f_p, "f_a": f_a, "w_p": w_p, "w_a": w_a, "tilt": res.cue[:, CUE_TILT],
            "pf": perceived_specific_force(f_p, DT) - perceived_specific_force(f_a, DT),
            "pw": perceived_rotation(w_p, DT) - perceived_rotation(w_a, DT)}  # fmt: skip


@pytest.fixture(scope="module")
def turn() -> CueSeries:
    return _turn()


def test_the_tilted_motion_is_consistent() -> None:
    """apply_tilt's body rate is the attitude's own rate and its acceleration the rate's derivative
    (central differences 1e-5 s apart on the splines)."""
    t = np.arange(0.2, 5.8, 0.13)
    grid = np.arange(0.0, 6.0, DT)
    sa = RotationSpline(grid, Rotation.from_rotvec(np.column_stack([0.3 * np.sin(grid), 0.2 * grid, 0.1 * grid**2])))
    knots = np.arange(0.0, 6.0 + 1e-9, 0.5)
    d = Rotation.from_rotvec(np.column_stack([0.4 * np.cos(knots), -0.2 * knots, 0.05 * knots]))
    h = 1e-5

    def at(times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return apply_tilt(sa(times).as_quat(scalar_first=True), sa(times, 1), sa(times, 2), offset_on_grid(knots, d, times))

    (q0, w0, wd0), (q1, w1, _), (_, wm, _) = at(t), at(t + h), at(t - h)
    r0, r1 = Rotation.from_quat(q0, scalar_first=True), Rotation.from_quat(q1, scalar_first=True)
    np.testing.assert_allclose((r0.inv() * r1).as_rotvec() / h, w0, atol=1e-4)
    np.testing.assert_allclose((w1 - wm) / (2 * h), wd0, atol=1e-4)
    tilt = offset_on_grid(knots, d, t)
    angle = np.linalg.norm(Rotation.from_quat(tilt.quat, scalar_first=True).as_rotvec(), axis=1)
    np.testing.assert_allclose(tilt.angle_rad, angle, atol=1e-12)
    assert angle.max() > 0.3


def test_the_least_rotation_of_parallel_opposite_and_general_directions() -> None:
    a = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    b = np.array([[0.0, 0.0, 2.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.6, 0.8, 0.0]])
    r = least_rotation(a, b)
    np.testing.assert_allclose(np.degrees(r.magnitude()), [0.0, 90.0, 180.0, math.degrees(math.acos(0.6))], atol=1e-9)
    np.testing.assert_allclose(r.apply(a), b / np.linalg.norm(b, axis=1, keepdims=True), atol=1e-12)


def test_the_targets_put_the_felt_force_along_the_aircraft_load() -> None:
    rng = np.random.default_rng(3)
    h = rng.normal(size=(50, 3)) * 3 + np.array([0, 0, 9.8])
    f = rng.normal(size=(50, 3)) * 3 + np.array([0, 0, 9.8])
    f[10:20] = 0.5  # near zero g: the load's direction is held from sample 9
    load = None
    for k in range(50):
        d, load = tilt_target(h[k], f[k], load)
        seen = d.inv().apply(h[k])
        toward = f[9] if 10 <= k < 20 else f[k]
        np.testing.assert_allclose(seen / np.linalg.norm(seen), toward / np.linalg.norm(toward), atol=1e-9)


def test_the_tilt_rule_turns_at_most_its_rate_and_acceleration() -> None:
    felt = np.tile([0.0, 0.0, G], (600, 1))
    force = np.tile([0.0, G * math.sin(0.5), G * math.cos(0.5)], (600, 1))  # the load 0.5 rad off
    params = TiltParams(math.radians(3.0), math.radians(6.0))
    tilt = tilt_rule(felt, force, DT, params)
    d = Rotation.from_quat(tilt.quat, scalar_first=True)
    step = np.linalg.norm((d[:-1].inv() * d[1:]).as_rotvec(), axis=1)
    assert step.max() <= params.rate_rad_s * DT * (1 + 1e-9)
    assert np.linalg.norm(tilt.rate, axis=1).max() == pytest.approx(params.rate_rad_s, rel=1e-9)
    assert np.linalg.norm(tilt.accel, axis=1).max() <= params.accel_rad_s2 * (1 + 1e-9)
    # 0.5 rad at 3 deg/s is 9.5 s, plus half a second to reach the rate and half to stop: by 10.5 s, to the tolerance
    assert tilt.angle_rad[int(10.6 / DT)] == pytest.approx(0.5, abs=1e-3)
    assert np.max(tilt.angle_rad) <= 0.5 + 1e-3  # no overshoot


def test_the_tilt_streams_as_it_runs() -> None:
    """`CueChain.step` sample by sample gives `run`'s reference (live and fly are one chain)."""
    series = _turn(12.0)
    chain = platform_chain(WashoutParams(), DT, cueing=Cueing("tilt"))
    batch = chain.run(series)
    first = CueSample(series.body_to_ned[0], series.specific_force_body_m_s2[0], G, series.body_rates_rad_s[0], series.body_accel_rad_s2[0])
    state = chain.initial_state(first)
    for k in range(len(series)):
        s = CueSample(series.body_to_ned[k], series.specific_force_body_m_s2[k], G, series.body_rates_rad_s[k], series.body_accel_rad_s2[k])
        out, state = chain.step(state, s)
        np.testing.assert_allclose(out.pose, batch.pose[k], atol=1e-9)
        np.testing.assert_allclose(out.rate, batch.rate[k], atol=1e-9)
    assert np.degrees(batch.cue[-1, CUE_TILT]) > 10.0


def test_one_to_one_presents_gravity_tilted_and_tilt_takes_it_back(turn: CueSeries) -> None:
    one = _felt("one-to-one", turn)
    held = slice(int(20 / DT), None)
    assert np.all(one["tilt"] == 0.0)
    assert np.median(np.abs(one["f_p"][held, 1])) == pytest.approx(G * math.sin(math.radians(30.0)), rel=0.05)  # 0.5 g sideways
    assert np.max(np.abs(one["f_a"][held, 1])) < 1e-9  # the aircraft's pilot: none
    tilt = _felt("tilt", turn)
    held = slice(int(25 / DT), None)
    assert np.max(np.abs(tilt["f_p"][held, 1])) < 0.2  # taken back to the seat (at 3 deg/s, with the washout's sway onset: by 22.4 s)
    assert np.degrees(tilt["tilt"][held]).mean() == pytest.approx(30.0, abs=1.5)


def test_perceptual_halves_the_perceived_sway_within_the_canal_thresholds(turn: CueSeries) -> None:
    one, tilt, opt = _felt("one-to-one", turn), _felt("tilt", turn), _felt("perceptual", turn)

    def rms(x: np.ndarray) -> float:
        return float(np.sqrt(np.mean(x**2)))

    assert rms(opt["pf"][:, 1]) <= 0.5 * rms(one["pf"][:, 1])
    assert rms(opt["pf"][:, 1]) < rms(tilt["pf"][:, 1])  # it beats the plain rule
    assert np.all(np.max(np.abs(opt["pw"]), axis=0) < np.asarray(RATE_THRESHOLD_RAD_S))  # no rotation felt that the aircraft's pilot does not feel
    vector = [rms(np.linalg.norm(x["pf"], axis=1)) for x in (one, opt)]
    assert vector[1] <= 0.7 * vector[0]


def test_a_tilting_mode_needs_the_specific_force(turn: CueSeries) -> None:
    chain = platform_chain(WashoutParams(), DT, cueing=Cueing("tilt"))
    with pytest.raises(ValueError, match="specific force, which this recording does not have"):
        chain.run(turn, specific_force_known=False)
    with pytest.raises(ValueError, match="unknown cueing mode"):
        Cueing("washout")


def test_a_cueing_file_sets_the_parameters_and_names_a_bad_key(tmp_path: Path) -> None:
    good = tmp_path / "c.toml"
    good.write_text("[tilt]\nrate_deg_s = 2.0\naccel_deg_s2 = 4.0\n\n[perceptual]\nforce_weight = [1.0, 2.0, 1.0]\ntilt_rate_deg_s = 2.5\nsample_hz = 5\n")
    c = load_cueing(good, "perceptual")
    assert (c.tilt.rate_rad_s, c.tilt.accel_rad_s2) == (pytest.approx(math.radians(2.0)), pytest.approx(math.radians(4.0)))
    assert c.perceptual == PerceptualParams(force_weight=(1.0, 2.0, 1.0), tilt_rate_rad_s=math.radians(2.5), sample_hz=5.0)
    bad = tmp_path / "b.toml"
    bad.write_text("[perceptual]\nforce_wieght = [1.0, 2.0, 1.0]\n")
    with pytest.raises(CueingFileError, match="b.toml.*force_wieght"):
        load_cueing(bad, "perceptual")
    bad.write_text("[perceptual]\nsample_hz = 1000\n")
    with pytest.raises(CueingFileError, match="sample rate"):
        load_cueing(bad, "perceptual")


def test_fly_and_report_compare_tilt_against_one_to_one(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """fly --cueing tilt logs its mode and the tilt column; report --compare sets it beside one to
    one and refuses another flight in one line."""
    monkeypatch.chdir(tmp_path)
    logs = {}
    for mode in ("one-to-one", "tilt"):
        logs[mode] = tmp_path / f"{mode}.csv"
        assert launch.main(["fly", "--maneuver", "turn", "--duration", "20", "--cueing", mode, "--log", str(logs[mode])]) == 0
    out = capsys.readouterr().out
    assert "cueing tilt: the cockpit up to" in out
    meta = json.loads(logs["tilt"].with_suffix(".json").read_text())
    assert meta["cueing"]["mode"] == "tilt" and meta["cueing"]["tilt"]["rate_rad_s"] == pytest.approx(math.radians(3.0))
    header = logs["tilt"].read_text().splitlines()[0].split(",")
    assert "cue_tilt_deg" in header
    assert launch.main(["report", str(logs["tilt"]), "--compare", str(logs["one-to-one"]), "--out", str(tmp_path / "r")]) == 0
    doc = json.loads((tmp_path / "r" / "report.json").read_text())
    cmp = doc["compare"]
    assert (cmp["label_a"], cmp["label_b"]) == ("tilt", "one-to-one")
    assert cmp["channels"]["sway"]["a"]["spurious_cue_s"] < cmp["channels"]["sway"]["b"]["spurious_cue_s"]
    assert "Against one-to-one" in (tmp_path / "r" / "report.html").read_text()
    other = tmp_path / "other.csv"
    assert launch.main(["fly", "--maneuver", "dutch-roll", "--duration", "20", "--log", str(other)]) == 0
    capsys.readouterr()
    assert launch.main(["report", str(logs["tilt"]), "--compare", str(other), "--out", str(tmp_path / "r2")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not the same flight" in err[0]


def test_what_a_mode_cannot_do_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    """A one-to-one run asks no cueing file; a bad live plan setting is one line too."""
    for argv, said in ((["fly", "--cueing-file", "x.toml"], "--cueing-file needs --cueing tilt or perceptual"),
                       (["live", "--cueing", "perceptual", "--cueing-file", "x.toml"], "x.toml")):  # fmt: skip
        assert launch.main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err


def test_a_failed_solve_stops_the_optimiser_and_is_said(monkeypatch: pytest.MonkeyPatch) -> None:
    """A pass whose QP the solver cannot solve ends the passes with the best tilt so far, not
    converged (before, its zero step passed for convergence); `fly` and `replay` warn of it."""
    import cueing.perceptual as perceptual
    from smp_flightsim.closedloop.flight import optimiser_warning

    real, calls = perceptual._solve_qp, []

    def failing_second(*args: object, **kw: object) -> tuple[np.ndarray, str, float]:
        calls.append(1)
        step, status, t = real(*args, **kw)  # type: ignore[arg-type]
        return (np.zeros_like(step), "NumericalError", t) if len(calls) == 2 else (step, status, t)

    monkeypatch.setattr(perceptual, "_solve_qp", failing_second)
    t = np.arange(0.0, 12.0, DT)
    n = len(t)
    felt = np.tile([0.0, G * 0.5, G * math.sqrt(0.75)], (n, 1))
    plan = perceptual.plan_offline(t, felt, np.tile([0.0, 0.0, G], (n, 1)), np.zeros((n, 3)))
    assert plan.passes == 2 and not plan.converged and not plan.solved and plan.status == "NumericalError"
    said = optimiser_warning({"optimiser": {"converged": False, "passes": 2, "status": "NumericalError"}})
    assert said is not None and "solver failed on pass 2 (NumericalError)" in said
    assert "30-pass limit" in (optimiser_warning({"optimiser": {"converged": False, "passes": 30, "status": "AlmostSolved"}}) or "")
    assert optimiser_warning({"optimiser": {"converged": True, "passes": 7, "status": "Solved"}}) is None
    assert optimiser_warning({}) is None
