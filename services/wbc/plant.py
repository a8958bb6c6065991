"""A kinematic test plant for the controller (the protocol it implements, ``Plant``, is
``common.robot_interface.Plant``, shared with the physics sim).

``KinematicPlant`` is a *test plant*, not a simulator: it integrates the commanded joint and base velocities
exactly on the IK model (perfect tracking, no dynamics, no contacts), which is what tests and the bench need
to check the controller's own guarantees.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from common.robot_model import BODY_JOINTS, COMMAND_JOINTS, HEAD_SITE, TCP_LEFT_SITE, TCP_RIGHT_SITE
from common.schemas import RobotCommand, RobotState
from services.wbc.ik_model import IkModel
from services.wbc.neck import R_LINK_CAMERA, head_rotation

F64 = NDArray[np.float64]

#: A ready pose for tests and the bench: torso (0, 45, -90, 45, 0, 0) deg keeps the chest upright (pitch sum
#: zero) and over the base; elbows bent 90 deg, hands forward at about 0.88 m height.
READY_POSE: dict[str, float] = {
    "torso_1": math.radians(45.0),
    "torso_2": math.radians(-90.0),
    "torso_3": math.radians(45.0),
    "left_arm_1": math.radians(10.0),
    "right_arm_1": math.radians(-10.0),
    "left_arm_3": math.radians(-90.0),
    "right_arm_3": math.radians(-90.0),
}


def _yaw_quat(yaw: float) -> F64:
    return np.array([math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)])


def _pose7(xpos: F64, xmat: F64) -> F64:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(xmat, dtype=np.float64).reshape(9))
    return np.concatenate([xpos, quat])


class KinematicPlant:
    """Test plant: integrates commanded velocities on the IK model (state ``q`` = base + body + neck).

    Joints follow ``q += dq * dt`` (equal to the position target for a tracking command); the base moves with
    the commanded base-frame twist; gripper widths jump to the command.
    """

    def __init__(
        self,
        ik: IkModel,
        body_q: dict[str, float] | F64 | None = None,
        base_xyyaw: tuple[float, float, float] = (0.0, 0.0, 0.0),
        neck_q: tuple[float, float] = (0.0, 0.0),
        gripper_widths: tuple[float, float] = (0.08, 0.08),
    ) -> None:
        self.ik = ik
        self.data = mujoco.MjData(ik.model)
        if body_q is None:
            body_q = READY_POSE
        if isinstance(body_q, dict):
            b = np.zeros(len(BODY_JOINTS))
            for j, v in body_q.items():
                b[BODY_JOINTS.index(j)] = v
            body_q = b
        self.body_q = np.array(body_q, dtype=np.float64)
        self.base = np.array(base_xyyaw, dtype=np.float64)
        self.neck_q = np.array(neck_q, dtype=np.float64)
        self.widths = np.array(gripper_widths, dtype=np.float64)
        self.base_velocity = np.zeros(3)
        self.body_dq = np.zeros(len(BODY_JOINTS))
        self.neck_dq = np.zeros(2)
        self._seq = 0
        self._cmd_index = {j: i for i, j in enumerate(COMMAND_JOINTS)}
        self._n_body = len(BODY_JOINTS)
        self._sites = [int(ik.model.site(s).id) for s in (TCP_LEFT_SITE, TCP_RIGHT_SITE, HEAD_SITE)]

    @property
    def q(self) -> F64:
        """The IK-model configuration (base + body)."""
        return self.ik.q_from(self.base, self.body_q)

    def forward(self) -> mujoco.MjData:
        self.data.qpos[:] = self.q
        mujoco.mj_kinematics(self.ik.model, self.data)
        return self.data

    def state(self, t_ns: int) -> RobotState:
        d = self.forward()
        ls, rs, hs = self._sites
        R_head = head_rotation(d.xmat[self.ik.pan_body_id].reshape(3, 3), self.neck_q) @ R_LINK_CAMERA.T
        self._seq += 1
        return RobotState(
            seq=self._seq,
            capture_ns=t_ns,
            joint_names=COMMAND_JOINTS,
            q=np.concatenate([self.body_q, self.neck_q]),
            dq=np.concatenate([self.body_dq, self.neck_dq]),
            base_pose=np.concatenate([[self.base[0], self.base[1], 0.0], _yaw_quat(float(self.base[2]))]),
            base_velocity=self.base_velocity.copy(),
            ee_left=_pose7(d.site_xpos[ls], d.site_xmat[ls]),
            ee_right=_pose7(d.site_xpos[rs], d.site_xmat[rs]),
            head_pose=_pose7(d.site_xpos[hs], R_head),
            gripper_widths=self.widths.copy(),
        )

    def apply(self, command: RobotCommand, dt_s: float) -> None:
        if command.joint_names != COMMAND_JOINTS:
            idx = np.array([command.joint_names.index(j) for j in COMMAND_JOINTS])
            dq = np.asarray(command.dq)[idx]
        else:
            dq = np.asarray(command.dq)
        self.body_dq = dq[: self._n_body].copy()
        self.neck_dq = dq[self._n_body :].copy()
        self.body_q = self.body_q + self.body_dq * dt_s
        self.neck_q = self.neck_q + self.neck_dq * dt_s
        vx, vy, wz = (float(x) for x in command.base_velocity)
        yaw = float(self.base[2])
        c, s = math.cos(yaw), math.sin(yaw)
        self.base = self.base + np.array([c * vx - s * vy, s * vx + c * vy, wz]) * dt_s
        self.base_velocity = np.array([vx, vy, wz])
        self.widths = np.array(command.gripper_widths, dtype=np.float64)
