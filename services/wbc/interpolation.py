"""Temporal command interpolation (paper appendix "Temporal Command Interpolation").

A target received at ``t0`` (its ``start_ns``, or the receive time if it arrives late: the paper's and the
authors' t0) with duration ``T`` is blended with the previous one by ``alpha(t) = min(1, (t - t0) / T)``:
positions (and the look-at point) lerp, rotations slerp, gripper widths are linear. The "previous" end of a
segment is where the interpolated command *was* when the new target took over, which equals the previous target
when targets arrive on schedule (the paper's case) and avoids a jump when one arrives early or late.
``reseed`` restarts the active segment from a given pose at a given time, which is how the controller resumes
after a hold without a jump.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from common.geometry import pose7_interp
from common.schemas import WbcTarget

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class HandEye:
    """One hand-eye command: two TCP poses (7-vectors, odometry), the gaze point and gripper widths."""

    ee_left: F64
    ee_right: F64
    look_at: F64
    gripper_widths: F64
    head_pose: F64 | None = None  # 6-DoF head target (head-task mode), pose7 in odometry

    @staticmethod
    def of(target: WbcTarget) -> HandEye:
        return HandEye(
            np.array(target.ee_left, dtype=np.float64),
            np.array(target.ee_right, dtype=np.float64),
            np.array(target.look_at, dtype=np.float64),
            np.array(target.gripper_widths, dtype=np.float64),
            None if target.head_pose is None else np.array(target.head_pose, dtype=np.float64),
        )

    def blend(self, other: HandEye, alpha: float) -> HandEye:
        """``self`` at alpha = 0, ``other`` at alpha = 1."""
        if alpha <= 0.0:
            return self
        if alpha >= 1.0:
            return other
        head = other.head_pose
        if head is not None and self.head_pose is not None:
            head = pose7_interp(self.head_pose, head, alpha)
        return HandEye(
            pose7_interp(self.ee_left, other.ee_left, alpha),
            pose7_interp(self.ee_right, other.ee_right, alpha),
            (1.0 - alpha) * self.look_at + alpha * other.look_at,
            (1.0 - alpha) * self.gripper_widths + alpha * other.gripper_widths,
            head,
        )


def progress(t_ns: int, t0_ns: int, duration_ns: int) -> float:
    """The paper's ``alpha = min(1, (t - t0) / T)``, also clipped at 0 for a segment that starts later."""
    return min(1.0, max(0.0, (t_ns - t0_ns) / duration_ns))


class TargetInterpolator:
    """Holds the active segment ``start -> goal`` over ``[t0, t0 + T]``."""

    def __init__(self) -> None:
        self._start: HandEye | None = None
        self._goal: HandEye | None = None
        self._t0_ns = 0
        self._duration_ns = 1

    @property
    def active(self) -> bool:
        return self._goal is not None

    @property
    def goal(self) -> HandEye | None:
        return self._goal

    @property
    def segment(self) -> tuple[int, int]:
        """(t0_ns, duration_ns) of the active segment."""
        return self._t0_ns, self._duration_ns

    def push(self, target: WbcTarget, now_ns: int) -> None:
        """Make ``target`` the goal; the segment starts where the command is at ``now_ns``, at
        ``t0 = max(start_ns, now_ns)``: a target received late starts its interpolation when it is received (the
        paper's t0 and the authors'), so it never jumps the goal; one received early waits for its start."""
        goal = HandEye.of(target)
        self._start = self.sample(now_ns) if self._goal is not None else goal
        self._goal = goal
        self._t0_ns = max(target.start_ns, now_ns)
        self._duration_ns = target.duration_ns

    def reseed(self, start: HandEye, now_ns: int) -> None:
        """Restart the active segment from ``start`` no earlier than ``now_ns`` (resume without a jump)."""
        if self._goal is None:
            return
        self._start = start
        self._t0_ns = max(self._t0_ns, now_ns)

    def sample(self, t_ns: int) -> HandEye:
        if self._goal is None or self._start is None:
            raise RuntimeError("no target: push() one before sampling")
        return self._start.blend(self._goal, progress(t_ns, self._t0_ns, self._duration_ns))

    def clear(self) -> None:
        self._start = None
        self._goal = None
