"""The iPhUMI recording layout: names, files and the JSON metadata of one phone's recording.

Source of truth: the app (``ios_app/iPhUMI/DataCollection/DemonstrationData.swift``) and notes-data.md section 1.

- Name: ``<ISO-UTC start, ':' -> '-'>_<5 random digits>_<sessionName>_<demonstration|grippercalibration>_<side>``;
  all phones of one recording share the prefix (everything but the side).
- Files next to ``<name>.json``: ``<name>_rgb.mp4`` (main camera, H.264 in a QuickTime container),
  ``<name>_ultrawidergb.mp4`` (~10 Hz), ``<name>_depth.raw`` (headerless float16 frames, row-major),
  ``<name>_depthpreview.mp4`` (visualisation only, never read).
- JSON: per ARFrame ``poseTimes``/``poseTransforms`` (row-major world <- camera), ``rgbTimes``, ``depthTimes``,
  ``depthFrameIsRepeat``, ``ultrawideRGBTimes`` (``""`` when no ultrawide frame); ISO-8601 UTC times with
  millisecond digits on that phone's own wall clock; intrinsics row-major 3x3 at native resolution.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

Side = Literal["left", "right", "head"]
Kind = Literal["demonstration", "grippercalibration"]
SIDES: tuple[Side, ...] = ("left", "right", "head")
GRIPPER_SIDES: tuple[Side, ...] = ("left", "right")

SUFFIX_JSON = ".json"
SUFFIX_RGB = "_rgb.mp4"
SUFFIX_ULTRAWIDE = "_ultrawidergb.mp4"
SUFFIX_DEPTH = "_depth.raw"
SUFFIX_DEPTH_PREVIEW = "_depthpreview.mp4"
#: JSON key of a simulated recording's own metadata (``simhuman``: task, seed, operator height, success label);
#: the app never writes it, the ingest carries it into the episode's metadata.
SIMULATION_KEY = "simulation"

_NAME = re.compile(
    r"^(?P<time>\d{4}-\d{2}-\d{2}T\d{2}-\d{2}-\d{2}(?:\.\d+)?Z)_(?P<rand>\d+)_(?P<session>[^_]+)_"
    r"(?P<kind>demonstration|grippercalibration)_(?P<side>left|right|head)$"
)


@dataclass(frozen=True)
class RecordingName:
    """A parsed recording name; ``prefix`` (everything but the side) groups the phones of one recording."""

    time: str
    rand: str
    session: str
    kind: Kind
    side: Side

    @property
    def prefix(self) -> str:
        return f"{self.time}_{self.rand}_{self.session}_{self.kind}"

    @property
    def name(self) -> str:
        return f"{self.prefix}_{self.side}"

    @property
    def date_dir(self) -> str:
        return self.time.split("T", 1)[0]

    @classmethod
    def parse(cls, name: str) -> RecordingName | None:
        m = _NAME.match(name)
        if m is None:
            return None
        return cls(m["time"], m["rand"], m["session"], m["kind"], m["side"])  # type: ignore[arg-type]

    @classmethod
    def make(cls, start: datetime, rand: int, session: str, kind: Kind, side: Side) -> RecordingName:
        """The app's name for a recording started at ``start`` (UTC)."""
        if "_" in session:
            raise ValueError(f"session name {session!r} must not contain '_' (the name's field separator)")
        t = start.strftime("%Y-%m-%dT%H-%M-%S.") + f"{start.microsecond // 1000:03d}Z"
        return cls(t, f"{rand:05d}", session, kind, side)


def recording_files(json_path: Path) -> dict[str, Path]:
    """The files of one recording, from its JSON path (they may or may not exist)."""
    stem = json_path.name[: -len(SUFFIX_JSON)]
    d = json_path.parent
    return {
        "json": json_path,
        "rgb": d / f"{stem}{SUFFIX_RGB}",
        "ultrawide": d / f"{stem}{SUFFIX_ULTRAWIDE}",
        "depth": d / f"{stem}{SUFFIX_DEPTH}",
    }


