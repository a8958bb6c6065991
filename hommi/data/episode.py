"""The in-memory episode: what every origin (human demo, simulated demo, robot run) becomes before it is stored.

Numpy only (ingest workers and tools import it without torch). One ``Episode`` = ``EpisodeMeta`` + ``Steps``.

Conventions of ``Steps`` (N steps at the dataset's step rate, oldest first):

==================  ========================  =================================================================
field               dtype, shape              meaning
==================  ========================  =================================================================
``timestamps_ns``   int64 (N,)                capture time of each step (strictly increasing; one clock per
                                              episode: the robot clock, or the human demo's aligned grid)
``T_left``          float64 (N, 4, 4)         left TCP in the episode's world frame, **this robot's TCP
                                              axes** (``common.robot_model``: approach = -z). Human data is
                                              converted by ``hommi.data.conventions`` at ingest.
``T_right``         float64 (N, 4, 4)         right TCP, same convention
``T_head_camera``   float64 (N, 4, 4)         head camera **optical frame** (OpenCV: x right, y down, z
                                              forward); the frame of ``pointmaps['head']``
``widths``          float64 (N, 2)            [left, right] gripper opening (m, 0 = closed)
``look_at``         float64 (N, 3) or None    look-at point in the world frame (m); required to train
                                              ``look_at`` models
``T_head``          float64 (N, 4, 4) or None the head link frame (neck-tilt link: x forward, z up), which
                                              the wire calls ``head_pose``; None: derived from
                                              ``T_head_camera`` by ``conventions.head_from_camera``
``rgb``             {camera: uint8 (N,H,W,3)} camera ids as on the wire (``wrist_left``, ``wrist_right``,
                                              ``head``); RGB order. Frames (RGB or pointmaps) may also be
                                              ``frame_codec.EncodedFrames``: compressed already, with the
                                              dataset's codec (the ingest's workers)
``pointmaps``       {camera: (N,h,w,3)}       points in that camera's optical frame (m); (0, 0, 0) = no point;
                                              stored float16
``frame_index``     {'rgb/<cam>' or           optional, per frame key: the frame shown at each step, numbered
                    'pointmap/<cam>':         within the episode (0 = its first frame of that key). A key with
                    int64 (N,)}               an index holds only its *new* frames (M rows, any M >= 0, appended
                                              to the episode's earlier ones), so a 20 Hz camera in a 60 Hz
                                              episode stores each frame once (``hommi.data.store``)
==================  ========================  =================================================================

The world frame is any fixed frame per episode (odometry for robot runs, the host ARKit world for human
demos): the policy works in the latest left-gripper frame, so nothing depends on it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from common.errors import HommiError
from hommi.data.frame_codec import STORED_DTYPE, EncodedFrames

Origin = Literal["human", "sim", "robot"]
POSE_KEYS = ("T_left", "T_right", "T_head_camera")
LEGACY_FINGERPRINT_KEY = "ingest_fingerprint"  # where format-v1 datasets kept it: EpisodeMeta.extra[...]


class DatasetError(HommiError):
    """A dataset or episode is missing, malformed or inconsistent; the message names the episode and key."""


class SourceFile(BaseModel):
    """One input file an episode was built from."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    path: str = Field(description="path as given to the ingest (relative to its source root when possible)")
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")
    size_bytes: int = Field(ge=0)


