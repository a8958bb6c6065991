"""``laundry`` in MuJoCo: table and bin (mocap), the cloth proxy with its two pinch folds (free body). Layout,
dimensions, success predicate and expert live in ``tasks.laundry`` (the task's own docstring says what the proxy
keeps of the task)."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from services.sim.scenes.base import (
    PINCH_TORSIONAL,
    Scene,
    StartPose,
    add_box,
    add_mocap,
    add_table,
    free_qpos,
    material,
    mocap_id,
    set_free,
    set_mocap,
)
from tasks import laundry as task


class LaundryScene(Scene):
    name = "laundry"
    task = task
    furniture = ("table", "bin")
    objects: ClassVar[dict[str, str]] = {"cloth": "cloth"}

    def build(self, spec: mujoco.MjSpec) -> None:
        wood = material(spec, "laundry_wood", (0.55, 0.4, 0.25, 1.0), checker=True)
        cloth_mat = material(spec, "laundry_cloth", (0.2, 0.35, 0.8, 1.0), checker=True)
        bin_mat = material(spec, "laundry_bin", (0.85, 0.85, 0.8, 1.0))
        add_table(spec, "table", task.TABLE_HALF, task.TABLE_H, wood)
        b = add_mocap(spec, "bin")
        hx, hy = task.BIN_INNER_HALF
        w = task.BIN_WALL
        add_box(b, "bin_floor", (hx + w, hy + w, w), (0, 0, w), bin_mat)
        zc = task.BIN_H / 2
        add_box(b, "bin_wall_px", (w, hy + w, zc), (hx + w, 0, zc), bin_mat)
        add_box(b, "bin_wall_nx", (w, hy + w, zc), (-hx - w, 0, zc), bin_mat)
        add_box(b, "bin_wall_py", (hx + w, w, zc), (0, hy + w, zc), bin_mat)
        add_box(b, "bin_wall_ny", (hx + w, w, zc), (0, -hy - w, zc), bin_mat)
        cloth = spec.worldbody.add_body()
        cloth.name = "cloth"
        cloth.add_freejoint().name = "cloth_free"
        fold_mass = 0.02
        g = add_box(
            cloth,
            "cloth_geom",
            task.CLOTH_HALF,
            (0, 0, 0),
            cloth_mat,
            mass=task.CLOTH_MASS - 2 * fold_mass,
            friction=1.2,
        )
        g.solref = np.array([0.01, 1.0])
        fz = task.FOLD_HALF[2]
        for side, sy in (("left", 1.0), ("right", -1.0)):
            add_box(
                cloth,
                f"cloth_fold_{side}",
                task.FOLD_HALF,
                (task.FOLD_X, sy * task.FOLD_Y, task.CLOTH_HALF[2] + fz),
                cloth_mat,
                mass=fold_mass,
                friction=1.5,
                torsional=PINCH_TORSIONAL,
            )

    def bind(self, model: mujoco.MjModel) -> None:
        self._table = mocap_id(model, "table")
        self._bin = mocap_id(model, "bin")
        self._cloth = free_qpos(model, "cloth")

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        lay = task.sample_layout(rng)
        set_mocap(data, self._table, (lay.table.x, lay.table.y, 0.0), lay.table.yaw)
        set_mocap(data, self._bin, (lay.bin.x, lay.bin.y, 0.0), lay.bin.yaw)
        set_free(data, self._cloth, (lay.cloth.x, lay.cloth.y, lay.cloth_z), lay.cloth.yaw)
        return StartPose(*lay.start)
