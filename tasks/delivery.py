"""``delivery`` (paper: carry a box, search for a trolley, navigate across the room, place the box on it).

Layout (seeded): a 6 x 6 m walled room centred on the origin; the robot starts anywhere in it with any yaw; the
box waits on a stand 0.75 m in front of the robot's start; the trolley stands at a random place and yaw at least
1.5 m from the start, usually out of the head camera's initial view.

The trolley is a **rigid proxy** (a mocap table, 0.6 x 0.45 m top at 0.65 m with a 3 cm lip): its wheels are not
simulated and it does not roll. The box is a rigid 30 x 24 x 20 cm, 1 kg free body.

Success: the box rests on the trolley top (centre inside the top, bottom within 3 cm of it) and is still.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.geometry import pose7_to_T
from tasks.pose2 import Pose2
from tasks.scene_state import SceneState, Verdict

NAME = "delivery"
ROOM_HALF = 3.0
WALL_H = 1.2
WALL_T = 0.05
BOX_HALF = (0.15, 0.12, 0.10)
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
TIMEOUT_S = 90.0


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


def success(state: SceneState) -> Verdict:
    box = state.pose("box")
    local = np.linalg.inv(pose7_to_T(state.pose("trolley"))) @ np.append(box[:3], 1.0)
    gap = local[2] - BOX_HALF[2] - TROLLEY_H
    speed = state.speeds.get("box", 0.0)
    on_top = abs(local[0]) < TROLLEY_HALF[0] and abs(local[1]) < TROLLEY_HALF[1] and -0.01 < gap < 0.03
    return Verdict(
        bool(on_top and speed < 0.05),
        {
            "box_trolley_dx": float(local[0]),
            "box_trolley_dy": float(local[1]),
            "box_gap": float(gap),
            "box_speed": speed,
        },
    )
