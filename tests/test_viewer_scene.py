"""The viewer's pure mapping from a log row to scene poses; a version-1 log and a live run in the viewer."""

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from smp_flightsim.runlog import COLUMNS, read_run_log, sidecar_path
from smp_flightsim.runlog.columns import V1_COLUMNS
from smp_flightsim.viewer.scene import ahead_points, geometry, scene_pose
from smp_flightsim.viewer.server import Viewer
from smp_flightsim.viewer.shown_run import ERROR_ROWS
from tests.conftest import run_to_file

G = geometry()
S = math.sqrt(0.5)


def _row(**kw):
    row = {c: 0.0 for c in COLUMNS}
    row.update(q1_m=0.4, q2_m=0.5, q3_m=0.6, z_m=1.2, ref_z_m=1.2, qw=1.0, ref_qw=1.0)
    row.update(kw)
    return row


def _quat(prefix, wxyz):
    return {f"{prefix}q{a}": v for a, v in zip("wxyz", wxyz)}


# (w, x, y, z) and where it points the body x axis (written out by hand)
ATTITUDES = {
    "level": ((1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    "pitched 120 deg nose down, past the vertical": ((0.5, 0.0, math.sqrt(0.75), 0.0), (-0.5, 0.0, -math.sqrt(0.75))),
    "rolled 180 deg (inverted)": ((0.0, 1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
    "rolled 200 deg": ((math.cos(math.radians(100)), math.sin(math.radians(100)), 0.0, 0.0), (1.0, 0.0, 0.0)),
    "nose straight up, yawed 90 deg": ((0.5, 0.5, -0.5, 0.5), (0.0, 0.0, 1.0)),
    "yawed 90 deg, w < 0": ((-S, 0.0, 0.0, -S), (0.0, 1.0, 0.0)),
}


@pytest.mark.parametrize("name", ATTITUDES)
def test_cockpit_and_ghost_are_the_rows_quaternions(name):
    q, body_x = ATTITUDES[name]
    ref_q, ref_body_x = ATTITUDES["pitched 120 deg nose down, past the vertical"]
    # the derived Euler columns are wrong on purpose: the scene must not read them
    row = _row(x_m=0.01, y_m=-0.02, ref_x_m=0.03, roll_deg=37.0, pitch_deg=-80.0, yaw_deg=5.0, ref_roll_deg=11.0, **_quat("", q), **_quat("ref_", ref_q))
    pose = scene_pose(row, G)
    np.testing.assert_array_equal(pose.cockpit_wxyz, q)
    np.testing.assert_array_equal(pose.reference_wxyz, ref_q)
    np.testing.assert_allclose(pose.nose, [0.01, -0.02, 1.2] + G.sphere_radius * np.array(body_x), atol=1e-12)
    np.testing.assert_allclose(pose.reference_nose, [0.03, 0.0, 1.2] + G.sphere_radius * np.array(ref_body_x), atol=1e-12)


def test_trail_point_is_continuous_over_the_top_of_a_loop():
    pitch = np.radians(np.arange(0.0, 360.5, 0.5))  # nose up through +90, inverted at the top, -90 and level
    wxyz = np.column_stack([np.cos(pitch / 2), np.zeros_like(pitch), -np.sin(pitch / 2), np.zeros_like(pitch)])
    pts = ahead_points(np.tile([0.0, 0.0, 1.2], (len(pitch), 1)), wxyz, G)
    step = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    assert step.max() == pytest.approx(2 * G.sphere_radius * math.sin(math.radians(0.25)), rel=1e-9)
    np.testing.assert_allclose(pts[180], [0.0, 0.0, 1.2 + G.sphere_radius], atol=1e-12)  # straight up
    np.testing.assert_allclose(pts[360], [-G.sphere_radius, 0.0, 1.2], atol=1e-12)  # at the top, facing back


def test_carriages_and_wheels_sit_on_their_rails():
    pose = scene_pose(_row(), G)
    for i, q in enumerate((0.4, 0.5, 0.6)):
        a = 2 * math.pi * i / 3
        np.testing.assert_allclose(pose.wheel_positions[i], [q * math.cos(a), q * math.sin(a), G.wheel_height], atol=1e-12)
        np.testing.assert_allclose(pose.carriage_positions[i][:2], [q * math.cos(a), q * math.sin(a)], atol=1e-12)
        np.testing.assert_allclose(Rotation.from_quat(G.rail_wxyz[i], scalar_first=True).apply([1.0, 0, 0]), G.stage_dirs[i], atol=1e-12)


def test_wheels_spin_about_their_drive_axes_and_flags_light_stages():
    pose = scene_pose(_row(q5_rad=1.0, limit_flags=float(1 << 7)), G)
    np.testing.assert_allclose(pose.wheel_wxyz[0], [1, 0, 0, 0])
    spin = Rotation.from_quat(pose.wheel_wxyz[1], scalar_first=True)
    np.testing.assert_allclose(spin.apply(G.drive_axes[1]), G.drive_axes[1], atol=1e-12)  # the axis is fixed
    assert spin.magnitude() == pytest.approx(1.0)
    assert pose.stage_flagged == (False, True, False)


def _write_v1(v2_path, v1_path):
    """The version-1 log of a version-2 run: its v1 columns (Euler attitude) and a v1 sidecar."""
    log = read_run_log(v2_path)
    cell = lambda v: "" if np.isnan(v) else repr(float(v))  # noqa: E731  (an empty cell: no estimate)
    lines = [",".join(V1_COLUMNS)] + [",".join(cell(log.data[c][k]) for c in V1_COLUMNS) for k in range(log.rows)]
    v1_path.write_text("\n".join(lines) + "\n")
    meta = json.loads(sidecar_path(v2_path).read_text()) | {"version": 1, "columns": list(V1_COLUMNS)}
    sidecar_path(v1_path).write_text(json.dumps(meta))
    return log


def test_a_version_1_log_opens_in_the_viewer(tmp_path):
    run_to_file(tmp_path / "v2.csv")
    v2 = _write_v1(tmp_path / "v2.csv", tmp_path / "v1.csv")
    viewer = Viewer(port=0, runs_dir=tmp_path)
    try:
        assert viewer.load_log(tmp_path / "v1.csv")
        k = v2.rows // 2
        pose = viewer.set_frame(k)
        euler = np.radians([v2.data[c][k] for c in ("yaw_deg", "pitch_deg", "roll_deg")])
        assert Rotation.from_quat(pose.cockpit_wxyz, scalar_first=True).approx_equal(Rotation.from_euler("ZYX", euler), atol=1e-9)
        # the upgraded attitude error is the run's own
        assert viewer.run.emax[-1, ERROR_ROWS.index("attitude")] == pytest.approx(v2.data["att_err_deg"].max(), abs=1e-6)
        assert "**attitude**" in viewer.playback.status.content
    finally:
        viewer.stop()


def test_a_live_run_reads_out_as_its_log_does(tmp_path):
    log = run_to_file(tmp_path / "run.csv")
    viewer = Viewer(port=0, runs_dir=tmp_path)
    try:
        viewer.begin_live("test")
        for row in log.array(list(COLUMNS)):
            viewer.append_row(row)
        live = viewer.run.emax[: log.rows].copy(), viewer.playback.status.content
        viewer.show_log(log)
        viewer.set_frame(log.rows - 1)
        np.testing.assert_array_equal(live[0], viewer.run.emax)
        assert live[1] == viewer.playback.status.content
        assert viewer.run.emax[-1, 0] == log.data["att_err_deg"].max()
    finally:
        viewer.stop()


def test_the_aircraft_is_drawn_beside_the_reference_only_when_the_log_has_one(tmp_path):
    """A flight's log carries the aircraft's attitude and the cue gap: the viewer draws the aircraft's
    axes at the reference and reads the gap out; a scenario's log has neither and shows neither."""
    scenario = run_to_file(tmp_path / "scenario.csv")
    t = np.arange(0.0, 6.0, 0.02)
    p = np.interp(t, [0, 1, 1.3, 4, 4.3, 6], [0, 0, 150, 150, 0, 0])
    q = Rotation.from_rotvec(np.outer(np.radians(np.cumsum(p) * 0.02), [1.0, 0, 0])).as_quat(scalar_first=True)
    src = tmp_path / "fast.csv"
    src.write_text("time_s,qw,qx,qy,qz,p_deg_s,q_deg_s,r_deg_s\n"
                   + "".join(f"{a:.2f},{w:.17g},{x:.17g},{y:.17g},{z:.17g},{pd:.6g},0,0\n" for a, (w, x, y, z), pd in zip(t, q, p)))  # fmt: skip
    import launch

    assert launch.main(["replay", str(src), "--log", str(tmp_path / "flight.csv"), "--uncertainty", "none"]) == 0
    flight = read_run_log(tmp_path / "flight.csv")
    viewer = Viewer(port=0, runs_dir=tmp_path)
    try:
        viewer.show_log(flight)
        k = int(np.nanargmax(flight.data["cue_gap_deg"]))
        pose = viewer.set_frame(k)
        assert viewer.nodes.aircraft.visible and "| cue gap |" in viewer.playback.status.content
        wxyz = [flight.data[f"aircraft_q{a}"][k] for a in "wxyz"]
        assert Rotation.from_quat(np.asarray(viewer.nodes.aircraft.wxyz), scalar_first=True).approx_equal(Rotation.from_quat(wxyz, scalar_first=True), atol=1e-9)
        np.testing.assert_allclose(viewer.nodes.aircraft.position, pose.reference_position, atol=1e-9)  # (viser drops a 3e-18)
        np.testing.assert_allclose(viewer.plots.plot_gap.data[1], flight.data["cue_gap_deg"])
        viewer.show_log(scenario)
        viewer.set_frame(10)
        assert not viewer.nodes.aircraft.visible and "cue gap" not in viewer.playback.status.content
    finally:
        viewer.stop()
