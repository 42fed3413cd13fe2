"""Run log v2: round trip, determinism, truncation, validation, and reading version 1."""

import json
import shutil

import numpy as np
import pytest

from smp_flightsim.runlog import COLUMNS, REQUIRED_COLUMNS, RunLogError, read_run_log, sidecar_path
from tests.conftest import run_to_file


def test_round_trip_is_exact(logged_run):
    path, log = logged_run
    back = read_run_log(path)
    assert back.meta["status"] == "complete" and back.meta["rows"] == log.rows == 200
    assert tuple(back.data) == COLUMNS
    for c in COLUMNS:
        np.testing.assert_array_equal(back.data[c], log.data[c])
    assert path.read_text().splitlines()[0].split(",")[: len(REQUIRED_COLUMNS)] == list(REQUIRED_COLUMNS)


def test_sidecar_has_the_contract_fields(logged_run):
    path, _ = logged_run
    meta = json.loads(sidecar_path(path).read_text())
    for key in ("format", "version", "created", "software_version", "scenario", "controller", "uncertainty", "seed", "plant_rate_hz", "control_rate_hz", "status"):
        assert key in meta, key
    assert meta["format"] == "smp-flightsim-log" and meta["version"] == 2


def test_same_seed_identical_log_different_seed_differs(tmp_path):
    a = run_to_file(tmp_path / "a.csv", seed=11)
    b = run_to_file(tmp_path / "b.csv", seed=11)
    c = run_to_file(tmp_path / "c.csv", seed=12)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert (tmp_path / "a.csv").read_bytes() != (tmp_path / "c.csv").read_bytes()
    assert a.meta["limit_counts"] == b.meta["limit_counts"]
    del c


def test_truncated_log_reads_complete_rows(logged_run, tmp_path):
    path, log = logged_run
    cut = tmp_path / "cut.csv"
    text = path.read_text()
    lines = text.splitlines(keepends=True)
    cut.write_text("".join(lines[:121]) + lines[121][:37])  # header + 120 rows + half a row
    shutil.copy(sidecar_path(path), sidecar_path(cut))
    with pytest.warns(UserWarning, match="truncated"):
        back = read_run_log(cut)
    assert back.rows == 120
    np.testing.assert_array_equal(back.data["roll_deg"], log.data["roll_deg"][:120])


def test_aborted_run_is_marked(tmp_path, logged_run):
    from smp_flightsim.runlog import RunLogWriter

    _, log = logged_run
    path = tmp_path / "x.csv"
    with pytest.raises(RuntimeError):
        with RunLogWriter(path, {}) as w:
            w.write(log.array(list(COLUMNS))[0])
            raise RuntimeError("link lost")
    meta = json.loads(sidecar_path(path).read_text())
    assert meta["status"] == "aborted" and "link lost" in meta["reason"]
    assert read_run_log(path).rows == 1


def _cell(header: str, line: str, column: str, value: str) -> str:
    cells = line.split(",")
    cells[header.split(",").index(column)] = value
    return ",".join(cells)


def _corrupt(path, tmp_path, edit):
    bad = tmp_path / "bad.csv"
    lines = path.read_text().splitlines()
    bad.write_text("\n".join(edit(lines)) + "\n")
    shutil.copy(sidecar_path(path), sidecar_path(bad))
    return bad


@pytest.mark.parametrize(
    ("edit", "line", "message"),
    [
        (lambda ls: [ls[0].replace("roll_deg,", "", 1)] + ls[1:], 1, "missing column"),
        (lambda ls: [ls[0].replace("u1,", "u2,", 1)] + ls[1:], 1, "duplicated"),
        (lambda ls: ls[:5] + [ls[5].replace(",", ",abc,", 1).replace(",abc,", ",abc", 1)] + ls[6:], 6, "not a number"),
        (lambda ls: ls[:7] + [ls[7].split(",", 1)[0] + ",nan," + ls[7].split(",", 2)[2]] + ls[8:], 8, "not finite"),
        (lambda ls: ls[:9] + [ls[3]] + ls[10:], 10, "does not increase"),
        (lambda ls: ls[:4] + [ls[4] + ",1"] + ls[5:], 5, "cells"),
        (lambda ls: [], 1, "empty"),
        (lambda ls: ls[:6] + [_cell(ls[0], ls[6], "qx", "0.5")] + ls[7:], 7, "not a unit quaternion"),
    ],
)
def test_bad_logs_name_file_and_line(logged_run, tmp_path, edit, line, message):
    path, _ = logged_run
    bad = _corrupt(path, tmp_path, edit)
    with pytest.raises(RunLogError, match=message) as info:
        read_run_log(bad)
    assert info.value.line == line and str(bad) in str(info.value)


def test_foreign_or_future_sidecar(logged_run):
    path, _ = logged_run
    side = sidecar_path(path)
    meta = json.loads(side.read_text())
    side.write_text(json.dumps(meta | {"version": 3}))
    with pytest.raises(RunLogError, match="version"):
        read_run_log(path)
    side.write_text("{not json")
    with pytest.raises(RunLogError, match="JSON"):
        read_run_log(path)
    side.unlink()
    with pytest.raises(RunLogError, match="sidecar missing"):
        read_run_log(path)


def test_a_version_1_log_reads_as_version_2(tmp_path):
    """Version 1 held ZYX Euler angles and Euler-rate reference derivatives: the reader derives the
    quaternions, body rates and attitude errors from them."""
    from smp_flightsim.runlog.columns import V1_COLUMNS, V1_EXTRA

    t = np.arange(50) * 0.02
    roll, roll_rate = 30.0 * np.sin(t), 30.0 * np.cos(t)
    columns = V1_COLUMNS + V1_EXTRA
    rows = np.zeros((50, len(columns)))
    rows[:, 0] = t
    at = {c: j for j, c in enumerate(columns)}
    rows[:, at["ref_roll_deg"]] = roll
    rows[:, at["roll_deg"]] = roll - 0.5
    rows[:, at["meas_roll_deg"]] = roll - 0.5
    rows[:, at["ref_yaw_deg"]] = 200.0  # unwrapped yaw, as version 1 wrote it
    rows[:, at["yaw_deg"]] = 200.0
    rows[:, at["ref_rolldot_deg_s"]] = roll_rate
    path = tmp_path / "v1.csv"
    path.write_text(",".join(columns) + "\n" + "\n".join(",".join(repr(float(v)) for v in r) for r in rows) + "\n")
    sidecar_path(path).write_text(json.dumps({"format": "smp-flightsim-log", "version": 1, "status": "complete"}))
    log = read_run_log(path)
    np.testing.assert_allclose(log.data["att_err_deg"], 0.5, atol=1e-9)
    np.testing.assert_allclose(log.data["err_roll_deg"], 0.5, atol=1e-9)  # the reference leads by 0.5 deg about body x
    np.testing.assert_allclose(log.data["ref_p_deg_s"], roll_rate, atol=1e-9)  # a pure roll: the body rate is the Euler rate
    q = log.array(["ref_qw", "ref_qx", "ref_qy", "ref_qz"])
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    assert np.all(np.isnan(log.data["p_deg_s"]))  # version 1 did not record the platform's rates

