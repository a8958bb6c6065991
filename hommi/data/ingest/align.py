"""One grid of absolute times for all phones, poses on it (linear positions, slerp rotations: the authors
interpolate rotation vectors linearly, notes-data.md section 7), and the latest frame of each stream at each step."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def make_grid(spans: list[tuple[float, float]], fps: float) -> np.ndarray:
    """``arange(max start, min end, 1/fps)`` over the phones' (first, last) pose times (s, absolute)."""
    start = max(s for s, _ in spans)
    end = min(e for _, e in spans)
    if end <= start:
        return np.zeros(0)
    n = int(np.floor((end - start) * fps + 1e-9)) + 1
    return start + np.arange(n) / fps


def interpolate_poses(t_src: np.ndarray, T_src: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Poses (4x4) at times ``t`` inside ``[t_src[0], t_src[-1]]``: positions linear, rotations slerp."""
    if t.size and (t[0] < t_src[0] - 1e-9 or t[-1] > t_src[-1] + 1e-9):
        raise ValueError(f"grid [{t[0]:.3f}, {t[-1]:.3f}] leaves the poses' span [{t_src[0]:.3f}, {t_src[-1]:.3f}]")
    tc = np.clip(t, t_src[0], t_src[-1])
    out = np.zeros((t.size, 4, 4))
    for k in range(3):
        out[:, k, 3] = np.interp(tc, t_src, T_src[:, k, 3])
    out[:, :3, :3] = Slerp(t_src, Rotation.from_matrix(T_src[:, :3, :3]))(tc).as_matrix()
    out[:, 3, 3] = 1.0
    return out


def latest_index(times: np.ndarray, t: np.ndarray) -> np.ndarray:
    """For each ``t``, the index of the most recent entry of ``times`` at or before it (0 before the first)."""
    return np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(times) - 1).astype(np.int64)


def interpolate_hold(t_src: np.ndarray, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear interpolation with the end values held outside the samples (widths, look-at depths)."""
    if t_src.size == 0:
        return np.full(t.shape, np.nan)
    return np.interp(t, t_src, x)


__all__ = ["interpolate_hold", "interpolate_poses", "latest_index", "make_grid"]
