"""Per-phone wall-clock offsets from the motion the phones share (the operator's body moves all three).

Each phone stamps with its own wall clock; ARKit's shared world frame makes their motions comparable. For each
phone, the lag that maximises the correlation of its world-frame velocity with the reference phone's over the
first ``window_s`` seconds of the common span is its offset (1 ms search, parabolic sub-sample peak). A phone whose
clock reads ``e`` seconds ahead of the reference has offset ``+e``; its corrected times are ``t - offset``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OffsetEstimate:
    side: str
    offset_s: float  # this phone's clock minus the reference's
    correlation: float  # peak normalised correlation (1 = identical motion)
    applied: bool
    note: str

    def as_dict(self) -> dict:
        return {
            "side": self.side,
            "offset_ms": round(self.offset_s * 1e3, 3),
            "correlation": round(self.correlation, 4),
            "applied": self.applied,
            "note": self.note,
        }


def _at(t: np.ndarray, v: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """(len(grid), 3) velocities ``v`` (at times ``t``) interpolated at ``grid``."""
    return np.stack([np.interp(grid, t, v[:, k]) for k in range(3)], axis=-1)


def estimate_offset(
    t_ref: np.ndarray,
    p_ref: np.ndarray,
    t: np.ndarray,
    p: np.ndarray,
    *,
    window_s: float,
    max_lag_s: float,
    step_s: float = 0.001,
) -> tuple[float, float]:
    """(offset_s, peak correlation) of a phone's positions ``p`` (n, 3) at its times ``t`` against the reference.
    The phone's velocity (``np.gradient`` over its whole track) is computed once and only interpolated per lag
    (it does not depend on the lag: the same numbers as differentiating at every lag, ~500x less work)."""
    start = max(t_ref[0], t[0]) + max_lag_s
    end = min(start + window_s, min(t_ref[-1], t[-1]) - max_lag_s)
    if end - start < 0.5:
        return 0.0, 0.0
    grid = np.arange(start, end, 1.0 / 240.0)
    a = _at(t_ref, np.gradient(p_ref, t_ref, axis=0), grid)
    a = a - a.mean(axis=0)
    na = np.linalg.norm(a)
    lags = np.arange(-max_lag_s, max_lag_s + step_s / 2, step_s)
    v = np.gradient(p, t, axis=0)
    every = _at(t, v, (grid[None, :] + lags[:, None]).ravel()).reshape(lags.size, grid.size, 3)  # one interp
    scores = np.empty(lags.size)
    for i in range(lags.size):
        b = every[i]
        b = b - b.mean(axis=0)
        nb = np.linalg.norm(b)
        scores[i] = float(np.sum(a * b) / (na * nb)) if na > 0 and nb > 0 else 0.0
    k = int(np.argmax(scores))
    off = float(lags[k])
    if 0 < k < lags.size - 1:
        y0, y1, y2 = scores[k - 1], scores[k], scores[k + 1]
        den = y0 - 2 * y1 + y2
        if den < 0:
            off += 0.5 * (y0 - y2) / den * step_s
    return off, float(scores[k])


__all__ = ["OffsetEstimate", "estimate_offset"]
