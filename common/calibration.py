"""The per-robot camera calibration file: one YAML (or JSON) document, validated by pydantic.

Written by the calibration tool (``python -m calibration``), read by the camera driver
(``services.drivers.cameras``) and by the sim (``services.sim``, ``calibration:`` in its config), so robot and sim
agree on every camera's geometry and on what each published stream looks like.

Layout (units: pixels, metres; poses are ``[x, y, z, qw, qx, qy, qz]``, frames in the names; cameras use the
OpenCV optical convention: x right, y down, z forward)::

    version: 1
    robot_id: rby1
    created: 2026-01-01T12:00:00Z
    board: {dictionary: DICT_5X5_100, squares_x: 9, squares_y: 6, square_m: 0.04, marker_m: 0.03}
    limits: {...}                           # the quality limits the fit was checked against
    cameras:                                # physical cameras
      head_left:  {model: pinhole, width: 1920, height: 1200, fx, fy, cx, cy, dist: [k1, k2, p1, p2, k3],
                   rms_px: 0.21, views: 31, timing: {stamp: device, latency_ms: -4.2, ...}}
      wrist_left: {model: fisheye, ..., dist: [k1, k2, k3, k4], ...}
    stereo:                                 # rectified pairs
      head: {left: head_left, right: head_right, T_left_right: [...], rms_px: 0.35, views: 25}
    mounts:                                 # camera optical frame in a robot link (hand-eye)
      head_left:  {link: link_head_2, T_link_camera: [...], method: static_board, rot_rms_deg, trans_rms_mm}
    outputs:                                # the published streams (camera ids on the wire)
      head:       {stereo: head, view: {width: 512, height: 512, inner_height: 384, fx: 347.5}}
      wrist_left: {camera: wrist_left, view: {width: 224, height: 224, inner_height: 168, fx: 152.0}}

``T_left_right`` is the right camera's pose in the left camera's frame (a point ``p_r`` in the right frame is
``T_left_right @ p_r`` in the left frame). A stereo output publishes the *rectified* left camera (its frame is the
physical left frame rotated by the rectification, ``common.camera_geometry.rectify_pair``).
"""

from __future__ import annotations

import json
import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, model_validator

from common.errors import ConfigError, options

SCHEMA_VERSION = 1


def _pose7(v: list[float]) -> list[float]:
    if len(v) != 7 or not all(math.isfinite(x) for x in v):
        raise ValueError(f"a pose is 7 finite numbers [x, y, z, qw, qx, qy, qz], got {v}")
    n = math.sqrt(sum(x * x for x in v[3:]))
    if abs(n - 1.0) > 1e-3:
        raise ValueError(f"pose quaternion {v[3:]} is not unit (norm {n:.6f})")
    return [*v[:3], *(x / n for x in v[3:])]


Pose7List = Annotated[list[float], AfterValidator(_pose7)]
CameraModel = Literal["pinhole", "fisheye"]
#: distortion coefficients per model: OpenCV's (k1, k2, p1, p2[, k3[, k4, k5, k6]]) and the fisheye (k1..k4)
DIST_LENGTHS: dict[str, tuple[int, ...]] = {"pinhole": (4, 5, 8), "fisheye": (4,)}


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BoardSpec(_Model):
    """A ChArUco board (OpenCV ``cv2.aruco.CharucoBoard``): squares, their size and the marker dictionary."""

    dictionary: str = Field(default="DICT_5X5_100", description="cv2.aruco predefined dictionary name")
    squares_x: int = Field(default=9, ge=3, le=40, description="squares along the board's x (columns)")
    squares_y: int = Field(default=6, ge=3, le=40, description="squares along the board's y (rows)")
    square_m: float = Field(default=0.04, gt=0.001, lt=1.0, description="chessboard square side (m)")
    marker_m: float = Field(default=0.03, gt=0.001, lt=1.0, description="ArUco marker side (m)")
    legacy_pattern: bool = Field(default=False, description="boards printed by OpenCV < 4.6 with even rows")

    @model_validator(mode="after")
    def _marker_fits(self) -> BoardSpec:
        if self.marker_m >= self.square_m:
            raise ValueError(f"marker_m {self.marker_m} must be smaller than square_m {self.square_m}")
        return self


