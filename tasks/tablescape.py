"""``tablescape`` (paper: grasp two edges of a folded mat, lift it, move forward to unfold it, lay it flat on the
table, retract the hands).

Layout (seeded): a 0.9 x 1.4 m table 0.75 m high in front of the robot, and a mat folded in half on its near half,
fold line away from the robot; position and yaw of table, mat and robot are randomised.

The mat is an **articulated rigid proxy**: two panels joined by a hinge along the fold line (``mat_fold``: pi =
folded, the top panel resting on the bottom one; 0 = unfolded, both flat). A flex plate does not keep real time
here; the hinge keeps the task's phases (grasp the top panel's free edge, lift, unfold forward, lay flat).

Success: unfolded (fold angle < 10 deg), both panels flat (tilt < 5 deg) and resting on the table top (within
1.5 cm), the whole mat over the table, and both TCPs at least 8 cm from the mat.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.geometry import pose7_to_T
from tasks.pose2 import Pose2
from tasks.scene_state import ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, SceneState, Verdict

NAME = "tablescape"
TABLE_HALF = (0.45, 0.7)
TABLE_H = 0.75
PANEL_HALF = (0.15, 0.25, 0.004)
PANEL_MASS = 0.15
MAX_FOLD_RAD = np.deg2rad(10.0)
MAX_TILT_RAD = np.deg2rad(5.0)
MAX_REST_GAP = 0.015
MIN_HAND_CLEARANCE = 0.08
TIMEOUT_S = 60.0


@dataclass(frozen=True)
class TablescapeLayout:
    table: Pose2
    mat: Pose2  # panel A (the bottom one)
    start: Pose2

    @property
    def mat_z(self) -> float:
        return TABLE_H + PANEL_HALF[2] + 0.0005


def sample_layout(rng: np.random.Generator) -> TablescapeLayout:
    tx = 0.35 + 0.2 + TABLE_HALF[0] + rng.uniform(0.0, 0.15)
    table = Pose2(tx, rng.uniform(-0.15, 0.15), rng.uniform(-0.05, 0.05))
    # Panel A on the table's near half (the unfolded mat then fits on the table).
    near = -TABLE_HALF[0] + PANEL_HALF[0] + rng.uniform(0.05, 0.12)
    xy = table.point(near, rng.uniform(-0.2, 0.2))
    mat = Pose2(float(xy[0]), float(xy[1]), table.yaw + rng.uniform(-0.15, 0.15))
    start = Pose2(rng.uniform(-0.15, 0.0), rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1))
    return TablescapeLayout(table, mat, start)


def panels(state: SceneState) -> list[tuple[np.ndarray, np.ndarray]]:
    """(centre, rotation) of panel A (body ``mat``) and panel B (body ``mat_top``, hinged at A's far top edge)."""
    out = []
    for name, offset in (("mat", (0.0, 0.0, 0.0)), ("mat_top", (PANEL_HALF[0], 0.0, -PANEL_HALF[2]))):
        T = pose7_to_T(state.pose(name))
        out.append((T[:3, 3] + T[:3, :3] @ np.array(offset), T[:3, :3]))
    return out


def success(state: SceneState) -> Verdict:
    fold = state.joint("mat_fold")
    tilts, gaps, corners = [], [], []
    for centre, R in panels(state):
        tilts.append(float(np.arccos(np.clip(abs(R[2, 2]), -1.0, 1.0))))
        gaps.append(float(centre[2] - PANEL_HALF[2] - TABLE_H))
        for sx in (-1, 1):
            for sy in (-1, 1):
                corners.append(centre + R @ np.array([sx * PANEL_HALF[0], sy * PANEL_HALF[1], 0.0]))
    T_table_inv = np.linalg.inv(pose7_to_T(state.pose("table")))
    local = [T_table_inv @ np.append(c, 1.0) for c in corners]
    on_table = all(abs(p[0]) <= TABLE_HALF[0] and abs(p[1]) <= TABLE_HALF[1] for p in local)
    clearance = min(hand_clearance(state, state.pose(s)[:3]) for s in (ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT))
    flat = fold < MAX_FOLD_RAD and max(tilts) < MAX_TILT_RAD
    resting = max(abs(g) for g in gaps) < MAX_REST_GAP
    ok = flat and resting and on_table and clearance >= MIN_HAND_CLEARANCE
    return Verdict(
        bool(ok),
        {
            "fold_deg": float(np.rad2deg(fold)),
            "max_tilt_deg": float(np.rad2deg(max(tilts))),
            "max_rest_gap": float(max(abs(g) for g in gaps)),
            "on_table": float(on_table),
            "hand_clearance": float(clearance),
        },
    )


def hand_clearance(state: SceneState, p: np.ndarray) -> float:
    """Distance from a point to the nearest point of either panel (boxes)."""
    best = np.inf
    for centre, R in panels(state):
        d = np.maximum(np.abs(R.T @ (p - centre)) - np.array(PANEL_HALF), 0.0)
        best = min(best, float(np.linalg.norm(d)))
    return best
