"""Whole-body controller: the HoMMI paper's constraint-aware differential IK (mink) at 100 Hz.

Public API (no zenoh): ``WbcConfig``, ``build_ik_model``, ``WholeBodyController`` (``set_target``, ``step``),
``Plant`` / ``KinematicPlant`` and ``rollout`` for closed loops, ``InvariantMonitor`` for the guarantees.
The service is ``services.wbc.service.run``; the benchmark ``python -m services.wbc.bench``.
"""

from common.robot_interface import Plant
from services.wbc.config import WbcConfig
from services.wbc.controller import StateError, StepInfo, WholeBodyController
from services.wbc.ik_model import IkModel, build_ik_model
from services.wbc.invariants import InvariantMonitor, InvariantReport
from services.wbc.plant import READY_POSE, KinematicPlant
from services.wbc.rollout import RolloutLog, rollout

__all__ = [
    "READY_POSE",
    "IkModel",
    "InvariantMonitor",
    "InvariantReport",
    "KinematicPlant",
    "Plant",
    "RolloutLog",
    "StateError",
    "StepInfo",
    "WbcConfig",
    "WholeBodyController",
    "build_ik_model",
    "rollout",
]