class Limits(_Model):
    """Quality limits; the calibration tool refuses to write a file that violates any of them."""

    max_rms_px: float = Field(default=0.5, gt=0, description="max per-camera reprojection RMS (px)")
    max_stereo_rms_px: float = Field(default=0.8, gt=0, description="max stereo reprojection RMS (px)")
    min_views: int = Field(default=12, ge=3, description="min board views per camera / pair / mount")
    min_coverage: float = Field(default=0.35, ge=0, le=1, description="min image area covered by detections")
    max_mount_rot_rms_deg: float = Field(default=0.5, gt=0, description="max hand-eye rotation residual (deg)")
    max_mount_trans_rms_mm: float = Field(default=5.0, gt=0, description="max hand-eye translation residual (mm)")


class CameraTiming(_Model):
    """How a camera's frames get their capture time: ``stamp`` (device timestamp mapped to the robot clock, or the
    host receive time) minus ``latency_ms``, measured with ``python -m services.drivers.cameras.latency``."""

    stamp: Literal["device", "receive"]
    latency_ms: float = Field(ge=-200.0, le=1000.0, description="stamp minus mid-exposure time (ms)")
    spread_ms: float = Field(default=0.0, ge=0, description="robust spread (MAD) of the measurement (ms)")
    samples: int = Field(default=0, ge=0, description="stimulus transitions the measurement used")
    measured: str = Field(default="", description="ISO time of the measurement")


class CameraIntrinsics(_Model):
    """A physical camera at its native resolution: pinhole + OpenCV distortion, or the fisheye model."""

    model: CameraModel
    width: int = Field(gt=0, le=16384)
    height: int = Field(gt=0, le=16384)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    dist: list[float] = Field(description="pinhole: k1 k2 p1 p2 [k3 [k4 k5 k6]]; fisheye: k1 k2 k3 k4")
    rms_px: float = Field(default=0.0, ge=0, description="reprojection RMS of the fit (px)")
    views: int = Field(default=0, ge=0, description="board views the fit used")
    coverage: float = Field(default=0.0, ge=0, le=1, description="image area covered by the detections")
    timing: CameraTiming | None = None

    @model_validator(mode="after")
    def _check(self) -> CameraIntrinsics:
        if len(self.dist) not in DIST_LENGTHS[self.model]:
            raise ValueError(
                f"dist: a {self.model} camera takes {DIST_LENGTHS[self.model]} coefficients, got {len(self.dist)}"
            )
        if not all(math.isfinite(x) for x in (self.fx, self.fy, self.cx, self.cy, *self.dist)):
            raise ValueError("intrinsics and distortion must be finite")
        if not (0 <= self.cx < self.width and 0 <= self.cy < self.height):
            raise ValueError(f"principal point ({self.cx}, {self.cy}) outside the {self.width}x{self.height} image")
        return self

    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def D(self) -> np.ndarray:
        return np.array(self.dist, dtype=np.float64)


class StereoPairCalibration(_Model):
    """Extrinsics of a stereo pair (both cameras' intrinsics are under ``cameras``)."""

    left: str
    right: str
    T_left_right: Pose7List = Field(description="right camera pose in the left camera frame")
    rms_px: float = Field(default=0.0, ge=0, description="stereo reprojection RMS (px)")
    views: int = Field(default=0, ge=0)

    @property
    def baseline_m(self) -> float:
        return float(np.linalg.norm(self.T_left_right[:3]))


class CameraMount(_Model):
    """A camera's optical frame in the frame of the robot link it is bolted to (``common.robot_model`` names)."""

    link: str = Field(description="robot link (MJCF body) the camera moves with")
    T_link_camera: Pose7List = Field(description="camera optical frame in the link frame")
    method: Literal["static_board", "board_on_link", "nominal"] = Field(
        description="static_board: board fixed to the base, camera link moves (cv2.calibrateHandEye); "
        "board_on_link: board held by another link (cv2.calibrateRobotWorldHandEye); nominal: CAD value"
    )
    rot_rms_deg: float = Field(default=0.0, ge=0, description="hand-eye rotation residual (deg)")
    trans_rms_mm: float = Field(default=0.0, ge=0, description="hand-eye translation residual (mm)")
    views: int = Field(default=0, ge=0)


