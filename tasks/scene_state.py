"""What the task logic sees of a scene: named 7-vector poses (odometry frame) and named scalar joints, plus the
verdict of a success predicate. Filled from MuJoCo by the sim, from the wire by the expert backend."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

#: Names of the robot's own frames in a ``SceneState`` (besides the task's objects).
ROBOT_BASE = "robot_base"
ROBOT_TCP_LEFT = "robot_tcp_left"
ROBOT_TCP_RIGHT = "robot_tcp_right"
ROBOT_HEAD = "robot_head"
ROBOT_FRAMES = (ROBOT_BASE, ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, ROBOT_HEAD)


@dataclass(frozen=True)
class SceneState:
    """Poses ``(x, y, z, qw, qx, qy, qz)`` by name, scalar joint positions (rad or m) by name and the linear
    speeds (m/s) of the manipulated objects by name."""

    poses: dict[str, F64] = field(default_factory=dict)
    joints: dict[str, float] = field(default_factory=dict)
    speeds: dict[str, float] = field(default_factory=dict)

    def pose(self, name: str) -> F64:
        p = self.poses.get(name)
        if p is None:
            raise KeyError(f"scene state has no pose {name!r}; it has {sorted(self.poses)}")
        return np.asarray(p, dtype=np.float64)

    def joint(self, name: str) -> float:
        if name not in self.joints:
            raise KeyError(f"scene state has no joint {name!r}; it has {sorted(self.joints)}")
        return float(self.joints[name])


@dataclass(frozen=True)
class Verdict:
    """A success predicate's verdict and the numbers it was decided on."""

    success: bool
    detail: dict[str, float] = field(default_factory=dict)
