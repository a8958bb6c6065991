"""``tablescape`` (paper: grasp two edges of a folded mat, lift it, move forward to unfold it, lay it flat on the
table, retract the hands).

Layout (seeded): a 0.9 x 1.4 m table 0.75 m high in front of the robot, and a 60 x 50 cm mat folded in half on
its near half, fold line away from the robot; position and yaw of table, mat and robot are randomised.

The mat is an **articulated rigid proxy**: two 30 x 50 x 0.8 cm panels joined by a hinge along the fold line
(``mat_fold``: pi = folded, the top panel resting on the bottom one; 0 = unfolded, both flat). A flex plate does
not keep real time here; the hinge keeps the task's phases (grasp the top panel's free edge, lift, unfold
forward, lay flat).

Success: unfolded (fold angle < 10 deg), both panels flat (tilt < 5 deg) and resting on the table top
(within 1.5 cm), the whole mat over the table, and both TCPs at least 8 cm from the mat.
"""

from __future__ import annotations

import mujoco
import numpy as np

from services.sim.scenes.base import (
    Evaluation,
    Scene,
    StartPose,
    add_box,
    add_table,
    body_id,
    free_qpos,
    material,
    mocap_id,
    set_free,
    set_mocap,
    to_local,
)

TABLE_HALF = (0.45, 0.7)
TABLE_H = 0.75
PANEL_HALF = (0.15, 0.25, 0.004)
MAX_FOLD_RAD = np.deg2rad(10.0)
MAX_TILT_RAD = np.deg2rad(5.0)
MAX_REST_GAP = 0.015
MIN_HAND_CLEARANCE = 0.08


class TablescapeScene(Scene):
    name = "tablescape"

    def build(self, spec: mujoco.MjSpec) -> None:
        wood = material(spec, "tablescape_wood", (0.6, 0.45, 0.3, 1.0), checker=True)
        mat_a = material(spec, "tablescape_mat", (0.75, 0.15, 0.15, 1.0), checker=True)
        add_table(spec, "table", TABLE_HALF, TABLE_H, wood)
        hx, _, t = PANEL_HALF
        a = spec.worldbody.add_body()
        a.name = "mat"
        a.add_freejoint().name = "mat_free"
        add_box(a, "mat_panel_a", PANEL_HALF, (0, 0, 0), mat_a, mass=0.15, friction=1.0)
        b = a.add_body()
        b.name = "mat_top"
        b.pos = np.array([hx, 0.0, t])  # the hinge: far edge of panel A, on its top surface
        j = b.add_joint()
        j.name = "mat_fold"
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = np.array([0.0, -1.0, 0.0])  # q > 0 lifts the panel up and over toward -x
        j.range = np.array([0.0, np.pi])
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.damping = np.array([0.05, 0.0, 0.0])
        j.armature = 0.0
        add_box(b, "mat_panel_b", PANEL_HALF, (hx, 0.0, -t), mat_a, mass=0.15, friction=1.0)

    def bind(self, model: mujoco.MjModel) -> None:
        self._table = mocap_id(model, "table")
        self._mat = free_qpos(model, "mat")
        fold = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "mat_fold")
        self._fold = int(model.jnt_qposadr[fold])
        self._panel_a = body_id(model, "mat")
        self._panel_b = body_id(model, "mat_top")
        self._tcp = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in ("tcp_left", "tcp_right")]

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        tx = 0.35 + 0.2 + TABLE_HALF[0] + rng.uniform(0.0, 0.15)
        ty = rng.uniform(-0.15, 0.15)
        tyaw = rng.uniform(-0.05, 0.05)
        set_mocap(data, self._table, (tx, ty, 0.0), tyaw)
        # Panel A on the table's near half (the unfolded mat then fits on the table).
        near = -TABLE_HALF[0] + PANEL_HALF[0] + rng.uniform(0.05, 0.12)
        lat = rng.uniform(-0.2, 0.2)
        c, s = np.cos(tyaw), np.sin(tyaw)
        pos = (tx + c * near - s * lat, ty + s * near + c * lat, TABLE_H + PANEL_HALF[2] + 0.0005)
        set_free(data, self._mat, pos, tyaw + rng.uniform(-0.15, 0.15))
        data.qpos[self._fold] = np.pi
        return StartPose(rng.uniform(-0.15, 0.0), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1))

    def fold_angle(self, data: mujoco.MjData) -> float:
        return float(data.qpos[self._fold])

    def evaluate(self, model: mujoco.MjModel, data: mujoco.MjData) -> Evaluation:
        fold = self.fold_angle(data)
        top_z = TABLE_H
        tilts, gaps = [], []
        corners = []
        for centre, R in self._panels(data):
            tilts.append(float(np.arccos(np.clip(abs(R[2, 2]), -1.0, 1.0))))
            gaps.append(float(centre[2] - PANEL_HALF[2] - top_z))
            for sx in (-1, 1):
                for sy in (-1, 1):
                    corners.append(centre + R @ np.array([sx * PANEL_HALF[0], sy * PANEL_HALF[1], 0.0]))
        on_table = all(
            abs(p[0]) <= TABLE_HALF[0] and abs(p[1]) <= TABLE_HALF[1]
            for p in (to_local(c, data.mocap_pos[self._table], data.mocap_quat[self._table]) for c in corners)
        )
        clearance = min(self._hand_clearance(data, s) for s in self._tcp)
        flat = fold < MAX_FOLD_RAD and max(tilts) < MAX_TILT_RAD
        resting = max(abs(g) for g in gaps) < MAX_REST_GAP
        success = flat and resting and on_table and clearance >= MIN_HAND_CLEARANCE
        return Evaluation(
            bool(success),
            {
                "fold_deg": float(np.rad2deg(fold)),
                "max_tilt_deg": float(np.rad2deg(max(tilts))),
                "max_rest_gap": float(max(abs(g) for g in gaps)),
                "on_table": float(on_table),
                "hand_clearance": float(clearance),
            },
        )

    def _panels(self, data: mujoco.MjData) -> list[tuple[np.ndarray, np.ndarray]]:
        """(centre, rotation) of panel A and panel B in the world."""
        out = []
        for b, offset in ((self._panel_a, (0.0, 0.0, 0.0)), (self._panel_b, (PANEL_HALF[0], 0.0, -PANEL_HALF[2]))):
            R = data.xmat[b].reshape(3, 3).copy()
            out.append((data.xpos[b] + R @ np.array(offset), R))
        return out

    def _hand_clearance(self, data: mujoco.MjData, site: int) -> float:
        """Distance from a TCP to the nearest point of either panel (boxes)."""
        p = data.site_xpos[site]
        best = np.inf
        for centre, R in self._panels(data):
            local = R.T @ (p - centre)
            d = np.maximum(np.abs(local) - np.array(PANEL_HALF), 0.0)
            best = min(best, float(np.linalg.norm(d)))
        return best
