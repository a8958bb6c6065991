"""Ingest configuration: every rate, resolution, rule and QA threshold in one validated model (units in each
description). Its canonical JSON (``fingerprint``) is part of each episode's identity, so re-running with a changed
config re-ingests instead of skipping."""

from __future__ import annotations

import hashlib
import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from hommi.data.conventions import MOUNTS, MountCalibration


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class QaConfig(_Section):
    """Per-episode checks. A failed check rejects the episode with its reason (listed in the report)."""

    max_speed_m_s: float = Field(
        default=3.0, gt=0, description="tracking jump: max device speed between ARFrames (m/s), iPhUMI's align_validate"
    )
    max_angular_speed_rad_s: float = Field(
        default=25.0, gt=0, description="tracking jump: max device rotation rate between ARFrames (rad/s)"
    )
    max_missing_frame_fraction: float = Field(
        default=0.02, ge=0, le=1, description="main-video frames the phone's writer dropped / listed"
    )
    max_frame_gap_s: float = Field(
        default=0.1, gt=0, description="longest gap between consecutive ARFrames of a phone (s)"
    )
    max_initial_gripper_distance_m: float = Field(default=1.5, gt=0, description="initial left-right TCP distance (m)")
    max_initial_gripper_offset_m: tuple[float, float, float] = Field(
        default=(1.0, 0.5, 0.5),
        description="initial |x|,|y|,|z| of the right phone in the left phone's ARKit frame (m)",
    )
    max_initial_gripper_angle_deg: float = Field(
        default=150.0, gt=0, description="initial angle between the gripper phones (deg)"
    )
    max_initial_gripper_head_distance_m: float = Field(
        default=2.0, gt=0, description="initial gripper phone - head phone distance (m)"
    )
    detect_flipped_hands: bool = Field(
        default=True, description="reject when the right phone starts left of the left phone (x < 0 in its ARKit frame)"
    )
    max_depth_repeat_fraction: float = Field(
        default=0.2, ge=0, le=1, description="head depth frames that repeat the previous one (depthFrameIsRepeat)"
    )
    max_depth_gap_s: float = Field(default=0.5, gt=0, description="longest run of repeated head depth frames (s)")
    max_no_look_at_fraction: float = Field(
        default=0.1, ge=0, le=1, description="grid steps whose centre ray hits no valid depth"
    )
    max_width_out_of_range_fraction: float = Field(
        default=0.1,
        ge=0,
        le=1,
        description="tag widths outside the calibration range by more than width_range_tolerance_m",
    )
    width_range_tolerance_m: float = Field(
        default=0.005, ge=0, description="slack on the calibration range before a width counts as out of range (m)"
    )
    min_width_coverage: float = Field(
        default=0.5, ge=0, le=1, description="ultrawide frames with a width (one or both tags) / all ultrawide frames"
    )
    max_width_gap_s: float = Field(default=2.0, gt=0, description="longest time without any width measurement (s)")
    max_clock_offset_s: float = Field(
        default=0.2, gt=0, description="reject when a phone's estimated clock offset exceeds this (s)"
    )
    min_duration_s: float = Field(default=1.0, ge=0, description="shortest aligned episode (s)")


class ClockConfig(_Section):
    """Per-phone wall-clock offsets, estimated from the motion all phones share at the start (cross-correlation of
    world-frame velocities against the reference phone, sub-sample peak)."""

    reference: Literal["head", "left", "right"] = Field(
        default="head", description="the clock the others are brought to (falls back to the first side present)"
    )
    window_s: float = Field(default=3.0, gt=0, description="seconds of the common start used for the estimate")
    max_lag_s: float = Field(default=0.25, gt=0, description="largest offset searched (s)")
    min_correlation: float = Field(
        default=0.8, ge=0, le=1, description="apply an estimate only when its peak correlation reaches this"
    )
    correct: bool = Field(
        default=True, description="shift each phone's times by its (confident) estimate; False: report only"
    )


#: How the ingest runs, not what it writes: left out of the fingerprint.
RUN_FIELDS = ("workers", "decode_threads", "chunk_s", "encode_in", "replace_changed")
#: A setting of the whole dataset, not of an episode: left out of the fingerprint (``pointmap_clevel``).
DATASET_FIELDS = ("pointmap_clevel",)


