"""Custom mink tasks of the HoMMI QP: CoM-over-base (cost) and the joint-sum "upright" equality.

mink's task contract: a task has an error ``e(q)`` and Jacobian ``J(q)``; as a cost it adds
``|| cost * (J dq + gain * e) ||^2``; passed in ``constraints=`` it is enforced exactly as ``J dq = -gain * e``.
"""

from __future__ import annotations

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

from services.wbc.ik_model import IkModel

F64 = NDArray[np.float64]


class TorsoOffset:
    """``d(q)``: the xy position of the torso top body relative to the base, in the base frame, and its
    Jacobian ``dd/ddq`` (2, nv). Base translation and yaw leave ``d`` unchanged; only the torso moves it.

    ``d = [R_b^T (p_t - p_b)]_xy`` and ``J = [R_b^T (J_t - J_b + [p_t - p_b]_x J_wb)]_xy`` with ``J_t``, ``J_b``
    the world-frame position Jacobians of the two body origins and ``J_wb`` the base's angular Jacobian.
    Evaluated once per configuration (cached on ``qpos``), shared by the task and the limit.
    """

    def __init__(self, ik: IkModel) -> None:
        self.model = ik.model
        self.torso_id = ik.torso_body_id
        self.base_id = ik.base_body_id
        nv = ik.nv
        self._jt = np.zeros((3, nv))
        self._jb = np.zeros((3, nv))
        self._jr = np.zeros((3, nv))
        self._key = b""
        self.offset = np.zeros(2)
        self.jacobian = np.zeros((2, nv))

    def ensure(self, configuration: mink.Configuration) -> None:
        data = configuration.data
        key = data.qpos.tobytes()
        if key == self._key:
            return
        self._key = key
        R_b = data.xmat[self.base_id].reshape(3, 3)
        r = data.xpos[self.torso_id] - data.xpos[self.base_id]
        mujoco.mj_jacBody(self.model, data, self._jt, None, self.torso_id)
        mujoco.mj_jacBody(self.model, data, self._jb, self._jr, self.base_id)
        rx = np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])
        J = R_b.T @ (self._jt - self._jb + rx @ self._jr)
        self.offset = (R_b.T @ r)[:2]
        self.jacobian = J[:2]

    def value(self, configuration: mink.Configuration) -> F64:
        self.ensure(configuration)
        return self.offset.copy()


class TorsoOverBaseTask(mink.Task):
    """Paper's C_com: the torso's xy offset from the base tracks ``r*`` with weight ``w_com`` on x and y."""

    k = 2

    def __init__(self, offset: TorsoOffset, cost: float, target: F64, gain: float = 1.0) -> None:
        super().__init__(cost=np.full(2, float(cost)), gain=gain, lm_damping=0.0)
        self.offset = offset
        self.target = np.array(target, dtype=np.float64)

    def set_target(self, target: F64) -> None:
        self.target = np.array(target, dtype=np.float64)

    def compute_error(self, configuration: mink.Configuration) -> F64:
        self.offset.ensure(configuration)
        return self.offset.offset - self.target

    def compute_jacobian(self, configuration: mink.Configuration) -> F64:
        self.offset.ensure(configuration)
        return self.offset.jacobian


class JointSumTask(mink.Task):
    """One row: the sum of the given DoFs' displacements. With zero error, used in ``constraints=``, it keeps
    ``sum(q[dofs])`` constant exactly (paper's A_upright: torso_1 + torso_2 + torso_3 velocities sum to 0)."""

    def __init__(self, nv: int, dof_indices: list[int]) -> None:
        if len(set(dof_indices)) != len(dof_indices) or not dof_indices:
            raise ValueError(f"JointSumTask needs distinct DoF indices, got {dof_indices}")
        super().__init__(cost=np.ones(1), gain=1.0, lm_damping=0.0)
        self.k = 1
        self.dof_indices = sorted(dof_indices)
        self._jacobian = np.zeros((1, nv))
        self._jacobian[0, self.dof_indices] = 1.0
        self._jacobian.setflags(write=False)
        self._error = np.zeros(1)
        self._error.setflags(write=False)

    def compute_error(self, configuration: mink.Configuration) -> F64:
        return self._error

    def compute_jacobian(self, configuration: mink.Configuration) -> F64:
        return self._jacobian


class NominalPostureTask(mink.PostureTask):
    """``mink.PostureTask`` for a model of hinge and slide joints only (the IK model): the error is
    ``q - q_nom`` (what ``mj_differentiatePos`` gives for such joints) and the identity Jacobian is built once."""

    def __init__(self, model: mujoco.MjModel, cost: F64, gain: float = 1.0) -> None:
        kinds = set(np.asarray(model.jnt_type).tolist())
        allowed = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}
        if not kinds <= allowed or model.nq != model.nv:
            raise ValueError("NominalPostureTask needs a model of hinge and slide joints only")
        super().__init__(model, cost=cost, gain=gain)
        self._eye = np.eye(model.nv)
        self._eye.setflags(write=False)

    def compute_error(self, configuration: mink.Configuration) -> F64:
        if self.target_q is None:
            raise mink.TargetNotSet(self.__class__.__name__)
        return configuration.data.qpos - self.target_q

    def compute_jacobian(self, configuration: mink.Configuration) -> F64:
        return self._eye


class CurrentPostureTask(NominalPostureTask):
    """Paper's C_current: ``|| W_curr dq ||^2`` (``mink.DampingTask``: zero error, gain 0) on the same model."""

    def __init__(self, model: mujoco.MjModel, cost: F64) -> None:
        super().__init__(model, cost=cost, gain=0.0)
        self._zero = np.zeros(model.nv)
        self._zero.setflags(write=False)

    def compute_error(self, configuration: mink.Configuration) -> F64:
        return self._zero
