"""Recent robot poses by robot time: to place a camera frame (and its arm mask) where the robot was at capture."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from common.geometry import pose7_to_T
from common.schemas import RobotState


@dataclass(frozen=True)
class PoseAt:
    """Poses (4x4, odometry) of one state."""

    t_ns: int
    T_odom_base: np.ndarray
    T_odom_left: np.ndarray
    T_odom_right: np.ndarray
    T_odom_head: np.ndarray


class PoseHistory:
    """The last ``size`` states' poses; ``at(t)`` is the one nearest in time (states arrive in time order)."""

    def __init__(self, size: int | None = 512) -> None:
        """``size=None`` keeps every state (offline: a whole recording)."""
        self._t: deque[int] = deque(maxlen=size)
        self._p: deque[PoseAt] = deque(maxlen=size)
        self._ts: np.ndarray | None = None  # cached array of _t (rebuilt after an add)

    def __len__(self) -> int:
        return len(self._t)

    def add(self, st: RobotState) -> PoseAt:
        p = PoseAt(
            st.capture_ns,
            pose7_to_T(st.base_pose),
            pose7_to_T(st.ee_left),
            pose7_to_T(st.ee_right),
            pose7_to_T(st.head_pose),
        )
        self._ts = None
        if self._t and st.capture_ns < self._t[-1]:  # out of order (offline files): rebuild sorted
            items = sorted([*zip(self._t, self._p, strict=True), (p.t_ns, p)], key=lambda x: x[0])
            self._t.clear()
            self._p.clear()
            for t, q in items[-(self._t.maxlen or len(items)) :]:
                self._t.append(t)
                self._p.append(q)
        else:
            self._t.append(st.capture_ns)
            self._p.append(p)
        return p

    def at(self, t_ns: int, max_gap_ns: int | None = None) -> PoseAt | None:
        """The state nearest ``t_ns``; None if there is none (or the nearest is more than ``max_gap_ns`` away)."""
        if not self._t:
            return None
        if self._ts is None:
            self._ts = np.fromiter(self._t, dtype=np.int64, count=len(self._t))
        ts = self._ts
        i = int(np.searchsorted(ts, t_ns))
        cands = [j for j in (i - 1, i) if 0 <= j < len(ts)]
        j = min(cands, key=lambda k: abs(int(ts[k]) - t_ns))
        if max_gap_ns is not None and abs(int(ts[j]) - t_ns) > max_gap_ns:
            return None
        return self._p[j]

    @property
    def latest(self) -> PoseAt | None:
        return self._p[-1] if self._p else None
