"""MuJoCo simulation of the RB-Y1M and its cameras behind the robot interface (issue 3).

In-process use (no zenoh): ``SimPlant`` (physics, commands, state, cameras) and ``SimLoop`` (the control-step
sequence with camera scheduling and delivery latency). The service (``python -m services.sim``) wires a
``SimLoop`` to zenoh in wall-clock or lockstep mode (``services.sim.service``).
"""

from __future__ import annotations

import os

# Headless rendering: EGL (Mesa) works on the CI machine, GLFW/OSMesa do not. Must precede `import mujoco`.
os.environ.setdefault("MUJOCO_GL", "egl")

from services.sim.config import SimConfig
from services.sim.loop import SimLoop, TickOutput
from services.sim.plant import SimPlant

__all__ = ["SimConfig", "SimLoop", "SimPlant", "TickOutput"]
