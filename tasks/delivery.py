"""``delivery`` (paper: carry a box, search for a trolley, navigate across the room, place the box on it).

Layout (seeded): a 6 x 6 m walled room centred on the origin; the robot starts anywhere in it with any yaw; the
box waits on a stand 0.75 m in front of the robot's start; the trolley stands at a random place and yaw at least
1.5 m from the start, usually out of the head camera's initial view.

The trolley is a **rigid proxy** (a mocap table, 0.6 x 0.45 m top at 0.65 m with a 3 cm lip): its wheels are not
simulated and it does not roll. The box is a rigid 30 x 24 x 20 cm, 1 kg free body.

Success: the box rests on the trolley top (centre inside the top, bottom within 3 cm of it), is still, and the
robot has let go (both TCPs at least 3 cm outside the box).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.geometry import make_T, pose7_to_T
from tasks.hands import Hands, clear_back
from tasks.navigation import PathCache, Rect, base_clear, route
from tasks.plan import HandEyePlan, Limits, PlanBuilder, start_keyframe
from tasks.pose2 import Pose2, wrap
from tasks.scene_state import ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, SceneState, Verdict

NAME = "delivery"
ROOM_HALF = 3.0
WALL_H = 1.2
WALL_T = 0.05
BOX_HALF = (0.15, 0.18, 0.10)
BOX_MASS = 1.0
STAND_HALF = (0.15, 0.15)
STAND_H = 0.62
TROLLEY_HALF = (0.3, 0.225)
TROLLEY_H = 0.65
LIP = 0.03
START_MARGIN = 1.1  # keeps the box stand (0.75 m ahead of the robot) inside the room
MIN_TROLLEY_DIST = 1.5  # from the robot's start
MIN_STAND_DIST = 1.0  # from the box stand
STAND_AHEAD = 0.75
#: Flaps on the box's top face: centre (box frame, |y|) and half extents (x, y, z).
FLAP_Y = 0.16  # the hands' separation in the start posture: the arms stay at their nominal posture
FLAP_HALF = (0.05, 0.008, 0.025)
FLAP_MASS = 0.02
TIMEOUT_S = 120.0


@dataclass(frozen=True)
class DeliveryLayout:
    start: Pose2
    stand: Pose2
    box: Pose2
    trolley: Pose2

    @property
    def box_z(self) -> float:
        return STAND_H + BOX_HALF[2] + 0.001


def sample_layout(rng: np.random.Generator) -> DeliveryLayout:
    lim = ROOM_HALF - START_MARGIN
    start = Pose2(rng.uniform(-lim, lim), rng.uniform(-lim, lim), rng.uniform(-np.pi, np.pi))
    sxy = start.point(STAND_AHEAD, 0.0)
    sx, sy = float(sxy[0]), float(sxy[1])
    for _ in range(1000):
        tx, ty = rng.uniform(-ROOM_HALF + 0.6, ROOM_HALF - 0.6, size=2)
        if np.hypot(tx - start.x, ty - start.y) >= MIN_TROLLEY_DIST and np.hypot(tx - sx, ty - sy) >= MIN_STAND_DIST:
            break
    trolley = Pose2(float(tx), float(ty), rng.uniform(-np.pi, np.pi))
    box = Pose2(sx, sy, start.yaw + rng.uniform(-0.2, 0.2))
    return DeliveryLayout(start, Pose2(sx, sy, start.yaw), box, trolley)


MIN_HAND_CLEARANCE = 0.03


def success(state: SceneState) -> Verdict:
    box = state.pose("box")
    local = np.linalg.inv(pose7_to_T(state.pose("trolley"))) @ np.append(box[:3], 1.0)
    gap = local[2] - BOX_HALF[2] - TROLLEY_H
    speed = state.speeds.get("box", 0.0)
    on_top = abs(local[0]) < TROLLEY_HALF[0] and abs(local[1]) < TROLLEY_HALF[1] and -0.01 < gap < 0.03
    T_box_inv = np.linalg.inv(pose7_to_T(box))
    clearance = 9.99
    for tcp in (ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT):
        if tcp in state.poses:
            p = (T_box_inv @ np.append(state.pose(tcp)[:3], 1.0))[:3]
            clearance = min(clearance, float(np.linalg.norm(np.maximum(np.abs(p) - np.array(BOX_HALF), 0.0))))
    return Verdict(
        bool(on_top and speed < 0.05 and clearance >= MIN_HAND_CLEARANCE),
        {
            "box_trolley_dx": float(local[0]),
            "box_trolley_dy": float(local[1]),
            "box_gap": float(gap),
            "box_speed": speed,
            "hand_clearance": clearance,
        },
    )


# --------------------------------------------------------------------------------------------- expert

PINCH_DEPTH = 0.025
OPEN_W, CLOSED_W = 0.075, 0.0
LIFT = 0.12  # the box's bottom 6 cm over the trolley's lip
MARGIN = 0.1
MARGIN_GRASP = 0.06
TROLLEY_CLEARANCE = 0.05  # the base keeps this from the trolley while placing (its hands reach over it)
BACK_OFF = 0.4
PLACE_CLEAR = 0.005  # the box's bottom this far above the trolley top when released
PLACE_ABOVE = 0.08  # lowered onto the top from this high (clears the lip)
PLACE_MAX_SKEW = 0.25  # rad: approach within this of one of the trolley's axes
#: The box centre may sit this far from the trolley's centre along each trolley axis (inside the lip).
PLACE_SLACK = 0.03


def _obstacles(stand: Pose2, trolley: Pose2) -> list[Rect]:
    t, r = WALL_T, ROOM_HALF
    walls = [
        Rect(Pose2(r + t, 0.0, 0.0), t, r + 2 * t),
        Rect(Pose2(-r - t, 0.0, 0.0), t, r + 2 * t),
        Rect(Pose2(0.0, r + t, 0.0), r, t),
        Rect(Pose2(0.0, -r - t, 0.0), r, t),
    ]
    return [
        *walls,
        Rect(stand, STAND_HALF[0], STAND_HALF[1]),
        Rect(trolley, TROLLEY_HALF[0] + 0.01, TROLLEY_HALF[1] + 0.01, TROLLEY_CLEARANCE),
    ]


#: Carrying a 1 kg box by its flaps: gentler than the default limits (at 0.3 m/s and 0.45 rad/s the base's yaw
#: rate oscillated at ~2.5 Hz, +-0.25 rad/s, while sliding diagonally with the box, and shook a flap loose).
LIMITS = Limits(base_mps=0.2, base_radps=0.35)


def expert_plan(initial: SceneState, t0_ns: int, limits: Limits | None = None) -> HandEyePlan:
    """The whole episode's hand-eye motion from the scene as it was at the episode's start."""
    lim = limits or LIMITS
    start = start_keyframe(initial, OPEN_W + 0.02)
    stand = Pose2.from_pose7(initial.pose("stand"))
    trolley = Pose2.from_pose7(initial.pose("trolley"))
    box_pose = initial.pose("box")
    box = Pose2.from_pose7(box_pose)
    obstacles = _obstacles(stand, trolley)
    hands = Hands(start.left, start.right)
    b = PlanBuilder(t0_ns, start, lim)

    # Grasp: the flaps' midpoint, yawed like the box (its flaps run along its x axis).
    top = float(box_pose[2]) + BOX_HALF[2]
    flaps = [box.point(0.0, sy * FLAP_Y) for sy in (1.0, -1.0)]
    z_pinch = top + 2 * FLAP_HALF[2] - PINCH_DEPTH
    mid = 0.5 * (flaps[0] + flaps[1])
    grasp_base = clear_back(hands.base_for(mid, box.yaw), obstacles, MARGIN_GRASP)
    pinch_l = make_T(hands.R_left(box.yaw), np.array([*flaps[0], z_pinch]))
    pinch_r = make_T(hands.R_right(box.yaw), np.array([*flaps[1], z_pinch]))

    def above(T: np.ndarray, d: float) -> np.ndarray:
        out = T.copy()
        out[:3, 3] += d * T[:3, 2]
        return out

    box_centre = np.array([box.x, box.y, float(box_pose[2])])
    b.move("approach", base=grasp_base, look_at=box_centre)
    b.move("approach", world_left=above(pinch_l, 0.12), world_right=above(pinch_r, 0.12), widths=(OPEN_W, OPEN_W))
    b.move("grasp", world_left=pinch_l, world_right=pinch_r)
    b.move("grasp", widths=(CLOSED_W, CLOSED_W), min_s=0.6)
    b.hold("grasp", 0.3)
    lift_l, lift_r = b.last.left.copy(), b.last.right.copy()
    lift_l[2, 3] += LIFT
    lift_r[2, 3] += LIFT
    b.move("lift", left=lift_l, right=lift_r)

    # Carry: look for the trolley while backing away, then drive there.
    trolley_top = np.array([trolley.x, trolley.y, TROLLEY_H])
    b.move("search", look_at=trolley_top, min_s=0.8)
    back = back_off(grasp_base, obstacles, MARGIN_GRASP, BACK_OFF)
    b.move("carry", base=back)
    rel_box = grasp_base.inv_T() @ np.append(box_centre, 1.0)  # the box centre in the base frame
    cache: PathCache = {}
    place_base = _place_base(trolley, back, obstacles, float(rel_box[0]), float(rel_box[1]), cache)
    for p in route(back, place_base, obstacles, MARGIN, cache)[1:]:
        b.move("carry", base=p)

    # Place: over the top (clearing the lip), down onto it, open, retreat.
    drop = TROLLEY_H + PLACE_CLEAR - (float(box_pose[2]) - BOX_HALF[2])  # z change of the box: stand -> trolley
    over_l, over_r = pinch_l.copy(), pinch_r.copy()
    low_l, low_r = grasp_base.inv_T() @ pinch_l, grasp_base.inv_T() @ pinch_r
    low_l[2, 3] += drop
    low_r[2, 3] += drop
    over_l, over_r = low_l.copy(), low_r.copy()
    over_l[2, 3] += PLACE_ABOVE
    over_r[2, 3] += PLACE_ABOVE
    b.move("place", left=over_l, right=over_r, look_at=trolley_top)
    b.move("place", left=low_l, right=low_r)
    b.hold("place", 0.3)
    b.move("release", widths=(OPEN_W, OPEN_W), min_s=0.5)
    b.hold("release", 0.5)
    up_l, up_r = low_l.copy(), low_r.copy()
    up_l[:3, 3] += 0.12 * low_l[:3, 2]
    up_r[:3, 3] += 0.12 * low_r[:3, 2]
    b.move("retreat", left=up_l, right=up_r)
    retreat = place_base.compose(Pose2(-0.25, 0.0, 0.0))
    if base_clear(retreat, obstacles, MARGIN):
        b.move("retreat", base=retreat, left=hands.left, right=hands.right)
    return b.build()


def _place_base(
    trolley: Pose2, frm: Pose2, obstacles: list[Rect], box_x: float, box_y: float, cache: PathCache
) -> Pose2:
    """A base pose holding the box centre (``box_x``, ``box_y`` in the base frame) over the trolley's top, facing
    one of its four sides (within PLACE_MAX_SKEW), the box as near the centre as the base's clearance allows
    (at most PLACE_SLACK from the lip), clear of everything and reachable on a clear route from ``frm``; the
    first such in order of travel and turning."""
    lip = 0.01
    candidates = []
    for k in range(4):
        inner = (TROLLEY_HALF[0] - lip) if k % 2 == 0 else (TROLLEY_HALF[1] - lip)
        max_shift = inner - BOX_HALF[0] - PLACE_SLACK
        for skew in np.linspace(-PLACE_MAX_SKEW, PLACE_MAX_SKEW, 5):
            a = trolley.yaw + k * math.pi / 2 + float(skew)
            c, s = math.cos(a), math.sin(a)
            for shift in np.arange(0.0, max_shift + 1e-9, 0.01):
                x = box_x + float(shift)  # the box sits ``shift`` short of the centre, toward the robot
                pose = Pose2(trolley.x - (c * x - s * box_y), trolley.y - (s * x + c * box_y), wrap(a))
                if base_clear(pose, obstacles, MARGIN):
                    cost = math.hypot(pose.x - frm.x, pose.y - frm.y) + 0.5 * abs(wrap(a - frm.yaw)) + abs(float(skew))
                    candidates.append((cost, pose))
                    break
    for _, pose in sorted(candidates):
        try:
            route(frm, pose, obstacles, MARGIN, cache)
        except ValueError:
            continue
        return pose
    raise ValueError(f"no clear place pose around the trolley at {trolley}")


def back_off(base: Pose2, obstacles: list[Rect], margin: float, max_m: float) -> Pose2:
    """``base`` moved straight back as far as ``max_m`` while its footprint stays clear."""
    best = base
    for k in range(1, round(max_m / 0.02) + 1):
        p = base.compose(Pose2(-0.02 * k, 0.0, 0.0))
        if not base_clear(p, obstacles, margin):
            break
        best = p
    return best
