"""Configuration of the policy server."""

from __future__ import annotations

from pydantic import Field, field_validator

from common.config import ServiceConfig
from common.keys import check_id
from services.policy_server.backend import BackendConfig


class PolicyServerConfig(ServiceConfig):
    """A detached policy server: runs on the robot host or on a remote GPU box as a zenoh client of the
    robot's router. It never reads its own clock for action times (they are anchored to the observation)."""

    backend: BackendConfig = Field(default_factory=BackendConfig)
    warmup: bool = Field(default=True, description="run the backend once before declaring liveliness")
    stats_window: int = Field(default=200, gt=1, description="inferences in the windowed latency percentiles")
    stats_skip: int = Field(default=3, ge=0, description="first inferences excluded from the percentiles")
    clients: list[str] = Field(
        default_factory=list,
        description="client ids served (policy/obs/<client>); empty: any client. Windows from other clients are "
        "counted (requests_unknown_client) and never decoded",
    )
    max_request_hz: float = Field(
        default=40.0, gt=0, description="per client: windows arriving faster than this are dropped (counted)"
    )
    client_restart_s: float = Field(
        default=1.0,
        gt=0,
        description="a client silent this long whose request ids start over (a restarted bridge) is served "
        "again; a lower id sooner is out of order (e.g. a second bridge with the same client id)",
    )

    @field_validator("clients")
    @classmethod
    def _clients(cls, v: list[str]) -> list[str]:
        for c in v:
            check_id(c, "client id")
        return v
