"""Head pointmap -> the policy's 3D tokens: validity, arm mask and token selection (numpy).

For one observation step: the (g, g, 3) camera-frame pointmap (one point per 16x16 patch, the bridge's
nearest-neighbour downsampling, ``common.pointmap.downsample_nearest``) is

1. flattened in raster order (patch index ``r * g + c``, the order of DINOv3's patch tokens);
2. checked for points: ``(0, 0, 0)`` means "no point" (``common.pointmap.valid_points``);
3. range- and arm-masked: a point is dropped when its camera depth is outside ``depth_range_m`` (the authors'
   ``depth_range`` crop, ``0.1 < z < 4.0`` m), or when it is more than ``margin_m`` behind either gripper
   (``p . forward < -margin`` in that gripper's frame at the same step), since the arms originate behind the
   grippers (the paper's ``z < 0`` rule is ``margin = 0``; the authors' code keeps ``z > -0.13`` m, the finger
   length, so fingers and held objects stay);
4. reduced to ``k`` tokens: farthest point sampling over the kept points when more than ``k`` remain,
   otherwise all kept points followed by the lowest-index dropped ones as padding, which carry ``keep =
   False``;
5. moved into the reference frame (latest left gripper) for the 3D encoding.

Selection (4) runs on the camera-frame points, so it depends only on the step's own data and can be cached.
"""

from __future__ import annotations

import hashlib
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from common.pointmap import valid_points
from hommi.representation.fps import farthest_point_sampling
from hommi.representation.frames import change_frame, points_to_frame


@dataclass(frozen=True)
class HeadTokens:
    """One step's selected tokens: patch indices (k,), reference-frame points (k, 3) float32, keep mask
    (k,)."""

    patch_index: np.ndarray
    points: np.ndarray
    keep: np.ndarray


def arm_keep_mask(
    points_odom: np.ndarray,
    T_odom_left: np.ndarray,
    T_odom_right: np.ndarray,
    forward_axis: np.ndarray,
    *,
    margin_m: float = 0.0,
) -> np.ndarray:
    """(N,) True where a point (N, 3, odometry) is in front of both grippers, or at most ``margin_m`` behind
    (``p . forward >= 0`` for margin 0, ``> -margin`` otherwise)."""
    axis = np.asarray(forward_axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    keep = np.ones(points_odom.shape[0], dtype=bool)
    for T_odom_gripper in (T_odom_left, T_odom_right):
        T = np.asarray(T_odom_gripper, dtype=np.float64)
        # p_gripper = R^T (p - t); p_gripper . axis = (p - t) . (R axis)
        fwd_odom = T[:3, :3] @ axis
        along = (points_odom - T[:3, 3]) @ fwd_odom
        keep &= along >= 0.0 if margin_m == 0.0 else along > -margin_m
    return keep


def depth_keep_mask(pm_cam: np.ndarray, depth_range_m: tuple[float, float] | None) -> np.ndarray:
    """(N,) True where the camera-frame depth z is strictly inside ``depth_range_m`` (None: everything)."""
    if depth_range_m is None:
        return np.ones(pm_cam.shape[0], dtype=bool)
    z = pm_cam[:, 2]
    return (z > depth_range_m[0]) & (z < depth_range_m[1])


def select_tokens(points: np.ndarray, keep: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """(indices (k,), keep (k,)): FPS over kept points, or all kept points padded with dropped ones."""
    n = points.shape[0]
    if k > n:
        raise ValueError(f"cannot select {k} tokens from {n} points")
    kept = np.flatnonzero(keep)
    if kept.size > k:
        idx = kept[farthest_point_sampling(points[kept], k)]
        return idx, np.ones(k, dtype=bool)
    dropped = np.flatnonzero(~keep)[: k - kept.size]
    idx = np.concatenate([kept, dropped]).astype(np.int64)
    return idx, np.arange(k) < kept.size


class TokenSelectionCache:
    """LRU cache of ``select_tokens`` results keyed by a hash of the step's pointmap and poses.

    Consecutive observation windows share steps; caching halves the FPS work at T_o = 2.
    """

    def __init__(self, capacity: int = 8) -> None:
        self.capacity = capacity
        self._items: OrderedDict[bytes, tuple[np.ndarray, np.ndarray]] = OrderedDict()
        self.hits = 0
        self.misses = 0

    @staticmethod
    def key(*arrays: np.ndarray, k: int, extra: bytes = b"") -> bytes:
        h = hashlib.blake2b(digest_size=16)
        for arr in arrays:
            a = np.ascontiguousarray(arr)
            h.update(str(a.dtype).encode() + str(a.shape).encode())
            h.update(a.tobytes())
        h.update(str(k).encode() + extra)
        return h.digest()

    def get(self, key: bytes) -> tuple[np.ndarray, np.ndarray] | None:
        item = self._items.get(key)
        if item is None:
            self.misses += 1
            return None
        self._items.move_to_end(key)
        self.hits += 1
        return item

    def put(self, key: bytes, value: tuple[np.ndarray, np.ndarray]) -> None:
        self._items[key] = value
        self._items.move_to_end(key)
        while len(self._items) > self.capacity:
            self._items.popitem(last=False)

    def clear(self) -> None:
        self._items.clear()


def head_tokens(
    pointmap_cam: np.ndarray,
    T_odom_camera: np.ndarray,
    T_odom_left: np.ndarray,
    T_odom_right: np.ndarray,
    T_ref_odom: np.ndarray,
    *,
    k: int,
    arm_mask: bool,
    forward_axis: np.ndarray,
    arm_margin_m: float = 0.0,
    depth_range_m: tuple[float, float] | None = None,
    cache: TokenSelectionCache | None = None,
) -> HeadTokens:
    """Tokens of one step: ``pointmap_cam`` (g, g, 3) camera frame; poses (4, 4) of that step in odometry."""
    pm = np.asarray(pointmap_cam, dtype=np.float32).reshape(-1, 3)
    key = None
    selection = None
    if cache is not None:
        extra = (b"arm" if arm_mask else b"noarm") + repr((arm_margin_m, depth_range_m)).encode()
        key = cache.key(pm, T_odom_camera, T_odom_left, T_odom_right, np.asarray(forward_axis), k=k, extra=extra)
        selection = cache.get(key)
    if selection is None:
        keep = valid_points(pm) & depth_keep_mask(pm, depth_range_m)
        if arm_mask:
            points_odom = points_to_frame(T_odom_camera, pm)
            keep &= arm_keep_mask(points_odom, T_odom_left, T_odom_right, forward_axis, margin_m=arm_margin_m)
        selection = select_tokens(pm, keep, k)
        if cache is not None and key is not None:
            cache.put(key, selection)
    idx, keep_sel = selection
    T_ref_cam = change_frame(T_ref_odom, T_odom_camera)
    pts_ref = points_to_frame(T_ref_cam, pm[idx]).astype(np.float32)
    return HeadTokens(patch_index=idx.copy(), points=pts_ref, keep=keep_sel.copy())


__all__ = ["HeadTokens", "TokenSelectionCache", "arm_keep_mask", "depth_keep_mask", "head_tokens", "select_tokens"]
