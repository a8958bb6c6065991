"""The sim publishes its scene as shapes (``SceneStatus.geoms``) and body poses (``.bodies``) for viewers."""

from __future__ import annotations

import numpy as np

from common import codec
from common.schemas import SceneStatus
from services.sim import SimConfig, SimLoop, SimPlant


def test_scene_status_carries_the_shapes_and_the_moving_bodies() -> None:
    plant = SimPlant(SimConfig(scene="laundry", seed=1))
    loop = SimLoop(plant)
    status = loop.tick().status
    assert status is not None
    assert {g.body for g in status.geoms} == {"table", "bin", "cloth"} == set(status.bodies)
    assert all(g.kind == "box" for g in status.geoms)
    assert not any(np.max(g.size) > 5.0 for g in status.geoms)  # the floor is left out
    robot = {plant.model.body(int(b)).name for b in plant.idx.robot_bodies}
    assert not robot & set(status.bodies)
    cloth = plant.model.body("cloth").id
    np.testing.assert_allclose(status.bodies["cloth"][:3], plant.data.xpos[cloth], atol=1e-9)
    back = codec.decode(codec.encode(status), SceneStatus)
    assert len(back.geoms) == len(status.geoms) and len(codec.encode(status)) < 8_000