class IngestConfig(_Section):
    fps: float = Field(default=60.0, gt=0, description="the aligned grid (Hz): every stored step")
    policy_hz: float = Field(
        default=20.0, gt=0, description="the policy's rate (Hz); the loader strides fps / policy_hz grid steps"
    )
    wrist_res: int = Field(default=224, gt=0, description="stored wrist RGB size (square, letterboxed) (px)")
    head_res: int = Field(default=512, gt=0, description="stored head RGB and pointmap size (square, letterboxed) (px)")
    pointmap_res: int = Field(
        default=256,
        gt=0,
        description="stored head pointmap size (square, letterboxed, nearest) (px): 256 = the 256x192 depth "
        "zero-padded, no resampling; 512 = the authors' (the same points replicated 2x2: the loader's 32x32 "
        "nearest tokens are identical, at 4x the storage and Blosc time)",
    )
    chunk_s: float = Field(
        default=2.0,
        gt=0,
        description="frames per pool task (s of frames): one camera's whole keyframe intervals adding up to at "
        "least this (a task decodes from its own keyframe, so no frame is decoded twice), or this many head "
        "pointmaps",
    )
    look_at_rule: Literal["ray", "authors"] = Field(
        default="ray",
        description="ray: the paper's centre-ray / scene intersection; "
        "authors: median z of the top_k points nearest the optical axis",
    )
    look_at_top_k: int = Field(
        default=50, gt=0, description="authors' rule: points nearest the optical axis (on the resized pointmap)"
    )
    mount_default: str = Field(
        default="iphumi_iphone15pro",
        description=f"mount calibration of gripper phones without an entry in mounts ({', '.join(MOUNTS)})",
    )
    mounts: dict[str, str | MountCalibration] = Field(
        default_factory=dict,
        description="per device: '<gripperID>/<deviceIdentifier>' or '<deviceIdentifier>' "
        "-> a named or explicit MountCalibration",
    )
    tag_z_tolerance_m: float = Field(
        default=0.08, gt=0, description="finger-tag outlier cut around the mount's nominal tag distance (m)"
    )
    tag_min_detection_rate: float = Field(
        default=0.2,
        ge=0,
        le=1,
        description="calibration: both tags of the gripper must be seen in this fraction of frames",
    )
    max_timestamp_gap_s: float = Field(
        default=0.5,
        gt=0,
        description="a larger step between consecutive timestamps of one phone is a clock jump (input error)",
    )
    frame_match_tol_s: float = Field(
        default=0.004, gt=0, description="a video frame's presentation time must match its JSON time within this (s)"
    )
    decode_threads: int = Field(
        default=0, ge=0, description="threads per video decoder (0 = the CPU count divided by the workers, at least 1)"
    )
    workers: int = Field(default=0, ge=0, description="process-pool size (0 = the CPU count)")
    encode_in: Literal["workers", "writer"] = Field(
        default="workers",
        description="where frames are compressed: workers (in parallel, the writer only stores bytes: the ingest "
        "scales with cores) or writer (the single writer process; the data flow before, kept as the benchmark's "
        "baseline). The stored bytes are the same",
    )
    replace_changed: bool = Field(
        default=True,
        description="an episode already in the dataset whose inputs or config changed is re-ingested and replaces "
        "it (atomically, same name and position); False: it is reported as stale (exit status 1) and left as it is",
    )
    image_codec: Literal["jpeg", "jpegxl"] = Field(
        default="jpeg",
        description="codec for the stored RGB (JPEG q95: 0.16 ms per 224^2 frame; the authors' JPEG-XL costs ~15 ms)",
    )
    pointmap_clevel: int | None = Field(
        default=None,
        ge=1,
        le=9,
        description="Blosc zstd level of the stored head pointmaps (lossless: every level decodes to the same maps), "
        "a setting of the dataset (its pointmap_codec attribute): unset = the dataset's own, or 2 for a new dataset "
        "(~1/4 of zstd-5's CPU for 14 % larger maps, hommi/data/ingest/README.md); a level other than an existing "
        "dataset's is an error. Not in the fingerprint: one dataset holds one level",
    )
    qa: QaConfig = Field(default_factory=QaConfig)
    clock: ClockConfig = Field(default_factory=ClockConfig)

    @model_validator(mode="after")
    def _check(self) -> IngestConfig:
        if self.mount_default not in MOUNTS:
            raise ValueError(f"mount_default {self.mount_default!r} is not one of {sorted(MOUNTS)}")
        for k, v in self.mounts.items():
            if isinstance(v, str) and v not in MOUNTS:
                raise ValueError(f"mounts[{k!r}] = {v!r} is not one of {sorted(MOUNTS)}")
        ratio = self.fps / self.policy_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"fps {self.fps} must be a whole multiple of policy_hz {self.policy_hz}")
        return self

    def mount_for(self, gripper_id: str, device_identifier: str) -> MountCalibration:
        for key in (f"{gripper_id}/{device_identifier}", device_identifier):
            if key in self.mounts:
                v = self.mounts[key]
                return MOUNTS[v] if isinstance(v, str) else v
        return MOUNTS[self.mount_default]

    def fingerprint(self) -> str:
        """sha256 of the canonical JSON of everything that changes an episode (not workers, threads, chunking,
        where frames are compressed, what to do with changed episodes: ``RUN_FIELDS``; nor the dataset's
        pointmap level, ``DATASET_FIELDS``: lossless, and fixed per dataset)."""
        d = self.model_dump(mode="json", exclude={*RUN_FIELDS, *DATASET_FIELDS})
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


__all__ = ["DATASET_FIELDS", "RUN_FIELDS", "ClockConfig", "IngestConfig", "QaConfig"]
