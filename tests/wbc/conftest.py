"""Fixtures of the WBC tests: one IK model per session (building it compiles the MJCF)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from common.robot_model import kinematic_model
from services.wbc.ik_model import IkModel, build_ik_model


@pytest.fixture(scope="session")
def ik(mjcf_path: Path) -> IkModel:
    return build_ik_model(str(mjcf_path))


@pytest.fixture(scope="session")
def full_model(mjcf_path: Path) -> mujoco.MjModel:
    """The whole MJCF with the shared edits only (planar base, TCP and head sites): the reference for FK."""
    return kinematic_model(str(mjcf_path), "the FK reference")[0]
