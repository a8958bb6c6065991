"""``laundry`` (paper: approach a table, grasp a cloth with both hands, find the bin, navigate, drop it in).

Layout (seeded): a table in front of the robot (0.75 m high), a cloth on it near the robot's edge, and an open bin
lower than the table (0.35 m) to the robot's left or right, out of the head camera's initial view. The robot
starts near the origin facing +x.

The cloth is a **rigid proxy**: a 30 x 40 x 3 cm, 0.3 kg slab (a folded towel; x = depth, y = width) with two
pinch folds on top, 4 cm high, 1.6 cm thick and 10 cm long along its x axis, near its left and right edges (a
parallel gripper cannot pinch a flat rigid slab lying on a table; a real towel offers a fold). A MuJoCo flex
cloth plus contacts against the robot's hundreds of collision pieces does not keep real time on 2 cores.

Success: the cloth's centre is inside the bin's inner footprint and below its rim.

Expert (start posture ``reach``: fingers open sideways, approach tilted 35 deg forward from vertical): turn with
the cloth, reach both hands over the folds, descend, pinch, lift 15 cm; look at the bin while backing away; turn
and drive to a drop pose chosen clear of table and bin; lower the cloth over the bin, open, retreat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from common.geometry import make_T, pose7_to_T
from tasks.hands import Hands, clear_back
from tasks.navigation import PathCache, Rect, base_clear, route, route_cost
from tasks.plan import HandEyePlan, Limits, PlanBuilder, start_keyframe
from tasks.pose2 import Pose2, wrap
from tasks.scene_state import SceneState, Verdict

NAME = "laundry"
TABLE_HALF = (0.4, 0.6)
TABLE_H = 0.75
CLOTH_HALF = (0.15, 0.2, 0.015)
CLOTH_MASS = 0.3
#: Pinch folds on the cloth's top face: centres (cloth frame, x and |y|) and half extents (x, y, z).
FOLD_X = -0.09
FOLD_Y = 0.15
FOLD_HALF = (0.05, 0.008, 0.02)
BIN_INNER_HALF = (0.25, 0.2)
BIN_H = 0.35
BIN_WALL = 0.01
TIMEOUT_S = 90.0

OBJECTS = ("table", "bin", "cloth")


@dataclass(frozen=True)
class LaundryLayout:
    table: Pose2
    bin: Pose2
    cloth: Pose2
    start: Pose2

    @property
    def cloth_z(self) -> float:
        return TABLE_H + CLOTH_HALF[2] + 0.001


def sample_layout(rng: np.random.Generator) -> LaundryLayout:
    """A seeded layout. The cloth's centre lies 17-23 cm behind the table's near edge (the folds within reach)."""
    table_x = 0.35 + 0.2 + TABLE_HALF[0] + rng.uniform(0.0, 0.1)
    table_y = rng.uniform(-0.1, 0.1)
    table = Pose2(table_x, table_y, rng.uniform(-0.05, 0.05))
    side = float(rng.choice([-1.0, 1.0]))  # +1 = robot's left
    bin_ = Pose2(rng.uniform(-0.3, 0.6), side * rng.uniform(1.3, 1.8), rng.uniform(-0.5, 0.5))
    near = -TABLE_HALF[0] + CLOTH_HALF[0] + 0.02 + rng.uniform(0.0, 0.06)
    cloth_xy = table.point(near, rng.uniform(-0.15, 0.15))
    cloth = Pose2(float(cloth_xy[0]), float(cloth_xy[1]), table.yaw + rng.uniform(-0.3, 0.3))
    start = Pose2(rng.uniform(-0.1, 0.0), rng.uniform(-0.05, 0.05), rng.uniform(-0.1, 0.1))
    return LaundryLayout(table, bin_, cloth, start)


def success(state: SceneState) -> Verdict:
    cloth = state.pose("cloth")
    b = state.pose("bin")
    local = np.linalg.inv(pose7_to_T(b)) @ np.append(cloth[:3], 1.0)
    inside = abs(local[0]) < BIN_INNER_HALF[0] and abs(local[1]) < BIN_INNER_HALF[1]
    below_rim = 0.0 < local[2] < BIN_H
    return Verdict(
        bool(inside and below_rim),
        {"cloth_bin_dx": float(local[0]), "cloth_bin_dy": float(local[1]), "cloth_bin_dz": float(local[2])},
    )


# --------------------------------------------------------------------------------------------- expert

#: The grasp frame follows the cloth's yaw up to this far from the table's (the base turns with it).
GRASP_MAX_YAW = 0.25
#: The TCP (between the fingertips) sits this far below the fold's top when pinching.
PINCH_DEPTH = 0.025
#: The pinch's centre along the fold (cloth x): toward the fold's inner end, 1 cm + the finger pad's half width
#: (1.6 cm) inside it. The cloth's centre of mass lies 6.6 cm ahead of the pinch line instead of 9 cm at the
#: fold's middle (its gravity moment makes the pinch creep: the cloth tilts about the fingers' axis over a long
#: carry, ~0.3 rad in 50 s), and the pinch has 7.4 cm of fold behind it instead of 5 cm for the slide along the
#: fold that driving forward causes (seed 18 lost the left fold after 5 cm from the fold's middle).
PINCH_X = FOLD_X + FOLD_HALF[0] - 0.026
OPEN_W, CLOSED_W = 0.075, 0.0
LIFT = 0.15
#: Clearance (m) of the base footprint from furniture during the whole plan.
MARGIN = 0.10
#: Clearance of the base footprint from the table while grasping (the hands reach over it).
MARGIN_GRASP = 0.06
BACK_OFF = 0.35
DROP_MAX_SKEW = 0.3  # rad: the robot faces within this of the bin's y axis (the cloth's long side along the bin's)
#: The dropped cloth's footprint (its yaw as carried) stays this far inside the bin's inner walls on each side: a
#: 30 x 40 cm cloth skewed by 0.3 rad in the 50 x 40 cm bin is 40.5 cm wide and lands on the rim.
DROP_FIT_MARGIN = 0.005
BIN_CLEARANCE = 0.05  # the base keeps this from the bin (lower than the base top: never drive over it)
DROP_TCP_Z = BIN_H + 0.17
#: Carrying the cloth by its folds: gentler than the default limits. Driving forward at 0.3-0.4 m/s the pinches
#: creep along the folds (~1 cm/s; at rest and driving backward they hold), and a long carry (seed 18: 40 s around
#: the bin) slid one fold 5 cm out of its pinch; at 0.25 m/s it slides ~2 cm in 50 s.
CARRY_LIMITS = Limits(base_mps=0.25, base_radps=0.45)


def _obstacles(table: Pose2, bin_: Pose2) -> list[Rect]:
    return [
        Rect(table, TABLE_HALF[0], TABLE_HALF[1]),
        Rect(bin_, BIN_INNER_HALF[0] + BIN_WALL * 2, BIN_INNER_HALF[1] + BIN_WALL * 2, BIN_CLEARANCE),
    ]


def fold_points(cloth: Pose2, z_top: float, x: float = FOLD_X) -> tuple[np.ndarray, np.ndarray]:
    """World positions of the left and right folds' top at cloth x ``x`` (default: the folds' centre; left = the
    cloth's +y)."""
    out = []
    for sy in (1.0, -1.0):
        xy = cloth.point(x, sy * FOLD_Y)
        out.append(np.array([xy[0], xy[1], z_top]))
    return out[0], out[1]


