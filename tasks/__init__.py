"""Task logic shared by the sim, the expert policy backend and (later) a simulated human: per task
(``laundry``, ``delivery``, ``tablescape``) the dimensions, seeded layouts, the success predicate on a
``SceneState`` and the expert's whole-episode ``HandEyePlan`` in the odometry frame. numpy only: no MuJoCo,
no zenoh, no service.

A task module provides ``NAME``, ``TIMEOUT_S``, ``sample_layout(rng)``, ``success(state) -> Verdict`` and
``expert_plan(initial_state, t0_ns) -> HandEyePlan``.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from common.errors import ConfigError, options

TASKS = ("laundry", "delivery", "tablescape")


def get_task(name: str) -> ModuleType:
    """The task module ``tasks.<name>``; ``ConfigError`` lists the valid names."""
    if name not in TASKS:
        raise ConfigError(f"unknown task {name!r}; valid: {options(TASKS)}")
    return importlib.import_module(f"tasks.{name}")


__all__ = ["TASKS", "get_task"]
