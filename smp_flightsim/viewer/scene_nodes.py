"""The viewer's 3D scene in viser: the rig (base, rails, carriages, wheels), the cockpit, the
reference ghost, the aircraft's axes and the trails, posed from one row of the shown run by
`scene.scene_pose` (the pure mapping)."""

from __future__ import annotations

import numpy as np
import viser

from smp_flightsim.runlog import INDEX
from smp_flightsim.runlog.columns import CUE_QUAT, QUAT, REF_QUAT
from smp_flightsim.viewer.scene import POSITION, REF_POSITION, Geometry, ScenePose, ahead_points, scene_pose
from smp_flightsim.viewer.shown_run import ShownRun

TRAIL_S = 8.0
GREY, RED, BLUE, GREEN = (150, 150, 160), (230, 40, 40), (60, 110, 230), (40, 170, 90)
_POS_AT, _REF_POS_AT = [INDEX[c] for c in POSITION], [INDEX[c] for c in REF_POSITION]
_QUAT_AT, _REF_QUAT_AT = [INDEX[c] for c in QUAT], [INDEX[c] for c in REF_QUAT]


class SceneNodes:
    """The scene's nodes, built once; `draw` poses them for one row of `run`."""

    def __init__(self, scene: viser.SceneApi, geo: Geometry, run: ShownRun) -> None:
        self.geo = geo
        self._run = run
        s, g = scene, geo
        s.world_axes.visible = True
        s.add_grid("/grid", width=3.0, height=3.0, cell_size=0.1, plane="xy")
        s.add_box("/base", color=(90, 90, 100), dimensions=(1.9, 1.9, 0.04), position=(0.0, 0.0, 0.02))
        rail_z = g.wheel_height - g.ball_radius - 0.09
        mid = 0.5 * (g.stage_min + g.stage_max)
        self.carriages: list[viser.BoxHandle] = []
        self.wheels: list[viser.FrameHandle] = []
        for i in range(3):
            s.add_box(
                f"/rail{i}",
                color=(70, 70, 80),
                dimensions=(g.stage_max - g.stage_min + 0.16, 0.06, 0.04),
                position=tuple(g.stage_dirs[i] * mid + np.array([0.0, 0.0, rail_z])),
                wxyz=tuple(g.rail_wxyz[i]),
            )
            self.carriages.append(s.add_box(f"/carriage{i}", color=GREY, dimensions=(0.14, 0.14, 0.06), wxyz=tuple(g.rail_wxyz[i])))
            frame = s.add_frame(f"/wheel{i}", show_axes=False)
            s.add_icosphere(f"/wheel{i}/ball", radius=g.ball_radius, color=(200, 120, 40), subdivisions=2)
            perp = np.cross(g.drive_axes[i], np.array([0.0, 0.0, 1.0]))
            perp /= np.linalg.norm(perp)
            s.add_box(f"/wheel{i}/stripe", color=(30, 30, 30), dimensions=(0.05, 0.05, 0.05), position=tuple(perp * g.ball_radius))
            self.wheels.append(frame)
        self.cockpit = s.add_frame("/cockpit", show_axes=True, axes_length=0.6, axes_radius=0.012)
        s.add_icosphere("/cockpit/sphere", radius=g.sphere_radius, color=(120, 170, 230), opacity=0.25, subdivisions=3, cast_shadow=False)
        s.add_box("/cockpit/seat", color=(60, 60, 60), dimensions=(0.45, 0.45, 0.08), position=(0.0, 0.0, -0.35))
        s.add_box("/cockpit/pilot", color=(230, 180, 60), dimensions=(0.25, 0.35, 0.55), position=(-0.05, 0.0, -0.05))
        self.ghost = s.add_frame("/reference", show_axes=True, axes_length=0.45, axes_radius=0.006)
        s.add_icosphere("/reference/sphere", radius=g.sphere_radius * 1.005, color=(200, 200, 200), wireframe=True, opacity=0.15, subdivisions=2)
        self.aircraft = s.add_frame("/aircraft", show_axes=True, axes_length=0.75, axes_radius=0.005, visible=False)
        self.trail_actual = s.add_line_segments("/trail/actual", points=np.zeros((1, 2, 3)), colors=BLUE, thickness=0.006)
        self.trail_ref = s.add_line_segments("/trail/reference", points=np.zeros((1, 2, 3)), colors=GREEN, thickness=0.004)

    def draw(self, row: dict[str, float], k: int) -> ScenePose:
        """Pose the nodes for `row`, row k of the run (the trails end there); the caller batches
        the updates (`server.atomic`)."""
        pose = scene_pose(row, self.geo)
        lo = max(0, k - int(TRAIL_S * self._run.rate_hz))
        self.cockpit.position = pose.cockpit_position
        self.cockpit.wxyz = pose.cockpit_wxyz
        self.ghost.position = pose.reference_position
        self.ghost.wxyz = pose.reference_wxyz
        aircraft = np.array([row[c] for c in CUE_QUAT])
        norm = float(np.linalg.norm(aircraft))
        self.aircraft.visible = bool(np.isfinite(norm) and norm > 0.5)  # no aircraft for scenarios and the neutral pose
        if self.aircraft.visible:
            self.aircraft.position = pose.reference_position
            self.aircraft.wxyz = aircraft / norm
        for i in range(3):
            self.carriages[i].position = pose.carriage_positions[i]
            self.carriages[i].color = RED if pose.stage_flagged[i] else GREY
            self.wheels[i].position = pose.wheel_positions[i]
            self.wheels[i].wxyz = pose.wheel_wxyz[i]
        if k - lo >= 1:
            self.trail_actual.points = self._trail(lo, k, _POS_AT, _QUAT_AT)
            self.trail_ref.points = self._trail(lo, k, _REF_POS_AT, _REF_QUAT_AT)
        return pose

    def _trail(self, lo: int, hi: int, pos_at: list[int], quat_at: list[int]) -> np.ndarray:
        """Segments joining successive positions of the point ahead of the pilot, rows lo..hi
        (positions and quaternions at the column indices given)."""
        rows = self._run.table[lo : hi + 1]
        pts = ahead_points(rows[:, pos_at], rows[:, quat_at], self.geo)
        return np.stack([pts[:-1], pts[1:]], axis=1)
