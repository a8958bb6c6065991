"""Forward kinematics of the measured robot: TCP and head poses in odometry for ``RobotState``.

The model is the shared RB-Y1M MJCF with the shared edits (``common.robot_model``: planar base, TCP and head
sites); only ``mj_kinematics`` runs on it (no physics). The head pose is the neck-tilt link frame (x forward,
z up), as the sim publishes it.
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import NDArray

from common.robot_model import (
    COMMAND_JOINTS,
    HEAD_SITE,
    PLANAR_BASE,
    TCP_LEFT_SITE,
    TCP_RIGHT_SITE,
    kinematic_model,
)

F64 = NDArray[np.float64]


def _pose7(xpos: F64, xmat: F64) -> F64:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.asarray(xmat, dtype=np.float64).reshape(9))
    if q[0] < 0:
        q = -q
    return np.concatenate([xpos, q])


class Kinematics:
    """``poses(base_xyyaw, q)`` -> (ee_left, ee_right, head) 7-vectors in odometry."""

    def __init__(self, mjcf: str | None = None) -> None:
        self.model, nm = kinematic_model(mjcf, "kinematics")
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._joint_ids = np.array([m.joint(nm.joint(j)).id for j in COMMAND_JOINTS])
        self._q = m.jnt_qposadr[self._joint_ids]
        self._base = np.array([m.jnt_qposadr[m.joint(j).id] for j in PLANAR_BASE])
        self._sites = [int(m.site(s).id) for s in (TCP_LEFT_SITE, TCP_RIGHT_SITE, HEAD_SITE)]

    def poses(self, base_xyyaw: F64, q: F64) -> tuple[F64, F64, F64]:
        d = self.data
        d.qpos[self._base] = base_xyyaw
        d.qpos[self._q] = q
        mujoco.mj_kinematics(self.model, d)
        ls, rs, hs = self._sites
        return (
            _pose7(d.site_xpos[ls].copy(), d.site_xmat[ls]),
            _pose7(d.site_xpos[rs].copy(), d.site_xmat[rs]),
            _pose7(d.site_xpos[hs].copy(), d.site_xmat[hs]),
        )

    def joint_ranges(self) -> tuple[F64, F64]:
        """(lower, upper) position limits of COMMAND_JOINTS from the model (rad)."""
        rng = self.model.jnt_range[self._joint_ids]
        return rng[:, 0].copy(), rng[:, 1].copy()
