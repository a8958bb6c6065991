"""Time-indexed sensor histories on the robot clock: camera frames (latency-corrected), robot state and the sim's
privileged scene state."""

from __future__ import annotations

import bisect
from collections import deque
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from common.codec import Deferred
from common.geometry import slerp
from common.schemas import CameraFrame, RobotState, SceneObjects

T = TypeVar("T")


class TimedHistory(Generic[T]):
    """Messages of one stream ordered by (corrected) capture time ``t_ns``; nearest-in-time lookup."""

    def __init__(self, horizon_ns: int) -> None:
        self.horizon_ns = horizon_ns
        self._t: deque[int] = deque()
        self._f: deque[T] = deque()
        self.out_of_order = 0

    def drop_before(self, t_ns: int) -> None:
        """Forget everything older than ``t_ns`` (a new episode)."""
        while self._t and self._t[0] < t_ns:
            self._t.popleft()
            self._f.popleft()

    def add(self, t_ns: int, frame: T) -> bool:
        """Keep the frame; False (counted) for a reordered or duplicate one, which never rewrites history."""
        if self._t and t_ns <= self._t[-1]:
            self.out_of_order += 1
            return False
        self._t.append(t_ns)
        self._f.append(frame)
        while self._t and self._t[0] < t_ns - self.horizon_ns:
            self._t.popleft()
            self._f.popleft()
        return True

    @property
    def latest_t(self) -> int | None:
        return self._t[-1] if self._t else None

    def nearest(self, t_ns: int, tol_ns: int) -> tuple[int, T] | None:
        """The frame closest to ``t_ns`` if within ``tol_ns``."""
        if not self._t:
            return None
        ts = self._t
        i = bisect.bisect_left(ts, t_ns)
        best = None
        for j in (i - 1, i):
            if 0 <= j < len(ts):
                d = abs(ts[j] - t_ns)
                if d <= tol_ns and (best is None or d < best[0]):
                    best = (d, j)
        if best is None:
            return None
        return ts[best[1]], self._f[best[1]]


FrameHistory = TimedHistory[CameraFrame]
ObjectsHistory = TimedHistory[Deferred[SceneObjects]]  # validated when a window uses one


@dataclass(frozen=True)
class Proprio:
    """Proprioception at one time (odometry frame, 7-vector poses)."""

    ee_left: np.ndarray
    ee_right: np.ndarray
    gripper_widths: np.ndarray
    base_pose: np.ndarray
    head_pose: np.ndarray


def _interp_pose(a: np.ndarray, b: np.ndarray, w: float) -> np.ndarray:
    return np.concatenate([(1 - w) * a[:3] + w * b[:3], slerp(a[3:7], b[3:7], w)])


class StateHistory:
    """Robot states ordered by (latency-corrected) capture time; interpolates proprioception."""

    def __init__(self, horizon_ns: int, latency_ns: int = 0) -> None:
        self.horizon_ns = horizon_ns
        self.latency_ns = latency_ns
        self._t: list[int] = []
        self._s: list[RobotState] = []
        self.out_of_order = 0

    def add(self, st: RobotState) -> None:
        t = st.capture_ns - self.latency_ns
        if self._t and t <= self._t[-1]:
            self.out_of_order += 1
            return
        self._t.append(t)
        self._s.append(st)
        cut = bisect.bisect_left(self._t, t - self.horizon_ns)
        if cut > 64:  # amortised trimming
            del self._t[:cut]
            del self._s[:cut]

    def drop_before(self, t_ns: int) -> None:
        """Forget every state older than ``t_ns`` (a new episode)."""
        cut = bisect.bisect_left(self._t, t_ns)
        del self._t[:cut]
        del self._s[:cut]

    @property
    def latest(self) -> RobotState | None:
        return self._s[-1] if self._s else None

    @property
    def latest_t(self) -> int | None:
        return self._t[-1] if self._t else None

    def at(self, t_ns: int, extrapolate_ns: int = 0) -> Proprio | None:
        """Proprioception at ``t_ns``: slerp rotations, lerp the rest. Past the newest state by at most
        ``extrapolate_ns`` the newest state is held; outside the history, None."""
        if not self._t or t_ns < self._t[0]:
            return None
        if t_ns >= self._t[-1]:
            if t_ns - self._t[-1] > extrapolate_ns:
                return None
            s = self._s[-1]
            return Proprio(s.ee_left, s.ee_right, s.gripper_widths, s.base_pose, s.head_pose)
        i = bisect.bisect_right(self._t, t_ns)
        t0, t1 = self._t[i - 1], self._t[i]
        a, b = self._s[i - 1], self._s[i]
        w = (t_ns - t0) / (t1 - t0)
        return Proprio(
            _interp_pose(a.ee_left, b.ee_left, w),
            _interp_pose(a.ee_right, b.ee_right, w),
            (1 - w) * a.gripper_widths + w * b.gripper_widths,
            _interp_pose(a.base_pose, b.base_pose, w),
            _interp_pose(a.head_pose, b.head_pose, w),
        )
