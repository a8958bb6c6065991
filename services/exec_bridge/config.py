"""Configuration of the execution bridge. All latencies, rates and thresholds live here, validated together."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from common.config import ServiceConfig


class CameraInput(BaseModel):
    """How to get a frame's capture time on the robot clock: ``capture`` trusts the frame's capture_ns
    (a device timestamp mapped to the robot clock), ``receive`` uses receive_ns; then ``latency_ms`` (the
    measured latency of that stream) is subtracted."""

    model_config = ConfigDict(extra="forbid")

    timestamp: Literal["capture", "receive"] = "receive"
    latency_ms: float = Field(default=0.0, ge=0.0)


class ExecBridgeConfig(ServiceConfig):
    """The real-time execution bridge between sensors, the policy server and the WBC."""

    client_id: str = Field(default="bridge", pattern=r"^[a-z0-9_]+$")
    policy_service: str = Field(default="policy_server", description="service name of the policy server")
    inputs: list[str] = Field(
        default_factory=lambda: ["rgb/head", "rgb/wrist_left", "rgb/wrist_right", "pointmap/head"],
        description="camera streams to subscribe to, '<rgb|pointmap>/<camera>'; must cover the policy's obs_spec",
    )
    cameras: dict[str, CameraInput] = Field(
        default_factory=lambda: {c: CameraInput(latency_ms=30.0) for c in ("head", "wrist_left", "wrist_right")}
    )
    anchor_camera: str = Field(default="head", description="its latest corrected frame time anchors a window")
    privileged: bool = Field(
        default=False,
        description="sim only: subscribe to the sim's SceneObjects and put the one nearest each window step into "
        "ObservationWindow.privileged (the expert backend needs it; a real robot has none)",
    )
    tick_hz: float = Field(default=100.0, gt=0, description="internal loop: replies, holds, watchdogs")
    target_hz: float = Field(default=10.0, gt=0)
    request_hz: float = Field(default=10.0, gt=0)
    target_duration_s: float = Field(default=0.1, gt=0)
    exec_latency_ms: float = Field(default=30.0, ge=0, description="actions due before now + this are dropped")
    overlap: Literal["replace", "crossfade"] = Field(
        default="replace",
        description="replace: a new chunk replaces the buffer from its first feasible action on; crossfade: the "
        "first crossfade_ms of the new chunk blend linearly from the old plan to the new one",
    )
    crossfade_ms: float = Field(default=100.0, ge=0)
    max_skew_ms: float = Field(default=30.0, gt=0, description="max |frame time - step time| for a window")
    max_obs_age_ms: float = Field(default=300.0, gt=0, description="anchor older than this: no request, hold")
    max_state_age_ms: float = Field(default=100.0, gt=0, description="robot state older than this: hold")
    state_extrapolate_ms: float = Field(default=20.0, ge=0, description="step after newest state: hold it this long")
    state_latency_ms: float = Field(default=0.0, ge=0, description="subtracted from robot state capture times")
    request_timeout_ms: float = Field(default=1000.0, gt=0, description="an unanswered request is given up")
    resume_blend_s: float = Field(default=0.3, ge=0, description="after a hold, blend from the held target")
    history_s: float = Field(default=2.0, gt=0.2, description="how much sensor history is kept")
    lockstep_policy_latency_ms: float = Field(
        default=100.0,
        ge=0,
        description="lockstep only: a reply counts as arrived this much sim time after sending",
    )
    lockstep_reply_timeout_s: float = Field(
        default=60.0,
        gt=0,
        description="lockstep only: how long the bridge (and with it the sim) waits for a due reply before it "
        "gives the request up (counted lockstep_reply_timeouts; the run is then no longer deterministic)",
    )
    meta_timeout_s: float = Field(default=5.0, gt=0)
    max_tcp_distance_m: float = Field(
        default=2.5, gt=0, description="a chunk with a TCP target farther than this from the base is rejected"
    )
    min_gaze_distance_m: float = Field(
        default=0.3, gt=0, description="look-at points closer than this to the head are pushed out to it"
    )
    duplicate_wait_s: float = Field(
        default=3.0,
        ge=0,
        description="at start, wait this long for another live exec_bridge of this robot to go away, then refuse",
    )
    lockstep_policy_startup_s: float = Field(
        default=120.0,
        ge=0,
        description="lockstep only: before the first tick, wait this long for the policy server "
        "(the sim waits for the bridge), so a run starts the same way however long the model takes to load",
    )

    @model_validator(mode="after")
    def _check_timing(self) -> ExecBridgeConfig:
        ratio = self.tick_hz / self.target_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError(f"tick_hz ({self.tick_hz}) must be a multiple of target_hz ({self.target_hz})")
        ratio = self.target_hz / self.request_hz
        if abs(ratio - round(ratio)) > 1e-9 or ratio < 1:
            raise ValueError(f"target_hz ({self.target_hz}) must be a multiple of request_hz ({self.request_hz})")
        if self.exec_latency_ms > self.target_duration_s * 1e3:
            raise ValueError("exec_latency_ms must not exceed target_duration_s (targets would be due in the past)")
        for name in self.inputs:
            kind, _, cam = name.partition("/")
            if kind not in ("rgb", "pointmap") or not cam:
                raise ValueError(f"inputs: {name!r} must be 'rgb/<camera>' or 'pointmap/<camera>'")
            if cam not in self.cameras:
                raise ValueError(f"inputs: camera {cam!r} has no entry in 'cameras' (latency config)")
        if f"rgb/{self.anchor_camera}" not in self.inputs:
            raise ValueError(f"anchor_camera {self.anchor_camera!r} needs 'rgb/{self.anchor_camera}' in inputs")
        return self
