"""Gripper width from the finger tags seen by a gripper phone's ultrawide camera (iPhUMI's method, notes-data.md
section 2 "detect" and "calibrate").

- Detection: ``cv2.aruco.ArucoDetector`` (``DICT_4X4_50``, sub-pixel corners) per ultrawide frame, then
  ``solvePnP(SOLVEPNP_IPPE_SQUARE)`` of the 4 corners of a 16 mm tag (zero distortion, K = the JSON's ultrawide
  intrinsics). A tag farther than ``z_tolerance`` from the mount's nominal tag distance is an outlier.
- Calibration recording: the gripper's tag pair is the one seen most often (both >= ``min_detection_rate``);
  from the frames with both tags, ``raw = x_right - x_left`` (tvec x, m) gives the range ``[min, max]``, and two
  lines ``x_right = a + b x_left`` and back (refit after a 3 MAD cut) predict a finger whose tag is not seen.
- Demonstration: per frame ``raw`` from both tags (or one tag and its line), clipped to the range, minus ``min``:
  0 = closed, ``max - min`` = fully open.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict

TAG_DICT = cv2.aruco.DICT_4X4_50
TAG_SIZE_M = 0.016


def make_detector() -> cv2.aruco.ArucoDetector:
    p = cv2.aruco.DetectorParameters()
    p.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
    return cv2.aruco.ArucoDetector(cv2.aruco.getPredefinedDictionary(TAG_DICT), p)


def tag_object_points(size: float = TAG_SIZE_M) -> np.ndarray:
    """The tag's corners in its own frame, in ArUco's order (top-left, top-right, bottom-right, bottom-left)."""
    h = size / 2
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], dtype=np.float64)


def detect_tags(
    gray: np.ndarray, detector: cv2.aruco.ArucoDetector, K: np.ndarray, size: float = TAG_SIZE_M
) -> dict[int, np.ndarray]:
    """Tag id -> tvec (3,) of its centre in the camera frame (m) for every tag found in one image."""
    corners, ids, _ = detector.detectMarkers(gray)
    out: dict[int, np.ndarray] = {}
    if ids is None:
        return out
    obj = tag_object_points(size)
    dist = np.zeros(5)
    for c, i in zip(corners, ids.ravel(), strict=True):
        ok, _rvec, tvec = cv2.solvePnP(obj, c.reshape(4, 2).astype(np.float64), K, dist, flags=cv2.SOLVEPNP_IPPE_SQUARE)
        if ok:
            out[int(i)] = tvec.ravel()
    return out


@dataclass
class TagTrack:
    """Tag detections of one ultrawide video: per frame, its absolute time and the tags seen."""

    t: np.ndarray  # (n,) s
    tags: list[dict[int, np.ndarray]]


class LineFit(BaseModel):
    model_config = ConfigDict(frozen=True)
    a: float
    b: float
    mae_m: float


class GripperRange(BaseModel):
    """A gripper's calibration (iPhUMI ``{side}_gripper_range.json`` fields)."""

    model_config = ConfigDict(frozen=True)

    gripper_id: int
    left_tag: int
    right_tag: int
    min_width_m: float
    max_width_m: float
    left_to_right: LineFit
    right_to_left: LineFit
    n_both: int
    detection_rate: float


def _fit_line(x: np.ndarray, y: np.ndarray) -> LineFit:
    b, a = np.polyfit(x, y, 1)
    r = y - (a + b * x)
    med = float(np.median(r))
    mad = float(np.median(np.abs(r - med)))
    if mad > 0:
        keep = np.abs(r - med) <= 3.0 * mad
        if keep.sum() >= 3:
            b, a = np.polyfit(x[keep], y[keep], 1)
            r = y[keep] - (a + b * x[keep])
    return LineFit(a=float(a), b=float(b), mae_m=float(np.mean(np.abs(r))))


def _x(tags: dict[int, np.ndarray], tag: int, nominal_z: float, z_tol: float) -> float | None:
    v = tags.get(tag)
    if v is None or not (nominal_z - z_tol < v[2] < nominal_z + z_tol):
        return None
    return float(v[0])


class CalibrationError(ValueError):
    pass


def calibrate(
    track: TagTrack, *, nominal_z: float, z_tol: float = 0.08, min_detection_rate: float = 0.2
) -> GripperRange:
    n = len(track.tags)
    if n == 0:
        raise CalibrationError("calibration video has no frames")
    counts = Counter(k for d in track.tags for k in d)
    if not counts:
        raise CalibrationError("no finger tag was detected in the calibration video")
    best: tuple[float, int] | None = None
    for gid in range(max(counts) // 2 + 1):
        rate = min(counts.get(2 * gid, 0), counts.get(2 * gid + 1, 0)) / n
        if rate > 0 and (best is None or rate > best[0]):
            best = (rate, gid)
    if best is None:
        raise CalibrationError(f"no tag pair (2k, 2k+1) was seen; tags seen: {dict(counts)}")
    rate, gid = best
    if rate < min_detection_rate:
        raise CalibrationError(f"gripper {gid}'s tags are seen in {rate:.0%} of frames (< {min_detection_rate:.0%})")
    lt, rt = 2 * gid, 2 * gid + 1
    xl, xr = [], []
    for d in track.tags:
        a, b = _x(d, lt, nominal_z, z_tol), _x(d, rt, nominal_z, z_tol)
        if a is not None and b is not None:
            xl.append(a)
            xr.append(b)
    if len(xl) < 3:
        raise CalibrationError(f"only {len(xl)} frames show both tags of gripper {gid} at the nominal distance")
    xl_a, xr_a = np.asarray(xl), np.asarray(xr)
    raw = xr_a - xl_a
    return GripperRange(
        gripper_id=gid,
        left_tag=lt,
        right_tag=rt,
        min_width_m=float(raw.min()),
        max_width_m=float(raw.max()),
        left_to_right=_fit_line(xl_a, xr_a),
        right_to_left=_fit_line(xr_a, xl_a),
        n_both=len(xl),
        detection_rate=rate,
    )


@dataclass
class WidthSamples:
    t: np.ndarray  # (k,) s, frames with a width
    width: np.ndarray  # (k,) m, 0 = closed
    raw: np.ndarray  # (k,) m, before clipping
    kind: np.ndarray  # (k,) 1 both tags, 2 left only, 3 right only
    n_frames: int


def widths(track: TagTrack, cal: GripperRange, *, nominal_z: float, z_tol: float = 0.08) -> WidthSamples:
    t, w, raw, kind = [], [], [], []
    for ti, d in zip(track.t, track.tags, strict=True):
        xl = _x(d, cal.left_tag, nominal_z, z_tol)
        xr = _x(d, cal.right_tag, nominal_z, z_tol)
        if xl is not None and xr is not None:
            r, k = xr - xl, 1
        elif xl is not None:
            r, k = cal.left_to_right.a + cal.left_to_right.b * xl - xl, 2
        elif xr is not None:
            r, k = xr - (cal.right_to_left.a + cal.right_to_left.b * xr), 3
        else:
            continue
        t.append(ti)
        raw.append(r)
        w.append(float(np.clip(r, cal.min_width_m, cal.max_width_m)) - cal.min_width_m)
        kind.append(k)
    return WidthSamples(np.asarray(t), np.asarray(w), np.asarray(raw), np.asarray(kind, dtype=np.int8), len(track.tags))


__all__ = [
    "TAG_DICT",
    "TAG_SIZE_M",
    "CalibrationError",
    "GripperRange",
    "TagTrack",
    "WidthSamples",
    "calibrate",
    "detect_tags",
    "make_detector",
    "tag_object_points",
    "widths",
]