def expert_plan(initial: SceneState, t0_ns: int, limits: Limits | None = None) -> HandEyePlan:
    """The whole episode's hand-eye motion from the scene as it was at the episode's start.

    The whole-body IK puts the base where the arms are nearest their nominal (start) posture, so the plan keeps
    both hands at their start offsets from a virtual base wherever it can (``Hands``): then that virtual base
    is where the real base goes, and its footprint can be planned clear of the furniture."""
    lim = limits or Limits()
    start = start_keyframe(initial, OPEN_W + 0.02)
    table = Pose2.from_pose7(initial.pose("table"))
    bin_ = Pose2.from_pose7(initial.pose("bin"))
    cloth_pose = initial.pose("cloth")
    cloth = Pose2.from_pose7(cloth_pose)
    obstacles = _obstacles(table, bin_)
    hands = Hands(start.left, start.right)
    b = PlanBuilder(t0_ns, start, lim)

    # Grasp frame: the folds' midpoint, yawed like the cloth (within GRASP_MAX_YAW of the table's yaw).
    z_top = float(cloth_pose[2]) + CLOTH_HALF[2] + 2 * FOLD_HALF[2]
    fold_l, fold_r = fold_points(cloth, z_top, PINCH_X)
    yaw = table.yaw + float(np.clip(wrap(cloth.yaw - table.yaw), -GRASP_MAX_YAW, GRASP_MAX_YAW))
    mid = 0.5 * (fold_l + fold_r)
    grasp_base = hands.base_for(mid, yaw)
    grasp_base = clear_back(grasp_base, obstacles, MARGIN_GRASP)
    cloth_centre = np.array([cloth.x, cloth.y, float(cloth_pose[2])])
    pinch_l = make_T(hands.R_left(yaw), fold_l - np.array([0.0, 0.0, PINCH_DEPTH]))
    pinch_r = make_T(hands.R_right(yaw), fold_r - np.array([0.0, 0.0, PINCH_DEPTH]))

    def above(T: np.ndarray, d: float) -> np.ndarray:
        out = T.copy()
        out[:3, 3] += d * T[:3, 2]  # back along the approach (the TCP's +z: up and back)
        return out

    b.move("approach", base=grasp_base, look_at=cloth_centre)
    b.move("approach", world_left=above(pinch_l, 0.12), world_right=above(pinch_r, 0.12), widths=(OPEN_W, OPEN_W))
    b.move("grasp", world_left=pinch_l, world_right=pinch_r)
    b.move("grasp", widths=(CLOSED_W, CLOSED_W), min_s=0.6)
    b.hold("grasp", 0.3)
    lift_l, lift_r = b.last.left.copy(), b.last.right.copy()
    lift_l[2, 3] += LIFT
    lift_r[2, 3] += LIFT
    b.move("lift", left=lift_l, right=lift_r)

    # Carry: look at the bin, back away from the table, turn and drive to the drop pose.
    bin_centre = np.array([bin_.x, bin_.y, BIN_H * 0.6])
    b.move("search", look_at=bin_centre, min_s=0.8)
    back = grasp_base.compose(Pose2(-BACK_OFF, 0.0, 0.0))
    b.move("carry", base=back, limits=CARRY_LIMITS)
    # The cloth centre relative to the carried hands (base frame), to place it over the bin.
    rel_cloth = grasp_base.inv_T() @ np.append(cloth_centre, 1.0)
    hands_mid = 0.5 * (lift_l[:3, 3] + lift_r[:3, 3])
    cloth_ahead = float(rel_cloth[0] - hands_mid[0])
    cache: PathCache = {}
    drop_base = _drop_base(
        bin_, back, obstacles, hands_mid[0] + cloth_ahead, float(rel_cloth[1]), wrap(cloth.yaw - yaw), cache
    )
    for p in route(back, drop_base, obstacles, MARGIN, cache)[1:]:
        b.move("carry", base=p, limits=CARRY_LIMITS)

    # Place: lower the cloth into the bin (its centre over the bin's centre), open, retreat.
    place_l, place_r = lift_l.copy(), lift_r.copy()
    place_l[2, 3] = place_r[2, 3] = DROP_TCP_Z
    b.move("place", left=place_l, right=place_r, look_at=np.array([bin_.x, bin_.y, 0.1]))
    b.hold("place", 0.3)
    b.move("release", widths=(OPEN_W, OPEN_W), min_s=0.5)
    b.hold("release", 0.5)
    up_l, up_r = place_l.copy(), place_r.copy()
    up_l[2, 3] += 0.15
    up_r[2, 3] += 0.15
    b.move("retreat", left=up_l, right=up_r)
    b.move("retreat", left=hands.left, right=hands.right, base=drop_base.compose(Pose2(-0.2, 0.0, 0.0)))
    return b.build()


