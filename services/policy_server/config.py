"""Configuration of the policy server."""

from __future__ import annotations

from pydantic import Field

from common.config import ServiceConfig
from services.policy_server.backend import BackendConfig


class PolicyServerConfig(ServiceConfig):
    """A detached policy server: runs on the robot host or on a remote GPU box as a zenoh client of the
    robot's router. It never reads its own clock for action times (they are anchored to the observation)."""

    backend: BackendConfig = Field(default_factory=BackendConfig)
    warmup: bool = Field(default=True, description="run the backend once before declaring liveliness")
    stats_window: int = Field(default=200, gt=1, description="inferences in the windowed latency percentiles")
    stats_skip: int = Field(default=3, ge=0, description="first inferences excluded from the percentiles")
