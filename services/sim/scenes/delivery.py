"""``delivery`` (paper: carry a box, search for a trolley, navigate across the room, place the box on it).

Layout (seeded): a 6 x 6 m walled room centred on the origin; the robot starts anywhere in it with any yaw; the
box waits on a stand 0.75 m in front of the robot's start (grippers reach it without driving); the trolley stands
at a random place and yaw at least 1.5 m from the start, usually out of the head camera's initial view.

The trolley is a **rigid proxy** (a mocap table, 0.6 x 0.45 m top at 0.65 m with a 3 cm lip): its wheels are
not simulated and it does not roll. The box is a rigid 30 x 24 x 20 cm, 1 kg free body.

Success: the box rests on the trolley top (centre inside the top, bottom within 3 cm of it) and is still.
"""

from __future__ import annotations

import mujoco
import numpy as np

from services.sim.scenes.base import (
    Evaluation,
    Scene,
    StartPose,
    add_box,
    add_table,
    free_qpos,
    material,
    mocap_id,
    set_free,
    set_mocap,
    to_local,
)

ROOM_HALF = 3.0
WALL_H = 1.2
BOX_HALF = (0.15, 0.12, 0.10)
STAND_HALF = (0.15, 0.15)
STAND_H = 0.62
TROLLEY_HALF = (0.3, 0.225)
TROLLEY_H = 0.65
LIP = 0.03
START_MARGIN = 1.1  # keeps the box stand (0.9 m ahead of the robot) inside the room
MIN_TROLLEY_DIST = 1.5  # from the robot's start
MIN_STAND_DIST = 1.0  # from the box stand


class DeliveryScene(Scene):
    name = "delivery"

    def build(self, spec: mujoco.MjSpec) -> None:
        wall = material(spec, "delivery_wall", (0.8, 0.78, 0.72, 1.0), checker=True)
        metal = material(spec, "delivery_trolley", (0.3, 0.32, 0.35, 1.0), checker=True)
        card = material(spec, "delivery_box", (0.72, 0.55, 0.35, 1.0), checker=True)
        stand = material(spec, "delivery_stand", (0.4, 0.4, 0.45, 1.0))
        t = 0.05
        walls: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float]], ...] = (
            ("wall_px", (ROOM_HALF + t, 0, WALL_H / 2), (t, ROOM_HALF + 2 * t, WALL_H / 2)),
            ("wall_nx", (-ROOM_HALF - t, 0, WALL_H / 2), (t, ROOM_HALF + 2 * t, WALL_H / 2)),
            ("wall_py", (0, ROOM_HALF + t, WALL_H / 2), (ROOM_HALF, t, WALL_H / 2)),
            ("wall_ny", (0, -ROOM_HALF - t, WALL_H / 2), (ROOM_HALF, t, WALL_H / 2)),
        )
        for name, pos, half in walls:
            add_box(spec.worldbody, name, half, pos, wall)
        add_table(spec, "trolley", TROLLEY_HALF, TROLLEY_H, metal)
        trolley = spec.body("trolley")
        hx, hy = TROLLEY_HALF
        for i, (pos, half) in enumerate(
            (
                ((hx, 0, TROLLEY_H + LIP / 2), (0.01, hy, LIP / 2)),
                ((-hx, 0, TROLLEY_H + LIP / 2), (0.01, hy, LIP / 2)),
                ((0, hy, TROLLEY_H + LIP / 2), (hx, 0.01, LIP / 2)),
                ((0, -hy, TROLLEY_H + LIP / 2), (hx, 0.01, LIP / 2)),
            )
        ):
            add_box(trolley, f"trolley_lip{i}", half, pos, metal)
        add_table(spec, "stand", STAND_HALF, STAND_H, stand)
        box = spec.worldbody.add_body()
        box.name = "box"
        box.add_freejoint().name = "box_free"
        add_box(box, "box_geom", BOX_HALF, (0, 0, 0), card, mass=1.0)

    def bind(self, model: mujoco.MjModel) -> None:
        self._trolley = mocap_id(model, "trolley")
        self._stand = mocap_id(model, "stand")
        self._box = free_qpos(model, "box")
        self._box_dof = int(model.jnt_dofadr[model.body_jntadr[model.body("box").id]])

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        lim = ROOM_HALF - START_MARGIN
        start = StartPose(rng.uniform(-lim, lim), rng.uniform(-lim, lim), rng.uniform(-np.pi, np.pi))
        fwd = np.array([np.cos(start.yaw), np.sin(start.yaw)])
        sx, sy = np.array([start.x, start.y]) + 0.75 * fwd
        for _ in range(1000):
            tx, ty = rng.uniform(-ROOM_HALF + 0.6, ROOM_HALF - 0.6, size=2)
            if (
                np.hypot(tx - start.x, ty - start.y) >= MIN_TROLLEY_DIST
                and np.hypot(tx - sx, ty - sy) >= MIN_STAND_DIST
            ):
                break
        set_mocap(data, self._trolley, (tx, ty, 0.0), rng.uniform(-np.pi, np.pi))
        set_mocap(data, self._stand, (sx, sy, 0.0), start.yaw)
        set_free(data, self._box, (sx, sy, STAND_H + BOX_HALF[2] + 0.001), start.yaw + rng.uniform(-0.2, 0.2))
        return start

    def evaluate(self, model: mujoco.MjModel, data: mujoco.MjData) -> Evaluation:
        box = data.qpos[self._box : self._box + 3]
        local = to_local(box, data.mocap_pos[self._trolley], data.mocap_quat[self._trolley])
        gap = local[2] - BOX_HALF[2] - TROLLEY_H
        speed = float(np.linalg.norm(data.qvel[self._box_dof : self._box_dof + 3]))
        on_top = abs(local[0]) < TROLLEY_HALF[0] and abs(local[1]) < TROLLEY_HALF[1] and -0.01 < gap < 0.03
        return Evaluation(
            bool(on_top and speed < 0.05),
            {
                "box_trolley_dx": float(local[0]),
                "box_trolley_dy": float(local[1]),
                "box_gap": float(gap),
                "box_speed": speed,
            },
        )
