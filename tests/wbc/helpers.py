"""Small builders shared by the WBC tests (targets, controllers, rollouts on the kinematic test plant)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from common.schemas import WbcTarget
from services.wbc.config import WbcConfig
from services.wbc.controller import WholeBodyController
from services.wbc.ik_model import IkModel
from services.wbc.plant import KinematicPlant
from services.wbc.trajectories import Start

F64 = NDArray[np.float64]
MS = 1_000_000
TARGET_PERIOD_NS = 100 * MS


def make(
    ik: IkModel, plant_kw: dict[str, Any] | None = None, **cfg_kw: Any
) -> tuple[WholeBodyController, KinematicPlant, Start]:
    """A controller with ``WbcConfig(**cfg_kw)``, a kinematic test plant and the plant's start TCP poses."""
    ctrl = WholeBodyController(WbcConfig(**cfg_kw), ik)
    plant = KinematicPlant(ik, **(plant_kw or {}))
    s = plant.state(0)
    return ctrl, plant, Start(np.array(s.ee_left), np.array(s.ee_right), plant.base.copy())


def target(
    seq: int,
    start_ns: int,
    left: F64,
    right: F64,
    *,
    look_at: F64 | None = None,
    widths: tuple[float, float] = (0.08, 0.08),
    duration_ns: int = TARGET_PERIOD_NS,
    hold: bool = False,
) -> WbcTarget:
    look = np.array([2.0, 0.0, 0.6]) if look_at is None else look_at
    return WbcTarget(
        seq=seq,
        start_ns=start_ns,
        duration_ns=duration_ns,
        ee_left=np.asarray(left, dtype=np.float64),
        ee_right=np.asarray(right, dtype=np.float64),
        look_at=np.asarray(look, dtype=np.float64),
        gripper_widths=np.array(widths),
        hold=hold,
    )


def constant_stream(
    left: F64, right: F64, seconds: float, *, first_seq: int = 1, t0_ns: int = 0, **kw: Any
) -> list[WbcTarget]:
    """A 10 Hz stream that keeps asking for the same poses (keeps the watchdog fed)."""
    n = round(seconds * 10)
    return [target(first_seq + k, t0_ns + k * TARGET_PERIOD_NS, left, right, **kw) for k in range(n)]


def shifted(pose: F64, dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> F64:
    out = np.array(pose, dtype=np.float64)
    out[:3] += (dx, dy, dz)
    return out
