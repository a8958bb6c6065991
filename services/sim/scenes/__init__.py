"""Task scenes by name (``SimConfig.scene``): ``empty`` and the paper's three tasks."""

from __future__ import annotations

from common.errors import ConfigError, options
from services.sim.scenes.base import Scene, StartPose
from services.sim.scenes.delivery import DeliveryScene
from services.sim.scenes.empty import EmptyScene
from services.sim.scenes.laundry import LaundryScene
from services.sim.scenes.tablescape import TablescapeScene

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
