"""Shared sim fixtures: small cameras (tests do not need 512x512) and one empty-scene plant per session."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest

from common.robot_model import COMMAND_JOINTS
from common.schemas import RobotCommand
from services.sim.config import CameraConfig, CamerasConfig, SimConfig
from services.sim.plant import SimPlant


def small_cameras(**head: Any) -> CamerasConfig:
    h = {"width": 64, "height": 48, "streams": ["rgb", "depth", "pointmap"], **head}
    return CamerasConfig(
        head=CameraConfig(**h),
        wrist_left=CameraConfig(width=32, height=32, fovy_deg=100.0),
        wrist_right=CameraConfig(width=32, height=32, fovy_deg=100.0),
    )


def sim_config(**kw: Any) -> SimConfig:
    kw.setdefault("cameras", small_cameras())
    return SimConfig(**kw)


def command(
    plant: SimPlant,
    *,
    q: np.ndarray | None = None,
    dq: np.ndarray | None = None,
    v: tuple[float, float, float] = (0.0, 0.0, 0.0),
    widths: tuple[float, float] = (0.1, 0.1),
    seq: int = 0,
    mode: str = "track",
    names: tuple[str, ...] = COMMAND_JOINTS,
) -> RobotCommand:
    """A RobotCommand holding the start posture unless told otherwise."""
    n = len(names)
    return RobotCommand(
        seq=seq,
        stamp_ns=plant.t_ns,
        joint_names=names,
        q=plant.initial_q if q is None else q,
        dq=np.zeros(n) if dq is None else dq,
        base_velocity=np.array(v, dtype=float),
        gripper_widths=np.array(widths, dtype=float),
        mode=mode,  # type: ignore[arg-type]
    )


@pytest.fixture(scope="session")
def empty_plant() -> Iterator[SimPlant]:
    p = SimPlant(sim_config())
    yield p
    p.close()


@pytest.fixture
def plant(empty_plant: SimPlant) -> SimPlant:
    """The session's empty-scene plant, reset to its start."""
    empty_plant.reset()
    return empty_plant