def recording_dir(root: Path, name: RecordingName) -> Path:
    """Where the app's export puts a recording: ``<root>/<YYYY-MM-DD>/<name>/``."""
    return root / name.date_dir / name.name


class RecordingJson(BaseModel):
    """The app's JSON (``DemonstrationData`` CodingKeys). Unknown keys are kept (newer app versions)."""

    model_config = ConfigDict(extra="allow")

    poseTimes: list[str] = Field(default_factory=list)
    poseTransforms: list[list[list[float]]] = Field(default_factory=list)
    rgbTimes: list[str] = Field(default_factory=list)
    depthTimes: list[str] = Field(default_factory=list)
    depthFrameIsRepeat: list[bool] | None = None
    ultrawideRGBTimes: list[str] = Field(default_factory=list)
    frameCount: int = Field(ge=0)
    recordingStartTime: str
    side: Side
    type: Literal["demonstration", "gripper_calibration"]
    gripperCalibrationRunName: str = ""
    sessionName: str
    gripperID: str = "default"
    hasRGB: bool
    hasUltrawideRGB: bool
    hasDepth: bool
    hasAudio: bool = False
    isVoiceHost: bool = False
    sidesPresent: list[Side] = Field(default_factory=list)
    isErrorCorrection: bool = False
    formatVersion: str = "v1"
    deviceName: str = ""
    deviceIdentifier: str = ""
    labelType: str = "None"
    taskStartTimestamps: list[str] = Field(default_factory=list)
    taskEndTimestamps: list[str] = Field(default_factory=list)
    taskNames: list[str] = Field(default_factory=list)
    narrationStartTimestamps: list[str] = Field(default_factory=list)
    narrationEndTimestamps: list[str] = Field(default_factory=list)
    narrationTexts: list[str] = Field(default_factory=list)
    mainCameraIntrinsics: list[list[float]]
    ultrawideCameraIntrinsics: list[list[float]]


def depth_intrinsics(K_main: np.ndarray, main_wh: tuple[int, int], depth_wh: tuple[int, int]) -> np.ndarray:
    """The depth map's intrinsics: the main camera's scaled by the resolution ratio (pixel-centre convention)."""
    sx, sy = depth_wh[0] / main_wh[0], depth_wh[1] / main_wh[1]
    return np.array(
        [
            [K_main[0, 0] * sx, 0, (K_main[0, 2] + 0.5) * sx - 0.5],
            [0, K_main[1, 1] * sy, (K_main[1, 2] + 0.5) * sy - 0.5],
            [0, 0, 1.0],
        ]
    )


def format_time(t: float) -> str:
    """Seconds since the epoch -> the app's ISO-8601 UTC string (millisecond digits, 'Z')."""
    ms = round(t * 1000.0)
    s, ms = divmod(ms, 1000)
    return datetime.fromtimestamp(s, UTC).strftime("%Y-%m-%dT%H:%M:%S.") + f"{ms:03d}Z"


def parse_times(values: list[str], what: str) -> np.ndarray:
    """ISO-8601 strings -> float64 seconds since the epoch; ValueError names the first bad entry."""
    out = np.empty(len(values), dtype=np.float64)
    for i, v in enumerate(values):
        try:
            d = datetime.fromisoformat(v)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{what}[{i}] = {v!r} is not an ISO-8601 time") from e
        if d.tzinfo is None:
            raise ValueError(f"{what}[{i}] = {v!r} has no time zone (the app writes UTC with 'Z')")
        out[i] = d.timestamp()
    return out


__all__ = [
    "GRIPPER_SIDES",
    "SIDES",
    "SIMULATION_KEY",
    "SUFFIX_DEPTH",
    "SUFFIX_JSON",
    "SUFFIX_RGB",
    "SUFFIX_ULTRAWIDE",
    "Kind",
    "RecordingJson",
    "RecordingName",
    "Side",
    "depth_intrinsics",
    "format_time",
    "parse_times",
    "recording_dir",
    "recording_files",
]
