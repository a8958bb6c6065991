"""Head pointmaps and look-at labels from the cap phone's depth.

Pointmap (the authors' ``depth2xyzmap`` + ``get_image_transform_with_border(mode='pointmap')``): back-project each
depth pixel with the **depth intrinsics** (``layout.depth_intrinsics``) into the head camera optical frame, zero
invalid pixels, zero-pad to a square (black bars top and bottom), resize nearest to ``out`` x ``out``, float16. The
head RGB gets the same letterbox (``video.letterbox_geometry``), so pixel (u, v) of both shows the same point.

Look-at labels, two rules (``IngestConfig.look_at_rule``):

- ``ray`` (default, the paper: "the intersection of the center camera ray with the scene pointmap"): the optical
  axis projects to the principal point, so the intersection is the point (0, 0, z) with z the depth at
  (cx, cy), bilinear between the four neighbouring pixels when they agree (within 5 %), else the nearest valid
  one (a depth edge: no blend of foreground and background). None valid: no label at this step.
- ``authors`` (``lookat_util.compute_center_lookat_from_pointmap``): on the resized pointmap, the ``top_k`` = 50
  valid points with the smallest x^2 + y^2 (metric distance from the axis), label (0, 0, median z). The metric
  distance favours near points (a near pixel at the same image offset is closer to the axis), which biases z
  toward the camera on slanted surfaces and at depth edges (see tests/ingest/test_head_geometry.py).
"""

from __future__ import annotations

import cv2
import numpy as np

from common.pointmap import depth_to_pointmap
from common.schemas import Intrinsics


def intrinsics(K: np.ndarray, width: int, height: int) -> Intrinsics:
    return Intrinsics(
        width=width, height=height, fx=float(K[0, 0]), fy=float(K[1, 1]), cx=float(K[0, 2]), cy=float(K[1, 2])
    )


def valid_depth(depth: np.ndarray) -> np.ndarray:
    return np.isfinite(depth) & (depth > 0)


def to_float16(a: np.ndarray) -> np.ndarray:
    """float32 -> float16, round to nearest even: ``a.astype(np.float16)`` bit for bit (every float16 value,
    every midpoint between two and +-3 float32 ulps of both, the overflow edge and 32M random float32 patterns
    compared; NaN payloads aside, which no pointmap holds and ``encode_frames`` rejects), through OpenCV's F16C
    path: 0.08-0.14 instead of 1.1 CPU-ms for a 256x192x3 map (numpy's cast is scalar; OpenCV's on a
    3-channel array is not vectorised either, so the channels are flattened into one)."""
    if a.dtype != np.float32:
        raise TypeError(f"to_float16 takes float32, got {a.dtype}")
    flat = np.ascontiguousarray(a).reshape(a.shape[0], -1)
    return cv2.multiply(flat, 1.0, dtype=cv2.CV_16F).reshape(a.shape)


def pointmap_square(depth: np.ndarray, K: Intrinsics, out: int) -> np.ndarray:
    """(H, W) depth (m) -> (out, out, 3) float16 points in the camera optical frame, letterboxed like the RGB.
    Cast to float16 before the padding (the bars are zeros in either type; nearest resizing commutes with the
    cast), so only the depth's pixels are converted."""
    d = depth.astype(np.float32)
    ok = valid_depth(d)
    d = np.where(ok, d, 0.0).astype(np.float32)
    pm = depth_to_pointmap(d, K)
    pm[~ok] = 0.0
    h, w = d.shape
    size = max(h, w)
    top, left = (size - h) // 2, (size - w) // 2
    padded = np.zeros((size, size, 3), dtype=np.float16)
    padded[top : top + h, left : left + w] = to_float16(pm)
    if padded.shape[:2] != (out, out):  # 256 x 192 depth at pointmap_res 256: the padded map is the pointmap
        padded = cv2.resize(padded, (out, out), interpolation=cv2.INTER_NEAREST)
    return padded


def look_at_ray(depth: np.ndarray, K: Intrinsics, *, agree: float = 0.05) -> float:
    """z of the optical axis' intersection with the depth surface (m), NaN when there is no valid depth there."""
    h, w = depth.shape
    u, v = K.cx, K.cy
    u0, v0 = int(np.floor(u)), int(np.floor(v))
    if not (0 <= u0 < w - 1 and 0 <= v0 < h - 1):
        return float("nan")
    patch = depth[v0 : v0 + 2, u0 : u0 + 2].astype(np.float64)
    ok = valid_depth(patch)
    fu, fv = u - u0, v - v0
    wts = np.array([[(1 - fu) * (1 - fv), fu * (1 - fv)], [(1 - fu) * fv, fu * fv]])
    if ok.all() and patch.max() - patch.min() <= agree * patch.min():
        return float(np.sum(wts * patch))
    if ok.any():
        k = np.unravel_index(np.argmax(np.where(ok, wts, -1.0)), wts.shape)
        return float(patch[k])
    return float("nan")


def look_at_authors(pointmap: np.ndarray, top_k: int = 50) -> float:
    """The authors' rule on a (resized) pointmap: median z of the ``top_k`` valid points nearest the axis."""
    flat = pointmap.reshape(-1, 3).astype(np.float32)
    ok = (flat[:, 2] > 0) & np.isfinite(flat).all(axis=1)
    if not ok.any():
        return float("nan")
    pts = flat[ok]
    r2 = pts[:, 0] ** 2 + pts[:, 1] ** 2
    k = min(top_k, len(pts))
    idx = np.argpartition(r2, k - 1)[:k]
    return float(np.median(pts[idx, 2]))


__all__ = ["intrinsics", "look_at_authors", "look_at_ray", "pointmap_square", "to_float16", "valid_depth"]
