"""Deterministic farthest point sampling (numpy).

Start at the first candidate (raster order), then repeatedly take the candidate farthest from everything taken
so far (ties: the lowest index, ``argmax``). Distances are rigid-motion invariant, so the result does not
depend on the frame the points are expressed in (up to floating-point ties).
"""

from __future__ import annotations

import numpy as np


def farthest_point_sampling(points: np.ndarray, k: int) -> np.ndarray:
    """Indices (k,) into ``points`` (N, 3), N >= k >= 1, in selection order."""
    pts = np.asarray(points, dtype=np.float32)
    n = pts.shape[0]
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must be (N, 3), got {pts.shape}")
    if not 1 <= k <= n:
        raise ValueError(f"cannot sample {k} of {n} points")
    x, y, z = (np.ascontiguousarray(pts[:, i]) for i in range(3))
    out = np.empty(k, dtype=np.int64)
    min_d = np.full(n, np.inf, dtype=np.float32)
    i = 0
    for j in range(k):
        out[j] = i
        d = (x - x[i]) ** 2 + (y - y[i]) ** 2 + (z - z[i]) ** 2
        np.minimum(min_d, d, out=min_d)
        i = int(np.argmax(min_d))
    return out


__all__ = ["farthest_point_sampling"]
