"""A small test scene in the robot sim's scene interface (``simhuman.world.TaskScene``): a table (mocap) and a
0.2 kg block with a 16 mm pinch fold on top of it (free body), like the laundry cloth's folds. Not a task: tests
judge it themselves."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

TABLE_TOP_Z = 0.75
BLOCK_HALF = (0.06, 0.1, 0.015)
FOLD_HALF = (0.05, 0.008, 0.02)
OBJECT_BITS = 3  # as the robot sim's scene objects: touch the hands, the floor and each other


@dataclass
class StartPose:
    x: float = 0.0
    y: float = 0.0
    yaw: float = 0.0


@dataclass(frozen=True)
class State:
    poses: dict


class BlockScene:
    name = "test_block"

    def __init__(self, block_xy: tuple[float, float] = (0.6, 0.2)) -> None:
        self.block_xy = block_xy

    def build(self, spec: mujoco.MjSpec) -> None:
        t = spec.worldbody.add_body()
        t.name = "table"
        t.mocap = True
        g = t.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = np.array([0.3, 0.5, 0.02])
        g.pos = np.array([0.0, 0.0, TABLE_TOP_Z - 0.02])
        g.rgba = np.array([0.55, 0.4, 0.25, 1.0])
        g.contype = g.conaffinity = OBJECT_BITS
        b = spec.worldbody.add_body()
        b.name = "block"
        b.add_freejoint().name = "block_free"
        for name, half, pos, mass in (
            ("block_geom", BLOCK_HALF, (0.0, 0.0, 0.0), 0.18),
            ("block_fold", FOLD_HALF, (0.0, 0.0, BLOCK_HALF[2] + FOLD_HALF[2]), 0.02),
        ):
            g = b.add_geom()
            g.name = name
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = np.array(half)
            g.pos = np.array(pos)
            g.mass = mass
            g.rgba = np.array([0.2, 0.35, 0.8, 1.0])
            g.contype = g.conaffinity = OBJECT_BITS
            g.friction = np.array([1.5, 0.005, 0.0001])
            g.condim = 4

    def bind(self, model: mujoco.MjModel) -> None:
        self._table = int(model.body_mocapid[model.body("table").id])
        self._block_q = int(model.jnt_qposadr[model.joint("block_free").id])
        self._block_b = int(model.body("block").id)

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        data.mocap_pos[self._table] = (0.7, 0.0, 0.0)
        data.mocap_quat[self._table] = (1.0, 0.0, 0.0, 0.0)
        x, y = self.block_xy
        data.qpos[self._block_q : self._block_q + 7] = (x, y, TABLE_TOP_Z + BLOCK_HALF[2] + 0.001, 1, 0, 0, 0)
        return StartPose()

    def bind_state(self, model: mujoco.MjModel) -> None:
        pass

    def state(self, model: mujoco.MjModel, data: mujoco.MjData) -> State:
        return State({"block": np.concatenate([data.xpos[self._block_b], data.xquat[self._block_b]])})

    @property
    def fold_top(self) -> np.ndarray:
        x, y = self.block_xy
        return np.array([x, y, TABLE_TOP_Z + 2 * BLOCK_HALF[2] + 2 * FOLD_HALF[2] + 0.001])
