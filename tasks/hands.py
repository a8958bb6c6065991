"""The expert's two hands relative to its body: the start (nominal) TCP poses in the start base frame.

The whole-body IK puts the base where the arms are nearest their nominal posture (the start posture), so a plan
that keeps both hands at their start offsets from a virtual base has the real base follow that virtual base,
whose footprint can then be planned clear of the furniture (``tasks.navigation``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tasks.navigation import Rect, base_clear
from tasks.pose2 import Pose2


@dataclass(frozen=True)
class Hands:
    """Both TCPs' start poses (4x4) in the start base frame, and grasp rotations that keep each hand's start
    orientation relative to a base yawed by ``yaw``."""

    left: np.ndarray
    right: np.ndarray

    @staticmethod
    def from_start(base: Pose2, T_left: np.ndarray, T_right: np.ndarray) -> Hands:
        return Hands(base.inv_T() @ T_left, base.inv_T() @ T_right)

    def R_left(self, yaw: float) -> np.ndarray:
        return Pose2(0.0, 0.0, yaw).T()[:3, :3] @ self.left[:3, :3]

    def R_right(self, yaw: float) -> np.ndarray:
        return Pose2(0.0, 0.0, yaw).T()[:3, :3] @ self.right[:3, :3]

    @property
    def mid(self) -> np.ndarray:
        """The hands' nominal midpoint in the base frame (x, y, z)."""
        return 0.5 * (self.left[:3, 3] + self.right[:3, 3])

    def base_for(self, mid_world: np.ndarray, yaw: float) -> Pose2:
        """The base pose (yaw ``yaw``) that puts the hands' nominal midpoint over ``mid_world`` (x, y)."""
        m = self.mid
        c, s = math.cos(yaw), math.sin(yaw)
        return Pose2(float(mid_world[0] - (c * m[0] - s * m[1])), float(mid_world[1] - (s * m[0] + c * m[1])), yaw)


def clear_back(base: Pose2, obstacles: list[Rect], margin: float, max_m: float = 0.4) -> Pose2:
    """``base`` moved back along its heading until its footprint clears the obstacles by ``margin``."""
    for k in range(round(max_m / 0.01) + 1):
        p = base.compose(Pose2(-0.01 * k, 0.0, 0.0))
        if base_clear(p, obstacles, margin):
            return p
    raise ValueError(f"no clear pose within {max_m} m behind {base}")
