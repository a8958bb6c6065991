"""``laundry`` (paper: approach a table, grasp a cloth with both hands, find the bin, navigate, drop it in).

Layout (seeded): a table in front of the robot (0.75 m high), a cloth on it, and an open bin lower than the
table (0.35 m) placed to the robot's left or right (the paper's four bin configurations are two per side), out
of the head camera's initial view. The robot starts near the origin facing +x.

The cloth is a **rigid proxy**: a 30 x 40 x 3 cm, 0.3 kg soft-contact slab (a folded towel) grasped at its
edges. A MuJoCo flex cloth plus contacts against the robot's hundreds of convex collision pieces does not keep
real time on the 2-core CI machine, so the proxy keeps the task's geometry (grasp, carry, drop) but not its
deformation.

Success: the cloth's centre is inside the bin's inner footprint and below its rim.
"""

from __future__ import annotations

import mujoco
import numpy as np

from services.sim.scenes.base import (
    Evaluation,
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
    to_local,
)

TABLE_HALF = (0.4, 0.6)
TABLE_H = 0.75
CLOTH_HALF = (0.15, 0.2, 0.015)
BIN_INNER_HALF = (0.25, 0.2)
BIN_H = 0.35
BIN_WALL = 0.01


class LaundryScene(Scene):
    name = "laundry"

    def build(self, spec: mujoco.MjSpec) -> None:
        wood = material(spec, "laundry_wood", (0.55, 0.4, 0.25, 1.0), checker=True)
        cloth_mat = material(spec, "laundry_cloth", (0.2, 0.35, 0.8, 1.0), checker=True)
        bin_mat = material(spec, "laundry_bin", (0.85, 0.85, 0.8, 1.0))
        add_table(spec, "table", TABLE_HALF, TABLE_H, wood)
        b = add_mocap(spec, "bin")
        hx, hy = BIN_INNER_HALF
        w = BIN_WALL
        add_box(b, "bin_floor", (hx + w, hy + w, w), (0, 0, w), bin_mat)
        zc = BIN_H / 2
        add_box(b, "bin_wall_px", (w, hy + w, zc), (hx + w, 0, zc), bin_mat)
        add_box(b, "bin_wall_nx", (w, hy + w, zc), (-hx - w, 0, zc), bin_mat)
        add_box(b, "bin_wall_py", (hx + w, w, zc), (0, hy + w, zc), bin_mat)
        add_box(b, "bin_wall_ny", (hx + w, w, zc), (0, -hy - w, zc), bin_mat)
        cloth = spec.worldbody.add_body()
        cloth.name = "cloth"
        cloth.add_freejoint().name = "cloth_free"
        g = add_box(cloth, "cloth_geom", CLOTH_HALF, (0, 0, 0), cloth_mat, mass=0.3, friction=1.2)
        g.solref = np.array([0.01, 1.0])

    def bind(self, model: mujoco.MjModel) -> None:
        self._table = mocap_id(model, "table")
        self._bin = mocap_id(model, "bin")
        self._cloth = free_qpos(model, "cloth")

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        table_x = 0.35 + 0.2 + TABLE_HALF[0] + rng.uniform(0.0, 0.1)
        table_y = rng.uniform(-0.1, 0.1)
        set_mocap(data, self._table, (table_x, table_y, 0.0), rng.uniform(-0.05, 0.05))
        side = float(rng.choice([-1.0, 1.0]))  # +1 = robot's left
        self.bin_side = side
        set_mocap(data, self._bin, (rng.uniform(-0.3, 0.6), side * rng.uniform(1.3, 1.8), 0.0), rng.uniform(-0.5, 0.5))
        cloth_pos = (
            table_x - TABLE_HALF[0] + 0.25 + rng.uniform(0.0, 0.1),
            table_y + rng.uniform(-0.15, 0.15),
            TABLE_H + CLOTH_HALF[2] + 0.001,
        )
        set_free(data, self._cloth, cloth_pos, rng.uniform(-0.4, 0.4))
        return StartPose(rng.uniform(-0.1, 0.0), rng.uniform(-0.05, 0.05), rng.uniform(-0.1, 0.1))

    def evaluate(self, model: mujoco.MjModel, data: mujoco.MjData) -> Evaluation:
        cloth = data.qpos[self._cloth : self._cloth + 3]
        local = to_local(cloth, data.mocap_pos[self._bin], data.mocap_quat[self._bin])
        inside = abs(local[0]) < BIN_INNER_HALF[0] and abs(local[1]) < BIN_INNER_HALF[1]
        below_rim = 0.0 < local[2] < BIN_H
        return Evaluation(
            bool(inside and below_rim),
            {
                "cloth_bin_dx": float(local[0]),
                "cloth_bin_dy": float(local[1]),
                "cloth_bin_dz": float(local[2]),
                "bin_side": float(np.sign(data.mocap_pos[self._bin][1])),
            },
        )