def cloth_fits(rel_yaw: float, margin: float = DROP_FIT_MARGIN) -> bool:
    """Does the cloth's footprint, yawed by ``rel_yaw`` in the bin's frame and centred, lie ``margin`` inside the
    bin's inner walls?"""
    c, s = abs(math.cos(rel_yaw)), abs(math.sin(rel_yaw))
    hx, hy = CLOTH_HALF[0], CLOTH_HALF[1]
    return c * hx + s * hy <= BIN_INNER_HALF[0] - margin and s * hx + c * hy <= BIN_INNER_HALF[1] - margin


def _drop_base(
    bin_: Pose2,
    frm: Pose2,
    obstacles: list[Rect],
    cloth_x: float,
    cloth_y: float,
    cloth_yaw: float,
    cache: PathCache,
) -> Pose2:
    """A base pose that holds the carried cloth's centre (``cloth_x``, ``cloth_y`` in the base frame, yawed by
    ``cloth_yaw`` there) over the bin's centre with the cloth's long side along the bin's long side (the robot
    faces along the bin's y axis, within DROP_MAX_SKEW) and its footprint inside the bin's (``cloth_fits``),
    clear of table and bin and reachable on a clear route from ``frm``; the first such in order of travel and
    turning."""
    candidates = []
    for side in (math.pi / 2, -math.pi / 2):
        for skew in np.linspace(-DROP_MAX_SKEW, DROP_MAX_SKEW, 13):
            a = bin_.yaw + side + float(skew)
            if not cloth_fits(wrap(a + cloth_yaw - bin_.yaw)):
                continue
            c, s = math.cos(a), math.sin(a)
            pose = Pose2(bin_.x - (c * cloth_x - s * cloth_y), bin_.y - (s * cloth_x + c * cloth_y), wrap(a))
            cost = math.hypot(pose.x - frm.x, pose.y - frm.y) + 0.5 * abs(wrap(a - frm.yaw)) + 0.5 * abs(float(skew))
            candidates.append((cost, pose))
    best: tuple[float, Pose2] | None = None
    for extra, pose in sorted(candidates):
        if best is not None and extra - 0.5 * abs(wrap(pose.yaw - frm.yaw)) >= best[0]:
            continue  # its straight-line distance alone is already worse
        if not base_clear(pose, obstacles, MARGIN):
            continue
        try:
            legs = route(frm, pose, obstacles, MARGIN, cache)
        except ValueError:
            continue
        cost = route_cost(legs) + 0.5 * abs(
            wrap(pose.yaw - bin_.yaw - math.copysign(math.pi / 2, wrap(pose.yaw - bin_.yaw)))
        )
        if best is None or cost < best[0]:
            best = (cost, pose)
    if best is not None:
        return best[1]
    raise ValueError(f"no clear drop pose around the bin at {bin_}")