class View(_Model):
    """What a published camera stream looks like: a centred pinhole ``width`` x ``inner_height`` image (focal ``fx``
    = ``fy`` pixels), zero-padded top and bottom (black RGB, no depth) to ``width`` x ``height``.

    The HoMMI policy was trained on iPhone main-camera frames (4:3) letterboxed to squares (``TRAINING_VIEWS``)."""

    width: int = Field(gt=0, le=4096, description="published image width (px)")
    height: int = Field(gt=0, le=4096, description="published image height, letterbox included (px)")
    inner_height: int = Field(gt=0, le=4096, description="rows holding image content (centred)")
    fx: float = Field(gt=0, description="focal length of the published image (px)")

    @model_validator(mode="after")
    def _fits(self) -> View:
        if self.inner_height > self.height or (self.height - self.inner_height) % 2:
            raise ValueError(
                f"inner_height {self.inner_height} must be <= height {self.height} with an even difference"
            )
        return self

    @property
    def pad_top(self) -> int:
        return (self.height - self.inner_height) // 2

    @property
    def hfov_deg(self) -> float:
        return math.degrees(2 * math.atan(0.5 * self.width / self.fx))

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view of the image content (without the letterbox)."""
        return math.degrees(2 * math.atan(0.5 * self.inner_height / self.fx))


# iPhone 15 Pro main camera as the HoMMI data was recorded (notes-data.md: 1920x1440, fx = fy = 1303.15 px),
# letterboxed to a square (black bars top and bottom) and resized with INTER_AREA: head 512, wrists 224.
TRAINING_SOURCE = {"width": 1920, "height": 1440, "fx": 1303.15}


def training_view(size: int) -> View:
    s = size / TRAINING_SOURCE["width"]
    inner = round(TRAINING_SOURCE["height"] * s)
    inner -= (size - inner) % 2
    return View(width=size, height=size, inner_height=inner, fx=TRAINING_SOURCE["fx"] * s)


TRAINING_VIEWS: dict[str, View] = {
    "head": training_view(512),
    "wrist_left": training_view(224),
    "wrist_right": training_view(224),
}


class OutputStream(_Model):
    """A published camera id: from a rectified stereo pair (its left camera; depth and pointmap possible) or from
    one camera (undistorted; RGB only)."""

    stereo: str | None = Field(default=None, description="stereo pair (key of 'stereo')")
    camera: str | None = Field(default=None, description="single camera (key of 'cameras')")
    view: View

    @model_validator(mode="after")
    def _one_source(self) -> OutputStream:
        if (self.stereo is None) == (self.camera is None):
            raise ValueError("an output names exactly one of 'stereo' or 'camera'")
        return self


class CalibrationFile(_Model):
    """One robot's camera calibration (see the module docstring for the layout)."""

    version: Literal[1] = SCHEMA_VERSION
    robot_id: str = Field(pattern=r"^[a-z0-9_]+$")
    created: str = Field(default_factory=lambda: datetime.now(UTC).isoformat(timespec="seconds"))
    board: BoardSpec = Field(default_factory=BoardSpec)
    limits: Limits = Field(default_factory=Limits)
    cameras: dict[str, CameraIntrinsics]
    stereo: dict[str, StereoPairCalibration] = Field(default_factory=dict)
    mounts: dict[str, CameraMount] = Field(default_factory=dict)
    outputs: dict[str, OutputStream] = Field(default_factory=dict)
    notes: str = ""

    @model_validator(mode="after")
    def _references(self) -> CalibrationFile:
        cams = set(self.cameras)
        for name, s in self.stereo.items():
            for side in (s.left, s.right):
                if side not in cams:
                    raise ValueError(f"stereo.{name}: unknown camera {side!r}; cameras: {options(cams)}")
            if s.left == s.right:
                raise ValueError(f"stereo.{name}: left and right are the same camera {s.left!r}")
            a, b = self.cameras[s.left], self.cameras[s.right]
            if (a.width, a.height, a.model) != (b.width, b.height, b.model):
                raise ValueError(f"stereo.{name}: {s.left} and {s.right} differ in model or resolution")
        for name in self.mounts:
            if name not in cams:
                raise ValueError(f"mounts.{name}: unknown camera; cameras: {options(cams)}")
        for name, o in self.outputs.items():
            if not name.replace("_", "").isalnum() or name != name.lower():
                raise ValueError(f"outputs.{name}: an output is a camera id on the wire ([a-z0-9_]+)")
            if o.stereo is not None and o.stereo not in self.stereo:
                raise ValueError(f"outputs.{name}: unknown stereo pair {o.stereo!r}; pairs: {options(self.stereo)}")
            if o.camera is not None and o.camera not in cams:
                raise ValueError(f"outputs.{name}: unknown camera {o.camera!r}; cameras: {options(cams)}")
        return self

    # --------------------------------------------------------------------------------------- lookups
    def camera(self, name: str) -> CameraIntrinsics:
        c = self.cameras.get(name)
        if c is None:
            raise ConfigError(f"calibration has no camera {name!r}; cameras: {options(self.cameras)}")
        return c

    def output(self, name: str) -> OutputStream:
        o = self.outputs.get(name)
        if o is None:
            raise ConfigError(f"calibration has no output {name!r}; outputs: {options(self.outputs)}")
        return o

    def mount(self, camera: str) -> CameraMount:
        m = self.mounts.get(camera)
        if m is None:
            raise ConfigError(f"calibration has no mount for camera {camera!r}; mounts: {options(self.mounts)}")
        return m

    def pair(self, name: str) -> StereoPairCalibration:
        s = self.stereo.get(name)
        if s is None:
            raise ConfigError(f"calibration has no stereo pair {name!r}; pairs: {options(self.stereo)}")
        return s

    def output_camera(self, name: str) -> str:
        """The physical camera whose frame an output is published in (the left one for a stereo output)."""
        o = self.output(name)
        return self.pair(o.stereo).left if o.stereo is not None else str(o.camera)

    # --------------------------------------------------------------------------------------- quality
    def problems(self) -> list[str]:
        """Every way the file violates its ``limits`` (empty = good enough to use)."""
        lim = self.limits
        out = []
        for name, c in self.cameras.items():
            if c.rms_px > lim.max_rms_px:
                out.append(f"cameras.{name}: reprojection RMS {c.rms_px:.3f} px > {lim.max_rms_px} px")
            if c.views < lim.min_views:
                out.append(f"cameras.{name}: {c.views} views < {lim.min_views}")
            if c.coverage < lim.min_coverage:
                out.append(f"cameras.{name}: detections cover {c.coverage:.0%} of the image < {lim.min_coverage:.0%}")
        for name, s in self.stereo.items():
            if s.rms_px > lim.max_stereo_rms_px:
                out.append(f"stereo.{name}: reprojection RMS {s.rms_px:.3f} px > {lim.max_stereo_rms_px} px")
            if s.views < lim.min_views:
                out.append(f"stereo.{name}: {s.views} views < {lim.min_views}")
        for name, m in self.mounts.items():
            if m.method == "nominal":
                continue
            if m.rot_rms_deg > lim.max_mount_rot_rms_deg:
                out.append(f"mounts.{name}: rotation residual {m.rot_rms_deg:.3f} deg > {lim.max_mount_rot_rms_deg}")
            if m.trans_rms_mm > lim.max_mount_trans_rms_mm:
                out.append(
                    f"mounts.{name}: translation residual {m.trans_rms_mm:.2f} mm > {lim.max_mount_trans_rms_mm}"
                )
            if m.views < lim.min_views:
                out.append(f"mounts.{name}: {m.views} views < {lim.min_views}")
        return out