class EpisodeMeta(BaseModel):
    """Per-episode metadata (stored as JSON with the episode)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(min_length=1, description="unique within a dataset (e.g. the recording's name)")
    origin: Origin
    task: str = Field(default="", description="task label ('' = unlabelled)")
    operator_height_m: float | None = Field(default=None, gt=0, description="human demos: the operator's height")
    success: bool | None = Field(default=None, description="success label (robot runs, labelled demos)")
    source_files: tuple[SourceFile, ...] = ()
    ingest_config: dict[str, Any] = Field(default_factory=dict, description="the config the ingest ran with")
    ingest_fingerprint: str = Field(
        default="",
        pattern=r"^([0-9a-f]{64})?$",
        description="sha256 (hex) of the inputs and the output-relevant ingest config it was built from: a re-run "
        "skips the episode when it matches and replaces it when it differs ('' = not written by the ingest)",
    )
    code_version: str = Field(default="", description="git describe / commit of the code that wrote it")
    extra: dict[str, Any] = Field(default_factory=dict, description="anything else (JSON-serialisable)")

    @model_validator(mode="before")
    @classmethod
    def _fingerprint_from_extra(cls, data: Any) -> Any:
        """Episodes written before the field existed kept it in ``extra["ingest_fingerprint"]``."""
        if not isinstance(data, dict) or not isinstance(data.get("extra"), dict):
            return data
        if LEGACY_FINGERPRINT_KEY not in data["extra"]:
            return data
        extra = dict(data["extra"])
        fp = extra.pop(LEGACY_FINGERPRINT_KEY)
        if data.get("ingest_fingerprint") not in (None, "", fp):
            raise ValueError(
                f"ingest_fingerprint {data['ingest_fingerprint']!r} and extra.{LEGACY_FINGERPRINT_KEY} {fp!r} differ"
            )
        return {**data, "extra": extra, "ingest_fingerprint": fp}


@dataclass
class Steps:
    """N consecutive steps of an episode (see the module docstring for units and frames)."""

    timestamps_ns: np.ndarray
    T_left: np.ndarray
    T_right: np.ndarray
    T_head_camera: np.ndarray
    widths: np.ndarray
    look_at: np.ndarray | None = None
    T_head: np.ndarray | None = None
    rgb: Mapping[str, np.ndarray | EncodedFrames] = field(default_factory=dict)
    pointmaps: Mapping[str, np.ndarray | EncodedFrames] = field(default_factory=dict)
    frame_index: Mapping[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(np.asarray(self.timestamps_ns).shape[0])

    def validate(self, episode: str = "<episode>") -> None:
        """Raise ``DatasetError`` (naming ``episode`` and the key) on a wrong shape, dtype or value."""
        check_steps(self, episode)


@dataclass
class Episode:
    meta: EpisodeMeta
    steps: Steps

    def __len__(self) -> int:
        return len(self.steps)

    def validate(self) -> None:
        check_steps(self.steps, self.meta.name)
        if len(self.steps) == 0:
            raise DatasetError(f"episode {self.meta.name!r}: has no steps")


# --------------------------------------------------------------------------------------------- validation


def _fail(episode: str, key: str, what: str) -> DatasetError:
    return DatasetError(f"episode {episode!r}, key {key!r}: {what}")


def _check_array(
    episode: str, key: str, a: Any, n: int, tail: tuple[int | None, ...], kinds: str, *, finite: bool
) -> np.ndarray:
    if not isinstance(a, np.ndarray):
        raise _fail(episode, key, f"expected a numpy array, got {type(a).__name__}")
    if (
        a.ndim != 1 + len(tail)
        or a.shape[0] != n
        or any(t is not None and s != t for s, t in zip(a.shape[1:], tail, strict=True))
    ):
        want = ", ".join(["N"] + ["*" if t is None else str(t) for t in tail])
        raise _fail(episode, key, f"shape {a.shape}, expected ({want}) with N = {n}")
    if a.dtype.kind not in kinds:
        raise _fail(episode, key, f"dtype {a.dtype} is not of kind {kinds!r}")
    if finite and a.dtype.kind == "f" and not np.isfinite(a).all():
        bad = np.flatnonzero(~np.isfinite(a.reshape(n, -1)).all(axis=1))
        raise _fail(episode, key, f"{bad.size} steps hold NaN or inf (first at step {int(bad[0])})")
    return a


def check_pose_array(episode: str, key: str, T: np.ndarray, n: int) -> None:
    _check_array(episode, key, T, n, (4, 4), "f", finite=True)
    if n == 0:
        return
    R = T[:, :3, :3]
    err = np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((err > 1e-4) | (det < 0) | np.any(np.abs(T[:, 3] - (0, 0, 0, 1)) > 1e-9, axis=1))
    if bad.size:
        raise _fail(episode, key, f"{bad.size} steps are not rigid transforms (first at step {int(bad[0])})")


def _check_frames(
    episode: str, key: str, frames: Any, index: Mapping[str, np.ndarray], n: int, kind: Literal["rgb", "pointmap"]
) -> None:
    """Frames (an array, or ``EncodedFrames`` compressed with the dataset's codec): one per step, or any
    number when the key has a frame index (then the index has one non-negative frame number per step)."""
    rows = n
    if key in index:
        idx = _check_array(episode, f"{key} frame_index", index[key], n, (), "iu", finite=False)
        if n and int(idx.min()) < 0:
            raise _fail(episode, f"{key} frame_index", f"negative frame number {int(idx.min())}")
        rows = len(frames) if isinstance(frames, EncodedFrames) else int(np.shape(frames)[0]) if np.ndim(frames) else -1
    if isinstance(frames, EncodedFrames):
        if len(frames) != rows:
            raise _fail(episode, key, f"{len(frames)} encoded frames, expected {rows}")
        if len(frames.frame_shape) != 3 or frames.frame_shape[-1] != 3:
            raise _fail(episode, key, f"encoded frames of shape {frames.frame_shape}, expected (H, W, 3)")
        if frames.dtype != STORED_DTYPE[kind]:
            raise _fail(episode, key, f"encoded frames of dtype {frames.dtype}, expected {STORED_DTYPE[kind]}")
        return
    _check_array(episode, key, frames, rows, (None, None, 3), "u" if kind == "rgb" else "f", finite=kind != "rgb")
    if kind == "rgb" and frames.dtype != np.uint8:
        raise _fail(episode, key, f"dtype {frames.dtype}, expected uint8")


def check_steps(s: Steps, episode: str) -> None:
    ts = _check_array(episode, "timestamps_ns", s.timestamps_ns, len(s), (), "iu", finite=True)
    n = ts.shape[0]
    if n > 1 and np.any(np.diff(ts.astype(np.int64)) <= 0):
        i = int(np.flatnonzero(np.diff(ts.astype(np.int64)) <= 0)[0])
        raise _fail(episode, "timestamps_ns", f"not strictly increasing at step {i + 1}")
    for key in POSE_KEYS:
        check_pose_array(episode, key, getattr(s, key), n)
    if s.T_head is not None:
        check_pose_array(episode, "T_head", s.T_head, n)
    w = _check_array(episode, "widths", s.widths, n, (2,), "f", finite=True)
    if n and (w.min() < -1e-3 or w.max() > 1.0):
        raise _fail(episode, "widths", f"values in [{w.min():.4f}, {w.max():.4f}] m, expected within [0, 1]")
    if s.look_at is not None:
        _check_array(episode, "look_at", s.look_at, n, (3,), "f", finite=True)
    known = {f"rgb/{c}" for c in s.rgb} | {f"pointmap/{c}" for c in s.pointmaps}
    for key in s.frame_index:
        if key not in known:
            raise _fail(episode, key, f"has a frame index but no frames (frame keys: {sorted(known)})")
    for cam, img in s.rgb.items():
        _check_frames(episode, f"rgb/{cam}", img, s.frame_index, n, "rgb")
    for cam, pm in s.pointmaps.items():
        _check_frames(episode, f"pointmap/{cam}", pm, s.frame_index, n, "pointmap")
        if cam != "head":
            raise _fail(
                episode, f"pointmap/{cam}", "only the head camera's pointmap is stored (its pose is T_head_camera)"
            )


__all__ = [
    "POSE_KEYS",
    "DatasetError",
    "Episode",
    "EpisodeMeta",
    "Origin",
    "SourceFile",
    "Steps",
    "check_pose_array",
    "check_steps",
]
