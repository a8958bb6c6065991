"""Test-wide set-up: the RB-Y1M model (the repository's copy unless $HOMMI_RBY1_MJCF names another), headless GL,
free ports."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


@pytest.fixture(scope="session")
def mjcf_path() -> Path:
    from common.robot_model import resolve_mjcf

    return resolve_mjcf()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def port() -> int:
    return free_port()