class PoorCalibration(ConfigError):
    """A calibration fit violates the file's quality limits; nothing was written."""


def load_calibration(path: str | Path) -> CalibrationFile:
    """Read and validate a calibration file (YAML or JSON); errors name the file and the field."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"calibration file {str(p)!r} does not exist")
    try:
        data = json.loads(p.read_text()) if p.suffix == ".json" else yaml.safe_load(p.read_text())
    except (yaml.YAMLError, json.JSONDecodeError) as e:
        raise ConfigError(f"calibration file {str(p)!r} cannot be parsed: {e}") from e
    try:
        return CalibrationFile.model_validate(data)
    except ValidationError as e:
        lines = [f"{'.'.join(str(x) for x in err['loc'])}: {err['msg']}" for err in e.errors()]
        raise ConfigError(f"calibration file {str(p)!r} is invalid: " + "; ".join(lines)) from e


def save_calibration(calib: CalibrationFile, path: str | Path, *, check: bool = True) -> Path:
    """Write ``calib`` (YAML unless the suffix is .json). With ``check``, refuse (``PoorCalibration``) if it violates
    its limits, and write nothing."""
    if check:
        bad = calib.problems()
        if bad:
            raise PoorCalibration("calibration not written, poor fit: " + "; ".join(bad))
    p = Path(path)
    data = calib.model_dump(mode="json")
    text = json.dumps(data, indent=2) if p.suffix == ".json" else yaml.safe_dump(data, sort_keys=False)
    tmp = p.with_suffix(p.suffix + ".tmp")
    tmp.write_text(text)
    tmp.replace(p)
    return p
