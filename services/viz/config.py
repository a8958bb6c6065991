"""Config of the live viewer service (``viz:`` section of a deployment file)."""

from __future__ import annotations

from pydantic import Field, field_validator

from common.config import ServiceConfig
from viz.config import DrawConfig

PIPELINE_SERVICES = ("sim", "wbc", "exec_bridge", "policy_server")


class VizConfig(ServiceConfig):
    """Live viewer: subscribes to the pipeline's streams (latest-only), draws them with rerun at bounded rates and
    serves the rerun web viewer. It never joins the lockstep clock, so it can never slow the pipeline."""

    draw: DrawConfig = Field(default_factory=DrawConfig)
    bind: str = Field(default="0.0.0.0", description="interface of the gRPC stream (the web page: all interfaces)")
    grpc_port: int = Field(default=9876, gt=0, lt=65536, description="rerun gRPC stream port")
    web_port: int = Field(default=9090, gt=0, lt=65536, description="rerun web viewer port")
    advertise_host: str | None = Field(
        default=None, description="host name or address browsers use to reach this machine (default: host name)"
    )
    cors_allow_origin: list[str] = Field(
        default_factory=list, description="extra browser origins allowed to read the stream (e.g. https://*.lab)"
    )
    memory_limit: str = Field(default="256MiB", description="data the server keeps for late viewers (oldest dropped)")
    newest_first: bool = Field(
        default=True, description="a viewer that connects late gets the newest data first (a live picture at once)"
    )
    save: str | None = Field(default=None, description="also write everything drawn to this .rrd file")
    tick_hz: float = Field(default=20.0, gt=0, le=200, description="drawing loop rate (wall clock)")
    health_period_s: float = Field(default=1.0, gt=0, description="how often the services' health is queried")
    health_timeout_s: float = Field(default=0.5, gt=0, description="wait for one health answer")
    health_services: list[str] = Field(
        default_factory=lambda: list(PIPELINE_SERVICES), description="services whose health is drawn"
    )
    policy_clients: str = Field(default="*", description="client ids whose action chunks are drawn (key chunk)")
    nice: int = Field(default=10, ge=0, le=19, description="lower the viewer's CPU priority below the pipeline's")

    @field_validator("clock")
    @classmethod
    def _wall_only(cls, v: str) -> str:
        if v != "wall":
            raise ValueError(
                "the viewer never joins the lockstep clock (it would make the sim wait for it): set viz.clock: wall"
            )
        return v
