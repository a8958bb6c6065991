"""A backend that holds the current pose: every action repeats the latest observed TCP poses, a gaze point 1 m
ahead of the head, and the current gripper widths. For bring-up on the real robot (the pipeline runs, nothing
moves) and for transport benchmarks (inference takes microseconds)."""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common import action_layout as al
from common.geometry import point_ahead, pose7_to_T
from common.robot_model import HEAD_FORWARD_AXIS
from common.schemas import ObservationWindow
from services.policy_server.backend import BackendMeta


class HoldOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    model_id: str = "hold-v1"
    horizon: int = Field(default=32, gt=0)
    dt_ms: float = Field(default=50.0, gt=0)
    obs_spec: dict[str, tuple[int, ...]] = Field(default_factory=dict)


class HoldBackend:
    def __init__(self, opts: HoldOptions) -> None:
        self.opts = opts
        self._meta = BackendMeta(
            model_id=opts.model_id,
            dt_ns=int(opts.dt_ms * 1e6),
            action_horizon=opts.horizon,
            obs_spec=dict(opts.obs_spec),
        )

    @property
    def meta(self) -> BackendMeta:
        return self._meta

    def warmup(self) -> None:
        return None

    def reset(self) -> None:
        return None

    def infer(self, obs: ObservationWindow) -> np.ndarray:
        gaze = point_ahead(obs.head_pose[-1], HEAD_FORWARD_AXIS)
        row = al.pack(pose7_to_T(obs.ee_left[-1]), pose7_to_T(obs.ee_right[-1]), gaze, obs.gripper_widths[-1])
        return np.repeat(row[None], self.opts.horizon, axis=0)


def make_backend(options: dict[str, object]) -> HoldBackend:
    return HoldBackend(HoldOptions.model_validate(options))
