"""Depth, pointmaps and patch downsampling (camera frame, OpenCV convention: x right, y down, z forward)."""

from __future__ import annotations

import numpy as np

from common.schemas import Intrinsics


def depth_to_pointmap(depth: np.ndarray, K: Intrinsics) -> np.ndarray:
    """(H, W) float32 depth in metres -> (H, W, 3) float32 points; depth 0 gives the point (0, 0, 0)."""
    h, w = depth.shape
    if (h, w) != (K.height, K.width):
        raise ValueError(f"depth {depth.shape} does not match intrinsics {K.height}x{K.width}")
    xs = (np.arange(w, dtype=np.float32) - np.float32(K.cx)) / np.float32(K.fx)
    ys = (np.arange(h, dtype=np.float32) - np.float32(K.cy)) / np.float32(K.fy)
    z = depth.astype(np.float32, copy=False)
    out = np.empty((h, w, 3), dtype=np.float32)  # written in place: no (H, W) temporaries stacked afterwards
    np.multiply(xs[None, :], z, out=out[..., 0])
    np.multiply(ys[:, None], z, out=out[..., 1])
    out[..., 2] = z
    return out


def downsample_nearest(a: np.ndarray, out_hw: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour downsampling of an (H, W, ...) map to ``out_hw``, taking the centre pixel of each cell
    (for a 512 -> 32 pointmap: one point per 16x16 patch, the patch's centre pixel (8, 8))."""
    h, w = a.shape[:2]
    oh, ow = out_hw
    if oh > h or ow > w:
        raise ValueError(f"cannot downsample {h}x{w} to a larger {oh}x{ow}")
    rows = ((np.arange(oh) + 0.5) * h / oh).astype(np.int64)
    cols = ((np.arange(ow) + 0.5) * w / ow).astype(np.int64)
    return a[rows[:, None], cols[None, :]]


def pointmap_at(depth: np.ndarray, K: Intrinsics, out_hw: tuple[int, int]) -> np.ndarray:
    """``downsample_nearest(depth_to_pointmap(depth, K), out_hw)`` without the full-size pointmap: the same
    patch-centre pixels back-projected with the same float32 operations, so bit for bit the same points."""
    h, w = depth.shape
    if (h, w) != (K.height, K.width):
        raise ValueError(f"depth {depth.shape} does not match intrinsics {K.height}x{K.width}")
    oh, ow = out_hw
    if oh > h or ow > w:
        raise ValueError(f"cannot downsample {h}x{w} to a larger {oh}x{ow}")
    rows = ((np.arange(oh) + 0.5) * h / oh).astype(np.int64)
    cols = ((np.arange(ow) + 0.5) * w / ow).astype(np.int64)
    xs = ((np.arange(w, dtype=np.float32) - np.float32(K.cx)) / np.float32(K.fx))[cols]
    ys = ((np.arange(h, dtype=np.float32) - np.float32(K.cy)) / np.float32(K.fy))[rows]
    z = depth.astype(np.float32, copy=False)[rows[:, None], cols[None, :]]
    out = np.empty((oh, ow, 3), dtype=np.float32)
    np.multiply(xs[None, :], z, out=out[..., 0])
    np.multiply(ys[:, None], z, out=out[..., 1])
    out[..., 2] = z
    return out


def valid_points(pm: np.ndarray) -> np.ndarray:
    """Boolean mask of pointmap entries that hold a point (not the (0, 0, 0) 'no point' marker)."""
    return np.any(pm != 0.0, axis=-1)
