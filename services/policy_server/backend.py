"""The one small interface every policy backend implements, and the registry that names them.

A backend turns an observation window (robot odometry frame, ``common.schemas.ObservationWindow``) into
actions ``(T_p, 23)`` in the odometry frame (``common.action_layout``), due at ``anchor + (i+1) * dt``.
Model-specific frames (left-gripper frame, normalisation, 6D) stay inside the backend. Chunking, timing and
recording are the server's business, not the backend's.

Backends are named in config (``backend.name``) and built lazily, so the server imports torch only when a
learned backend is chosen.
"""

from __future__ import annotations

import importlib
from typing import Any, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common.errors import ConfigError, options
from common.schemas import ObservationWindow


class BackendMeta(BaseModel):
    """What a backend serves. ``obs_spec`` maps an input name to its per-step shape:
    ``rgb/<camera>`` -> (H, W, 3) uint8 and ``pointmap/<camera>`` -> (h, w, 3) float32 camera-frame points."""

    model_config = ConfigDict(frozen=True)

    model_id: str
    dt_ns: int = Field(default=50_000_000, gt=0, description="action spacing (20 Hz)")
    obs_steps: int = Field(default=2, gt=0, description="T_o")
    obs_dt_ns: int = Field(default=50_000_000, gt=0, description="spacing of observation steps")
    action_horizon: int = Field(default=32, gt=0, description="T_p")
    obs_spec: dict[str, tuple[int, ...]] = Field(default_factory=dict)
    head_pose: bool = Field(
        default=False,
        description="infer returns (T_p, 30): the 23-D actions, then a 6-DoF head pose (x y z qw qx qy qz, "
        "odometry) per action, sent as ActionChunk.head_pose (the rgb_only baseline)",
    )


@runtime_checkable
class PolicyBackend(Protocol):
    """Observation window in, action chunk out."""

    @property
    def meta(self) -> BackendMeta: ...

    def warmup(self) -> None:
        """Run once on a representative input so the first real request is not slow."""

    def infer(self, obs: ObservationWindow) -> np.ndarray:
        """Actions (action_horizon, 23), float64, odometry frame ((action_horizon, 30) with ``meta.head_pose``).
        Raise ``PolicyError`` on failure."""

    def reset(self) -> None:
        """Forget episode state (called before the first window of a new episode, ``ObservationWindow.episode``)."""


class BackendConfig(BaseModel):
    """``name`` picks the backend; ``options`` is validated by the backend's own config model."""

    model_config = ConfigDict(extra="forbid")

    name: str = "scripted"
    options: dict[str, Any] = Field(default_factory=dict)


#: name -> "module:factory"; the factory takes the ``options`` dict and returns a PolicyBackend.
BACKENDS: dict[str, str] = {
    "scripted": "services.policy_server.backends.scripted:make_backend",
    "hold": "services.policy_server.backends.hold:make_backend",
    "expert": "services.policy_server.backends.expert:make_backend",
    "hommi": "services.policy_server.backends.hommi:make_backend",
}


def make_backend(cfg: BackendConfig) -> PolicyBackend:
    target = BACKENDS.get(cfg.name)
    if target is None:
        raise ConfigError(f"unknown policy backend {cfg.name!r}; valid: {options(BACKENDS)}")
    module, _, attr = target.partition(":")
    factory = getattr(importlib.import_module(module), attr)
    backend = factory(cfg.options)
    if not isinstance(backend, PolicyBackend):
        raise ConfigError(f"backend {cfg.name!r} does not implement PolicyBackend")
    return backend
