"""Planar poses (x, y, yaw) in the odometry frame: furniture, objects lying flat, the robot base."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from common.geometry import make_T, rot_z

F64 = NDArray[np.float64]


def wrap(a: float) -> float:
    """An angle in [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class Pose2(NamedTuple):
    x: float
    y: float
    yaw: float

    @staticmethod
    def from_pose7(pose: F64) -> Pose2:
        """The planar part of a 7-vector pose (yaw of its rotation)."""
        w, qx, qy, qz = (float(v) for v in pose[3:7])
        return Pose2(
            float(pose[0]), float(pose[1]), math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        )

    def T(self, z: float = 0.0) -> F64:
        """4x4 pose at height ``z``."""
        return make_T(rot_z(self.yaw), np.array([self.x, self.y, z]))

    def inv_T(self) -> F64:
        R = rot_z(self.yaw)
        return make_T(R.T, -R.T @ np.array([self.x, self.y, 0.0]))

    def point(self, local_x: float, local_y: float) -> F64:
        """A point given in this frame, in the parent frame (x, y)."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([self.x + c * local_x - s * local_y, self.y + s * local_x + c * local_y])

    def local(self, x: float, y: float) -> F64:
        """A parent-frame point (x, y) in this frame."""
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        dx, dy = x - self.x, y - self.y
        return np.array([c * dx + s * dy, -s * dx + c * dy])

    def compose(self, other: Pose2) -> Pose2:
        """``other`` (given in this frame) in the parent frame."""
        p = self.point(other.x, other.y)
        return Pose2(float(p[0]), float(p[1]), wrap(self.yaw + other.yaw))

    def interp(self, other: Pose2, s: float) -> Pose2:
        """Straight line and shortest turn."""
        return Pose2(
            self.x + s * (other.x - self.x),
            self.y + s * (other.y - self.y),
            self.yaw + s * wrap(other.yaw - self.yaw),
        )

    @property
    def forward(self) -> F64:
        return np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])

    @property
    def left(self) -> F64:
        return np.array([-math.sin(self.yaw), math.cos(self.yaw), 0.0])
