"""Test-wide set-up: the RB-Y1M model from ../shared (or $HOMMI_RBY1_MJCF), headless GL, free ports."""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
_DEFAULT_MJCF = REPO.parent / "shared" / "models" / "rby1m" / "model_v1.2.xml"
os.environ.setdefault("HOMMI_RBY1_MJCF", str(_DEFAULT_MJCF))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", "egl")


@pytest.fixture(scope="session")
def mjcf_path() -> Path:
    p = Path(os.environ["HOMMI_RBY1_MJCF"])
    if not p.is_file():
        raise FileNotFoundError(f"RB-Y1M model not found at {p}; set HOMMI_RBY1_MJCF")
    return p


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture
def port() -> int:
    return free_port()
