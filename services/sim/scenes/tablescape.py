"""``tablescape`` in MuJoCo: the table (mocap) and the two-panel hinged mat (free body + hinge). Layout,
dimensions, predicate and expert live in ``tasks.tablescape``."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from services.sim.model import OBJECT_BITS
from services.sim.scenes.base import (
    Scene,
    StartPose,
    add_box,
    add_table,
    free_qpos,
    material,
    mocap_id,
    set_free,
    set_mocap,
)
from tasks import tablescape as task


class TablescapeScene(Scene):
    name = "tablescape"
    task = task
    furniture = ("table",)
    objects: ClassVar[dict[str, str]] = {"mat": "mat", "mat_top": "mat_top"}
    joints: ClassVar[dict[str, str]] = {"mat_fold": "mat_fold"}
    hard_grasp: ClassVar[bool] = (
        False  # the knobs pivot in the pinch (with hard friction the mat's bottom panel lifted)
    )

    def build(self, spec: mujoco.MjSpec) -> None:
        wood = material(spec, "tablescape_wood", (0.6, 0.45, 0.3, 1.0), checker=True)
        mat_a = material(spec, "tablescape_mat", (0.75, 0.15, 0.15, 1.0), checker=True)
        add_table(spec, "table", task.TABLE_HALF, task.TABLE_H, wood)
        hx, _, t = task.PANEL_HALF
        a = spec.worldbody.add_body()
        a.name = "mat"
        a.add_freejoint().name = "mat_free"
        add_box(a, "mat_panel_a", task.PANEL_HALF, (0, 0, 0), mat_a, mass=task.BOTTOM_PANEL_MASS, friction=1.0)
        b = a.add_body()
        b.name = "mat_top"
        b.pos = np.array([hx, 0.0, t])  # the hinge: far edge of panel A, on its top surface
        j = b.add_joint()
        j.name = "mat_fold"
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = np.array([0.0, -1.0, 0.0])  # q > 0 lifts the panel up and over toward -x
        j.range = np.array([0.0, np.pi])
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.damping = np.array([0.05, 0.0, 0.0])
        j.armature = 0.0
        add_box(b, "mat_panel_b", task.PANEL_HALF, (hx, 0.0, -t), mat_a, mass=task.PANEL_MASS, friction=1.0)
        edge = 2 * hx
        for side, sy in (("left", 1.0), ("right", -1.0)):
            y = sy * task.KNOB_Y
            stem = b.add_geom()
            stem.name = f"mat_stem_{side}"
            stem.type = mujoco.mjtGeom.mjGEOM_CAPSULE
            stem.fromto = np.array([edge - 0.01, y, -t, edge + task.KNOB_OUT - task.KNOB_R, y, -t])
            stem.size = np.array([0.003, 0.0, 0.0])
            stem.material = mat_a
            stem.contype = stem.conaffinity = OBJECT_BITS
            stem.mass = 0.001
            knob = b.add_geom()
            knob.name = f"mat_knob_{side}"
            knob.type = mujoco.mjtGeom.mjGEOM_SPHERE
            knob.size = np.array([task.KNOB_R, 0.0, 0.0])
            knob.pos = np.array([edge + task.KNOB_OUT, y, -t])
            knob.material = mat_a
            knob.contype = knob.conaffinity = OBJECT_BITS
            knob.condim = 3  # no torsional friction: the panel pivots in a pinch about the fingers' axis
            knob.friction = np.array([1.5, 0.0, 0.0])
            knob.mass = task.KNOB_MASS

    def bind(self, model: mujoco.MjModel) -> None:
        self._table = mocap_id(model, "table")
        self._mat = free_qpos(model, "mat")
        fold = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "mat_fold")
        self._fold = int(model.jnt_qposadr[fold])

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        lay = task.sample_layout(rng)
        set_mocap(data, self._table, (lay.table.x, lay.table.y, 0.0), lay.table.yaw)
        set_free(data, self._mat, (lay.mat.x, lay.mat.y, lay.mat_z), lay.mat.yaw)
        data.qpos[self._fold] = np.pi
        return StartPose(*lay.start)
