"""Configuration of the camera driver (pydantic v2; every field documented, unknown fields rejected).

Geometry (intrinsics, stereo extrinsics, mounts, output views) and per-camera latency live in the robot's
calibration file (``common.calibration``), never here; this file says which device is which camera and how to
run them.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from common.config import ServiceConfig
from services.drivers.cameras.source import SourceConfig

StreamKind = Literal["rgb", "depth", "pointmap"]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class StereoSettings(_Section):
    """How the head pair is synchronised and matched."""

    sync: Literal["hardware", "software"] = Field(
        default="hardware",
        description="hardware: the left camera free-runs and triggers the right over a line; software: the "
        "driver sends both a TriggerSoftware command every period",
    )
    pair_tolerance_ms: float = Field(default=2.0, gt=0, le=50, description="max capture-time difference of a pair")
    resync_after: int = Field(default=10, ge=1, description="consecutive unpaired frames before a clock resync")
    matcher: str = Field(
        default="sgbm", description="stereo matcher: 'sgbm' (CPU) or a plug-in 'module:factory' (common.stereo)"
    )
    matcher_options: dict[str, Any] = Field(default_factory=dict, description="options of the matcher")
    margin_px: int | None = Field(
        default=None, ge=0, le=1024, description="extra columns matched left of the view; None = SGBM's search range"
    )
    depth_scale: Literal[1.0, 0.5] = Field(
        default=1.0, description="match at this fraction of the view's resolution (0.5: 4x cheaper, depth upsampled)"
    )
    min_depth_m: float = Field(default=0.1, ge=0, description="nearer depth is 'no point' (policy mask: 0.1 m)")
    max_depth_m: float = Field(default=4.0, gt=0, description="farther depth is 'no point' (policy mask: 4.0 m)")

    @model_validator(mode="after")
    def _range(self) -> StereoSettings:
        if self.min_depth_m >= self.max_depth_m:
            raise ValueError(f"min_depth_m {self.min_depth_m} must be < max_depth_m {self.max_depth_m}")
        return self


class CamerasConfig(ServiceConfig):
    """Real cameras of the RB-Y1 (head stereo pair + wrist cameras) publishing the sim's CameraFrame streams."""

    calibration: str = Field(description="the robot's calibration file (python -m calibration solve ...)")
    sources: dict[str, SourceConfig] = Field(
        description="physical camera name (a key of the calibration's 'cameras') -> device (genicam | uvc)"
    )
    streams: dict[str, list[StreamKind]] = Field(
        default_factory=lambda: {"head": ["rgb", "depth", "pointmap"], "wrist_left": ["rgb"], "wrist_right": ["rgb"]},
        description="published camera id (a key of the calibration's 'outputs') -> streams",
    )
    rate_hz: float = Field(default=20.0, gt=0, le=120, description="frame rate of every camera")
    gentl_producers: list[str] = Field(
        default_factory=list, description="GenTL producer .cti files; empty = every .cti in $GENICAM_GENTL64_PATH"
    )
    stereo: StereoSettings = Field(default_factory=StereoSettings)
    supersample: int = Field(default=2, ge=1, le=4, description="remap at this multiple, then INTER_AREA down")
    read_timeout_s: float = Field(default=0.2, gt=0, le=5, description="one read's timeout")
    stall_s: float = Field(default=1.0, gt=0, le=30, description="no frame for this long: treat as disconnected")
    reconnect_s: float = Field(default=1.0, gt=0, le=60, description="retry period for a missing camera")
    clock_sync_s: float = Field(default=1.0, gt=0, le=60, description="device clock latch period")
    max_state_age_ms: float = Field(
        default=20.0, ge=0, description="a frame newer than the newest robot state by more than this gets no pose"
    )
    health_period_s: float = Field(default=0.5, gt=0, description="period of the health / state update loop")

    @field_validator("streams")
    @classmethod
    def _streams(cls, v: dict[str, list[str]]) -> dict[str, list[str]]:
        for cam, kinds in v.items():
            if not kinds or len(set(kinds)) != len(kinds):
                raise ValueError(f"streams.{cam}: need at least one stream and no duplicates, got {kinds}")
        return v

    @model_validator(mode="after")
    def _wall(self) -> CamerasConfig:
        if self.clock != "wall":
            raise ValueError("the camera driver runs on the robot's wall clock; clock must be 'wall'")
        return self
