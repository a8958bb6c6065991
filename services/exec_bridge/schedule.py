"""The time-indexed scheduled action buffer.

Rows are actions in the 23-D layout (``common.action_layout``) due at robot times ``t_ns``. A new chunk:
1. drops every action due before ``now + exec_latency`` (stale: the robot could not reach it in time; an action
   exactly at that boundary is kept);
2. replaces the buffer from its first surviving action on (``replace``), or, with ``crossfade``, blends the old plan
   into the new one over ``crossfade_ns`` from that point (old weight 1 -> 0, positions/look-at/widths linear,
   rotations by slerp).
Sampling interpolates between the bracketing 20 Hz actions; outside the buffered span it returns None (dry).

For a policy that also sends a 6-DoF head pose (``PolicyMeta.head_pose``), rows are ``WITH_HEAD_DIM`` wide: the
23-D action, then the head position (``HEAD_POS``) and the head rotation in 6D (``HEAD_ROT6D``), interpolated
like the TCPs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common import action_layout as al
from common.geometry import mat_from_rot6d, mat_to_quat, quat_to_mat, rot6d_from_mat, slerp

HEAD_POS = slice(al.ACTION_DIM, al.ACTION_DIM + 3)
HEAD_ROT6D = slice(al.ACTION_DIM + 3, al.ACTION_DIM + 9)
WITH_HEAD_DIM = al.ACTION_DIM + 9


def interp_actions(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    """Blend two actions: linear for positions, look-at and widths; slerp for the rotations (two TCPs, and the
    head's in rows of ``WITH_HEAD_DIM``)."""
    out = (1.0 - w) * a + w * b
    rots = (
        (al.LEFT_ROT6D, al.RIGHT_ROT6D, HEAD_ROT6D) if a.shape[-1] == WITH_HEAD_DIM else (al.LEFT_ROT6D, al.RIGHT_ROT6D)
    )
    for rot in rots:
        qa = mat_to_quat(mat_from_rot6d(a[rot]))
        qb = mat_to_quat(mat_from_rot6d(b[rot]))
        out[rot] = rot6d_from_mat(quat_to_mat(slerp(qa, qb, w)))
    return out


@dataclass(frozen=True)
class MergeResult:
    kept: int
    dropped_stale: int
    replaced: int
    blended: int
    first_kept_ns: int | None


@dataclass(frozen=True)
class Sample:
    action: np.ndarray
    t_lo: int
    t_hi: int
    arrival_lo: int
    arrival_hi: int


class ScheduledBuffer:
    def __init__(self, mode: str = "replace", crossfade_ns: int = 0, width: int = al.ACTION_DIM) -> None:
        if mode not in ("replace", "crossfade"):
            raise ValueError(f"overlap mode {mode!r} is not 'replace' or 'crossfade'")
        if width not in (al.ACTION_DIM, WITH_HEAD_DIM):
            raise ValueError(f"row width {width} is neither {al.ACTION_DIM} nor {WITH_HEAD_DIM}")
        self.mode = mode
        self.crossfade_ns = crossfade_ns
        self.width = width
        self.t = np.zeros(0, dtype=np.int64)
        self.a = np.zeros((0, width))
        self.arrival = np.zeros(0, dtype=np.int64)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def clear(self) -> None:
        self.t = self.t[:0]
        self.a = self.a[:0]
        self.arrival = self.arrival[:0]

    @property
    def end_ns(self) -> int | None:
        return int(self.t[-1]) if len(self) else None

    def merge(self, t_ns: np.ndarray, actions: np.ndarray, now_ns: int, exec_latency_ns: int) -> MergeResult:
        t_ns = np.asarray(t_ns, dtype=np.int64)
        if t_ns.ndim != 1 or actions.shape != (t_ns.shape[0], self.width):
            raise ValueError(f"chunk shapes {t_ns.shape} / {actions.shape} do not match")
        if np.any(np.diff(t_ns) <= 0):
            raise ValueError("chunk action times must increase")
        earliest = now_ns + exec_latency_ns
        keep = t_ns >= earliest
        dropped = int((~keep).sum())
        if not keep.any():
            return MergeResult(0, dropped, 0, 0, None)
        nt, na = t_ns[keep], np.array(actions[keep], dtype=np.float64)
        first = int(nt[0])
        blended = 0
        if self.mode == "crossfade" and self.crossfade_ns > 0 and len(self):
            for i, ti in enumerate(nt):
                if ti - first >= self.crossfade_ns:
                    break
                old = self.sample(int(ti))
                if old is None:
                    break
                w = (ti - first) / self.crossfade_ns
                na[i] = interp_actions(old.action, na[i], float(w))
                blended += 1
        old_keep = self.t < first
        replaced = int((~old_keep).sum())
        self.t = np.concatenate([self.t[old_keep], nt])
        self.a = np.concatenate([self.a[old_keep], na])
        self.arrival = np.concatenate([self.arrival[old_keep], np.full(nt.shape[0], now_ns, dtype=np.int64)])
        return MergeResult(int(nt.shape[0]), dropped, replaced, blended, first)

    def trim_before(self, t_ns: int) -> None:
        """Forget actions no longer needed to sample at or after ``t_ns`` (keeps one bracketing action)."""
        i = int(np.searchsorted(self.t, t_ns, side="right")) - 1
        if i > 0:
            self.t, self.a, self.arrival = self.t[i:], self.a[i:], self.arrival[i:]

    def sample(self, t_ns: int) -> Sample | None:
        if not len(self) or t_ns < self.t[0] or t_ns > self.t[-1]:
            return None
        i = int(np.searchsorted(self.t, t_ns, side="right"))
        if i >= len(self):
            j = len(self) - 1
            return Sample(self.a[j].copy(), int(self.t[j]), int(self.t[j]), int(self.arrival[j]), int(self.arrival[j]))
        lo, hi = i - 1, i
        t0, t1 = int(self.t[lo]), int(self.t[hi])
        w = (t_ns - t0) / (t1 - t0)
        return Sample(interp_actions(self.a[lo], self.a[hi], w), t0, t1, int(self.arrival[lo]), int(self.arrival[hi]))
