"""``empty``: the robot on an empty floor. There is no task: the predicate never succeeds."""

from __future__ import annotations

import mujoco
import numpy as np

from services.sim.scenes.base import Scene, StartPose


class EmptyScene(Scene):
    name = "empty"

    def build(self, spec: mujoco.MjSpec) -> None:
        return None

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        return StartPose()
