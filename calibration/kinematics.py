"""Link poses from the robot model's forward kinematics (MuJoCo), for hand-eye calibration.

The model is ``common.robot_model``'s RB-Y1M (the same MJCF the sim and the WBC load); joint names are ours
(``COMMAND_JOINTS``), poses are relative to the base body, so the base's own pose never matters.
"""

from __future__ import annotations

import os
from collections.abc import Mapping

import mujoco
import numpy as np

from common.errors import ConfigError, options
from common.geometry import T_inv, make_T
from common.robot_model import COMMAND_JOINTS, load_spec


class ModelKinematics:
    """``T_base_link(joints, link)``: 4x4 pose of an MJCF body in the base body's frame."""

    def __init__(self, mjcf: str | os.PathLike[str] | None = None) -> None:
        spec, self.names = load_spec(mjcf)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._qadr = {}
        for ours in COMMAND_JOINTS:
            jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, self.names.joint(ours))
            self._qadr[ours] = int(self.model.jnt_qposadr[jid])
        self._base = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, self.names.base_body)

    def body_id(self, link: str) -> int:
        i = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, link)
        if i < 0:
            bodies = [self.model.body(b).name for b in range(self.model.nbody)]
            raise ConfigError(f"link {link!r} is not a body of the robot model; bodies: {options(bodies)}")
        return i

    def T_base_link(self, joints: Mapping[str, float], link: str) -> np.ndarray:
        missing = sorted(set(COMMAND_JOINTS) - set(joints))
        unknown = sorted(set(joints) - set(COMMAND_JOINTS))
        if missing or unknown:
            raise ConfigError(f"joint state: missing {missing}, unknown {unknown}; expected {list(COMMAND_JOINTS)}")
        q = self.model.qpos0.copy()
        for name, v in joints.items():
            q[self._qadr[name]] = float(v)
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        b = self.body_id(link)

        def pose(i: int) -> np.ndarray:
            return make_T(self.data.xmat[i].reshape(3, 3).copy(), self.data.xpos[i].copy())

        return T_inv(pose(self._base)) @ pose(b)
