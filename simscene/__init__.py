"""The task scenes in MuJoCo, a library shared by the robot sim (``services.sim``) and the simulated human
(``simhuman``): per scene the bodies (added to any ``MjSpec``), the seeded layout, the state and the collision bits
(``simscene.bits``). By name (``SimConfig.scene``): ``empty`` and the paper's three tasks. The task logic
(dimensions, layouts, predicates, the expert) is ``tasks``; nothing here depends on the robot."""

from __future__ import annotations

from common.errors import ConfigError, options
from simscene.base import Scene, StartPose
from simscene.delivery import DeliveryScene
from simscene.empty import EmptyScene
from simscene.laundry import LaundryScene
from simscene.tablescape import TablescapeScene

SCENES: dict[str, type[Scene]] = {s.name: s for s in (EmptyScene, LaundryScene, DeliveryScene, TablescapeScene)}


def make_scene(name: str) -> Scene:
    """A fresh scene object by name; ``ConfigError`` lists the valid names."""
    cls = SCENES.get(name)
    if cls is None:
        raise ConfigError(f"unknown scene {name!r}; valid: {options(SCENES)}")
    return cls()


__all__ = [
    "SCENES",
    "DeliveryScene",
    "EmptyScene",
    "LaundryScene",
    "Scene",
    "StartPose",
    "TablescapeScene",
    "make_scene",
]
