"""Configuration of the recorder and the replayer (pydantic v2; every field documented, unknown fields rejected).

Both read a deployment file like a service: ``common`` merged with their own section (``recorder:`` and
``replay:``), then ``HOMMI_RECORDER__...`` / ``HOMMI_REPLAY__...`` environment overrides, then ``--set``.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, field_validator, model_validator

from common.config import ServiceConfig
from common.errors import ConfigError
from common.keys import check_id

MIB = 1024 * 1024


class RecorderConfig(ServiceConfig):
    """Record zenoh traffic (default: every key of the robot) to an MCAP file."""

    key: str | None = Field(
        default=None,
        description="key expression to record; None = every key of the robot (hommi/@v1/<robot_id>/**); a key "
        "not starting with 'hommi/' is taken relative to hommi/@v1/<robot_id>/",
    )
    out: str | None = Field(default=None, description="output file; None = ./rec-<robot_id>-<UTC time>.mcap")
    duration_s: float | None = Field(default=None, gt=0, description="stop after this many wall seconds")
    chunk_bytes: int = Field(
        default=4 * MIB, ge=64 * 1024, le=512 * MIB, description="end a chunk once it holds this many bytes"
    )
    chunk_max_s: float = Field(
        default=0.5, gt=0, le=60, description="end a non-empty chunk after this long (a kill loses at most this)"
    )
    compression: Literal["none", "lz4", "zstd"] = Field(
        default="zstd", description="chunk compression (zstd needs the 'zstandard' package)"
    )
    zstd_level: int = Field(
        default=-10,
        ge=-50,
        le=19,
        description="zstd level (with a window as large as a chunk; recording.writer): -10 (fast: the recorder's "
        "CPU is the binding goal) writes 12.6 MB/s on the deployment's stream mix, -3 9.7 MB/s for ~25 % more "
        "compression CPU (the live recorder then needs ~0.30-0.36 instead of ~0.28 core), zstd's default 3 7.8 MB/s "
        "at ~2.8x; lower = bigger, faster",
    )
    compact: bool = Field(
        default=True,
        description="store depth and pointmaps delta-coded and observation-window images as references to the "
        "recorded camera frames (recording.compact; lossless: the reader gives back the received bytes)",
    )
    fsync: bool = Field(default=False, description="fsync after every chunk (survives power loss, not only a kill)")
    queue_max_messages: int = Field(
        default=20_000, ge=1, description="bounded queue between zenoh callbacks and the writer (messages)"
    )
    queue_max_bytes: int = Field(
        default=512 * MIB, ge=1024, description="bounded queue between zenoh callbacks and the writer (bytes)"
    )
    policy_service: str = Field(default="policy_server", description="whose policy/meta is stored in the file")
    meta_timeout_s: float = Field(default=2.0, gt=0, description="timeout of the policy/meta query")

    @field_validator("policy_service")
    @classmethod
    def _svc(cls, v: str) -> str:
        return _id(v, "policy_service")


def _id(value: str, what: str) -> str:
    try:
        return check_id(value, what)
    except ConfigError as e:  # a ValueError lets pydantic name the field
        raise ValueError(str(e)) from e


StepSource = Literal["auto", "clock", "state", "grid"]


class ReplayConfig(ServiceConfig):
    """Publish a recording: with its original timing (scaled by ``speed``) or in lockstep as the clock master,
    optionally standing in for the policy server (``as_policy``)."""

    speed: float = Field(default=1.0, gt=0, le=100, description="timed mode: 2 = twice as fast, 0.5 = half speed")
    keys: list[str] = Field(
        default_factory=list,
        description="key expressions to publish (relative to hommi/@v1/<robot_id>/ unless they start with "
        "'hommi/'); empty = timed: every recorded key but clock/**; lockstep: what the sim publishes "
        "(sensors/**, state/**, sim/**)",
    )
    exclude_keys: list[str] = Field(default_factory=list, description="key expressions never published")
    lockstep: bool | None = Field(
        default=None, description="be the lockstep clock master (the sim's protocol); None = clock == 'lockstep'"
    )
    lockstep_participants: list[str] = Field(
        default_factory=lambda: ["wbc", "exec_bridge"], description="services whose ClockAck each step waits for"
    )
    lockstep_republish_s: float = Field(
        default=0.5, gt=0, description="re-publish the pending step (and its inputs) this often while waiting"
    )
    lockstep_forward_keys: list[str] = Field(
        default_factory=lambda: ["bridge/target"],
        description="keys a live participant publishes during a step for another one (the bridge's targets for "
        "the WBC), when not replayed: the replayer reads them in arrival order and names their last seq in the "
        "next Clock, so the consumer waits for them instead of taking them a step late (zenoh hands each "
        "subscriber's samples to its own thread, so a consumer can see the next Clock first); from the second "
        "step on; a participant that restarts mid-replay may then wait in vain: set [] to turn this off",
    )
    step_source: StepSource = Field(
        default="auto",
        description="lockstep steps: 'clock' = the recorded Clock ticks, 'state' = the recorded RobotState "
        "capture times, 'grid' = every control_dt_s; 'auto' = clock if recorded, else grid",
    )
    control_dt_s: float = Field(default=0.01, gt=0, le=1, description="step of the 'grid' step source")
    lookahead_s: float = Field(
        default=0.5,
        gt=0,
        le=30,
        description="reorder window: messages are read this far (recorded time) ahead and published in time "
        "order; bounds the replayer's memory",
    )
    as_policy: bool = Field(
        default=False,
        description="stand in for the policy server: liveliness token, policy/meta from the recording, and the "
        "recorded chunk of the same anchor time for every live ObservationWindow",
    )
    policy_service: str = Field(default="policy_server", description="the service name to stand in for")
    wait_for: list[str] | None = Field(
        default=None,
        description="services whose liveliness token must exist before the first message; None = the lockstep "
        "participants in lockstep mode, nobody in timed mode",
    )
    startup_timeout_s: float = Field(default=120.0, gt=0, description="max wait for 'wait_for'")
    restamp: bool = Field(
        default=False,
        description="timed mode: shift every absolute robot-clock time inside the messages so the first message "
        "is stamped 'now' (needed by live wall-clock services); payloads are then re-encoded",
    )

    @field_validator("lockstep_participants", "wait_for")
    @classmethod
    def _names(cls, v: list[str] | None) -> list[str] | None:
        for name in v or []:
            _id(name, "service name")
        return v

    @field_validator("policy_service")
    @classmethod
    def _svc(cls, v: str) -> str:
        return _id(v, "policy_service")

    @model_validator(mode="after")
    def _modes(self) -> ReplayConfig:
        if self.lockstep is None:
            self.lockstep = self.clock == "lockstep"
        if self.lockstep:
            self.clock = "lockstep"  # lockstep QoS: nothing is dropped
        if self.lockstep and self.restamp:
            raise ValueError("restamp: only for timed replay (lockstep replays the recorded robot clock as is)")
        return self
