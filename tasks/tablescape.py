"""``tablescape`` (paper: grasp two edges of a folded mat, lift it, move forward to unfold it, lay it flat on the
table, retract the hands).

Layout (seeded): a 0.9 x 1.4 m table 0.75 m high in front of the robot, and a 40 x 50 cm mat folded in half at
the table's near edge, fold line away from the robot; position and yaw of table, mat and robot are randomised.

The mat is an **articulated rigid proxy**: two 20 x 50 x 0.8 cm panels joined by a hinge along the fold line
(``mat_fold``: pi = folded, the top panel resting on the bottom one; 0 = unfolded, both flat), with two knobs
(2.2 cm spheres on short stems) on the top panel's free edge, 16 cm either side of its centre, 5 cm out: a
parallel gripper cannot pinch the edge of a thin rigid panel lying on a table (a cloth mat bends under the
fingers), and a pinched sphere pivots freely about the fingers' axis, the hinge's axis, as a cloth edge does in
a human's pinch. A flex plate does not keep real time here; the hinge keeps the task's phases (grasp the top
panel's free edge, lift, unfold forward, lay flat). The mat is smaller than the paper's so the unfolding arc stays
within the arms' reach from a base that keeps clear of the table.

Success: unfolded (fold angle < 10 deg), both panels flat (tilt < 5 deg) and resting on the table top (within
1.5 cm), the whole mat over the table, and both TCPs at least 8 cm from the mat.

Expert (start posture ``reach``: fingers open sideways): pinch both knobs, lift them on the arc about the fold
line to just past upright, let go (the panel falls open and lies flat), retract the hands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.geometry import make_T, pose7_to_T
from tasks.hands import Hands, clear_back
from tasks.navigation import Rect, path_clear
from tasks.plan import HandEyePlan, Limits, PlanBuilder, start_keyframe
from tasks.pose2 import Pose2, wrap
from tasks.scene_state import ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, SceneState, Verdict

NAME = "tablescape"
TABLE_HALF = (0.45, 0.7)
TABLE_H = 0.75
PANEL_HALF = (0.1, 0.25, 0.004)
PANEL_MASS = 0.1
#: The bottom panel is heavier (a rubber-backed layer): lifting the top panel's edge must not drag it along.
BOTTOM_PANEL_MASS = 0.4
#: Knobs on the top panel's free edge: sphere radius, offset out of the edge, |y| (panel frame).
KNOB_R = 0.011
KNOB_OUT = 0.05
KNOB_Y = 0.16
KNOB_MASS = 0.005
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
    # Panel A at the table's near edge (its near edge 2-3 cm in: the knobs hang over the edge).
    near = -TABLE_HALF[0] + PANEL_HALF[0] + rng.uniform(0.02, 0.03)
    xy = table.point(near, rng.uniform(-0.2, 0.2))
    mat = Pose2(float(xy[0]), float(xy[1]), table.yaw + rng.uniform(-0.06, 0.06))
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


# --------------------------------------------------------------------------------------------- expert

PINCH_BELOW = 0.006  # the TCP (between the fingertips) this far below the knob's centre
OPEN_W, CLOSED_W = 0.06, 0.0
MARGIN_GRASP = 0.06
#: The knobs ride on the arc about the fold line to this angle from their start (rad; 90 deg = upright).
RELEASE_ANGLE = math.radians(115.0)
ARC_STEPS = 6


#: A base displacement with at most this sideways component (m, in the start base's frame) is driven directly.
APPROACH_MAX_SLIDE = 0.03
#: A displacement that would need a larger turn toward it (rad) is driven directly as well: a mostly sideways
#: displacement (little forward travel) is shorter to slide than to turn for.
APPROACH_MAX_TURN = math.radians(60.0)


def _approach_legs(start: Pose2, goal: Pose2, obstacles: list[Rect]) -> list[Pose2]:
    """The approach as a human walks it: turn toward the grasp pose, drive straight (forward or backward,
    whichever turns less), turn to the grasp yaw. Driven directly (one segment that slides and drives at once),
    the tablescape WBC's base (current-posture weights 5000, CoM-over-base coupling mostly forward) follows the
    forward part but leaves most of the sideways part to the arms: for seed 7 (14 cm forward, 10 cm sideways)
    the base ended 8 cm beside the plan, the hands' targets 5.5 cm inward of their nominal offsets, the left
    upper arm at the chest proxy's d_safe, and the collision guard slowed the arms through the grasp descent
    (28 mm tracking p95). With the turn first the drive leg carries the base all the way (the WBC realises
    little of the turns themselves; the arms take them). Direct when the slide is small, when the turn would be
    large (a mostly sideways move) or when a leg is not clear of the table."""
    d = start.local(goal.x, goal.y)
    if abs(float(d[1])) <= APPROACH_MAX_SLIDE:
        return [goal]
    heading = math.atan2(goal.y - start.y, goal.x - start.x)
    if abs(wrap(heading - start.yaw)) > math.pi / 2:
        heading = wrap(heading + math.pi)  # drive backward
    if abs(wrap(heading - start.yaw)) > APPROACH_MAX_TURN:
        return [goal]
    legs = [Pose2(start.x, start.y, heading), Pose2(goal.x, goal.y, heading), goal]
    if all(path_clear(a, b, obstacles, MARGIN_GRASP) for a, b in zip([start, *legs[:-1]], legs, strict=True)):
        return legs
    return [goal]


def expert_plan(initial: SceneState, t0_ns: int, limits: Limits | None = None) -> HandEyePlan:
    """The whole episode's hand-eye motion from the scene as it was at the episode's start."""
    lim = limits or Limits()
    start = start_keyframe(initial, OPEN_W + 0.03)
    table = Pose2.from_pose7(initial.pose("table"))
    T_a = pose7_to_T(initial.pose("mat"))  # panel A, folded: B lies on it, B's free edge over A's near edge
    mat = Pose2.from_pose7(initial.pose("mat"))
    hands = Hands(start.left, start.right)
    b = PlanBuilder(t0_ns, start, lim)
    obstacles = [Rect(table, TABLE_HALF[0], TABLE_HALF[1])]

    # The knobs (panel A's frame: B folded over A, the knobs out beyond A's near edge at B's mid-plane).
    t = PANEL_HALF[2]
    # folded, B's mid-plane lies 2t above A's centre; the hinge is on A's top at its far edge
    knobs = [T_a[:3, 3] + T_a[:3, :3] @ np.array([-PANEL_HALF[0] - KNOB_OUT, sy * KNOB_Y, 2 * t]) for sy in (1, -1)]
    hinge = T_a[:3, 3] + T_a[:3, :3] @ np.array([PANEL_HALF[0], 0.0, t])
    mid = 0.5 * (knobs[0] + knobs[1])
    grasp_base = clear_back(hands.base_for(mid[:2], mat.yaw), obstacles, MARGIN_GRASP)
    R_l, R_r = hands.R_left(mat.yaw), hands.R_right(mat.yaw)

    def tcp(knob: np.ndarray, R: np.ndarray) -> np.ndarray:
        return make_T(R, knob - np.array([0.0, 0.0, PINCH_BELOW]))

    def above(T: np.ndarray, d: float) -> np.ndarray:
        out = T.copy()
        out[:3, 3] += d * T[:3, 2]
        return out

    for leg in _approach_legs(b.last.base, grasp_base, obstacles):
        b.move("approach", base=leg, look_at=mid)
    grip_l, grip_r = tcp(knobs[0], R_l), tcp(knobs[1], R_r)
    b.move("approach", world_left=above(grip_l, 0.1), world_right=above(grip_r, 0.1), widths=(OPEN_W, OPEN_W))
    b.move("grasp", world_left=grip_l, world_right=grip_r)
    b.move("grasp", widths=(CLOSED_W, CLOSED_W), min_s=0.6)
    b.hold("grasp", 0.3)

    # Unfold: the knobs on the arc about the fold line (in the vertical plane through the mat's x axis).
    fwd = T_a[:3, 0]
    up = np.array([0.0, 0.0, 1.0])
    look = hinge + 0.05 * up + 0.2 * fwd  # where the panel will land
    for k in range(1, ARC_STEPS + 1):
        a = RELEASE_ANGLE * k / ARC_STEPS
        pts = []
        for knob in knobs:
            rel = knob - hinge
            r_fwd, r_up = float(rel @ fwd), float(rel @ up)
            rad = math.hypot(r_fwd, r_up)
            phi = math.atan2(r_up, r_fwd) - a  # the knob turns about the hinge toward +up, then forward
            pts.append(knob + (rad * math.cos(phi) - r_fwd) * fwd + (rad * math.sin(phi) - r_up) * up)
        # the base follows the hands as far as the table lets it (the arms take the rest)
        base_k = clear_back(hands.base_for(0.5 * (pts[0] + pts[1])[:2], mat.yaw), obstacles, MARGIN_GRASP)
        b.move("unfold", base=base_k, world_left=tcp(pts[0], R_l), world_right=tcp(pts[1], R_r), look_at=look)
    b.move("release", widths=(OPEN_W + 0.03, OPEN_W + 0.03), min_s=0.4)
    # Retract: up and back, clear of the falling panel, then the start posture.
    up_l, up_r = b.last.left.copy(), b.last.right.copy()
    for T in (up_l, up_r):
        T[:3, 3] += np.array([-0.1, 0.0, 0.08])
    b.move("retract", left=up_l, right=up_r)
    b.move("retract", left=hands.left, right=hands.right, base=b.last.base.compose(Pose2(-0.2, 0.0, 0.0)))
    return b.build()
