"""The RB-Y1M for the viewer: one mesh per body from the MJCF's visual geoms, and body poses at a measured state.

The model is ``common.robot_model``'s (the shared MJCF with the planar base and the TCP/head sites; no sim edits).
``RobotKinematics.meshes()`` merges every visible visual geom (``contype == conaffinity == 0``, alpha > 0) of a
body into one triangle mesh in the body frame (mesh geoms as compiled, primitives tessellated by
``viz.shapes``), coloured by material or geom RGBA. Log them once (static); then ``poses(state)`` runs MuJoCo
forward kinematics at the state's base pose, joint positions and gripper widths and gives each body's pose in
odometry (log these as transforms at every drawn state).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np

from common.errors import ModelError
from common.geometry import quat_to_mat, yaw_of
from common.robot_model import PLANAR_BASE, NameMap, kinematic_model
from common.schemas import RobotState
from viz.shapes import TriMesh, decimate, merge, primitive_mesh


@dataclass(frozen=True)
class BodyMesh:
    """All visual geometry of one body, in the body frame."""

    body: str
    mesh: TriMesh


@dataclass(frozen=True)
class BodyPoses:
    """Body poses in odometry: names (B,), positions (B, 3), quaternions (B, 4) wxyz."""

    names: tuple[str, ...]
    positions: np.ndarray
    quats: np.ndarray


class RobotKinematics:
    """Forward kinematics of the shared RB-Y1M model at ``RobotState`` values."""

    def __init__(self, mjcf: str | os.PathLike[str] | None = None, *, mesh_keep: float = 1.0) -> None:
        """``mesh_keep``: share of each visual mesh's triangles kept (quadric decimation; 1 = the MJCF's)."""
        self.mesh_keep = mesh_keep
        self.model, nm = kinematic_model(mjcf, "the viewer")
        self.data = mujoco.MjData(self.model)
        self.names: NameMap = nm
        m = self.model

        def qadr(joint: str) -> int:
            j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, joint)
            if j < 0:
                raise ModelError(f"joint {joint!r} missing from the compiled model")
            return int(m.jnt_qposadr[j])

        self._base_qpos = np.array([qadr(j) for j in PLANAR_BASE])
        self._joint_qpos = {ours: qadr(model) for ours, model in nm.joints.items()}
        self._fingers: list[list[tuple[int, float]]] = []
        for side in (nm.left_fingers, nm.right_fingers):
            fingers = []
            for name in side:
                j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
                lo, hi = m.jnt_range[j]
                # Each finger opens by half the width, toward the end of its range away from zero.
                fingers.append((int(m.jnt_qposadr[j]), 1.0 if abs(hi) >= abs(lo) else -1.0))
            self._fingers.append(fingers)
        self._bodies = [b for b in range(1, m.nbody) if self._visual_geoms(b)]
        self.body_names = tuple(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"body_{b}" for b in self._bodies)

    # ------------------------------------------------------------------------------------------ geometry
    def _visual_geoms(self, body: int) -> list[int]:
        m = self.model
        out = []
        for g in range(int(m.body_geomadr[body]), int(m.body_geomadr[body] + m.body_geomnum[body])):
            if m.geom_contype[g] != 0 or m.geom_conaffinity[g] != 0 or self._rgba(g)[3] <= 0.0:
                continue
            out.append(g)
        return out

    def _rgba(self, g: int) -> np.ndarray:
        m = self.model
        mat = int(m.geom_matid[g])
        return np.asarray(m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g], dtype=np.float64)

    def _geom_mesh(self, g: int) -> TriMesh | None:
        m = self.model
        gtype = int(m.geom_type[g])
        if gtype == mujoco.mjtGeom.mjGEOM_MESH:
            mid = int(m.geom_dataid[g])
            v0, nv = int(m.mesh_vertadr[mid]), int(m.mesh_vertnum[mid])
            f0, nf = int(m.mesh_faceadr[mid]), int(m.mesh_facenum[mid])
            mesh = TriMesh(m.mesh_vert[v0 : v0 + nv].astype(np.float32), m.mesh_face[f0 : f0 + nf].astype(np.uint32))
            mesh = decimate(mesh, self.mesh_keep)
        else:
            mesh = primitive_mesh(gtype, m.geom_size[g])
            if mesh is None:
                return None
        R = quat_to_mat(m.geom_quat[g])
        return mesh.transformed(R, m.geom_pos[g]).colored(self._rgba(g))

    def meshes(self) -> list[BodyMesh]:
        """One merged mesh per body that has visual geometry (body frame)."""
        out = []
        for b, name in zip(self._bodies, self.body_names, strict=True):
            parts = [mesh for g in self._visual_geoms(b) if (mesh := self._geom_mesh(g)) is not None]
            if parts:
                out.append(BodyMesh(name, merge(parts)))
        return out

    # ------------------------------------------------------------------------------------------ kinematics
    def set_state(self, state: RobotState) -> None:
        """Write the state's base pose, joints (by name) and gripper widths into the model and run kinematics."""
        d = self.data
        bp = np.asarray(state.base_pose)
        d.qpos[self._base_qpos] = (bp[0], bp[1], yaw_of(quat_to_mat(bp[3:7])))
        for name, q in zip(state.joint_names, np.asarray(state.q), strict=True):
            adr = self._joint_qpos.get(name)
            if adr is not None:  # joints the model lacks are ignored (the driver may report extra ones)
                d.qpos[adr] = q
        for fingers, width in zip(self._fingers, np.asarray(state.gripper_widths), strict=True):
            for adr, sign in fingers:
                d.qpos[adr] = sign * 0.5 * float(width)
        mujoco.mj_kinematics(self.model, d)

    def poses(self, state: RobotState) -> BodyPoses:
        """Pose in odometry of every body with a mesh, at ``state``."""
        self.set_state(state)
        idx = np.asarray(self._bodies)
        return BodyPoses(self.body_names, self.data.xpos[idx].copy(), self.data.xquat[idx].copy())
