"""``delivery`` in MuJoCo: walls, the box stand and the trolley proxy (mocap), the box (free body). Layout,
dimensions, predicate and expert live in ``tasks.delivery``."""

from __future__ import annotations

from typing import ClassVar

import mujoco
import numpy as np

from services.sim.scenes.base import (
    PINCH_TORSIONAL,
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
from tasks import delivery as task


class DeliveryScene(Scene):
    name = "delivery"
    task = task
    furniture = ("trolley", "stand")
    furniture_geom_prefixes = ("wall_",)
    objects: ClassVar[dict[str, str]] = {"box": "box"}

    def build(self, spec: mujoco.MjSpec) -> None:
        wall = material(spec, "delivery_wall", (0.8, 0.78, 0.72, 1.0), checker=True)
        metal = material(spec, "delivery_trolley", (0.3, 0.32, 0.35, 1.0), checker=True)
        card = material(spec, "delivery_box", (0.72, 0.55, 0.35, 1.0), checker=True)
        stand = material(spec, "delivery_stand", (0.4, 0.4, 0.45, 1.0))
        t, r, h = task.WALL_T, task.ROOM_HALF, task.WALL_H
        walls: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
            ("wall_px", (r + t, 0, h / 2), (t, r + 2 * t, h / 2)),
            ("wall_nx", (-r - t, 0, h / 2), (t, r + 2 * t, h / 2)),
            ("wall_py", (0, r + t, h / 2), (r, t, h / 2)),
            ("wall_ny", (0, -r - t, h / 2), (r, t, h / 2)),
        )
        for name, pos, half in walls:
            add_box(spec.worldbody, name, half, pos, wall)
        add_table(spec, "trolley", task.TROLLEY_HALF, task.TROLLEY_H, metal)
        trolley = spec.body("trolley")
        hx, hy = task.TROLLEY_HALF
        lip, th = task.LIP, task.TROLLEY_H
        for i, (pos, half) in enumerate(
            (
                ((hx, 0, th + lip / 2), (0.01, hy, lip / 2)),
                ((-hx, 0, th + lip / 2), (0.01, hy, lip / 2)),
                ((0, hy, th + lip / 2), (hx, 0.01, lip / 2)),
                ((0, -hy, th + lip / 2), (hx, 0.01, lip / 2)),
            )
        ):
            add_box(trolley, f"trolley_lip{i}", half, pos, metal)
        add_table(spec, "stand", task.STAND_HALF, task.STAND_H, stand)
        box = spec.worldbody.add_body()
        box.name = "box"
        box.add_freejoint().name = "box_free"
        add_box(box, "box_geom", task.BOX_HALF, (0, 0, 0), card, mass=task.BOX_MASS - 2 * task.FLAP_MASS)
        fz = task.FLAP_HALF[2]
        for side, sy in (("left", 1.0), ("right", -1.0)):
            add_box(
                box,
                f"box_flap_{side}",
                task.FLAP_HALF,
                (0.0, sy * task.FLAP_Y, task.BOX_HALF[2] + fz),
                card,
                mass=task.FLAP_MASS,
                friction=1.5,
                torsional=PINCH_TORSIONAL,
            )

    def bind(self, model: mujoco.MjModel) -> None:
        self._trolley = mocap_id(model, "trolley")
        self._stand = mocap_id(model, "stand")
        self._box = free_qpos(model, "box")

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        lay = task.sample_layout(rng)
        set_mocap(data, self._trolley, (lay.trolley.x, lay.trolley.y, 0.0), lay.trolley.yaw)
        set_mocap(data, self._stand, (lay.stand.x, lay.stand.y, 0.0), lay.stand.yaw)
        set_free(data, self._box, (lay.box.x, lay.box.y, lay.box_z), lay.box.yaw)
        return StartPose(*lay.start)
