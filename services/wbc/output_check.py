"""The last gate before a command leaves the controller: position and velocity limits of every output.

Nothing is forwarded unchecked: ``OutputCheck.violations`` returns an empty tuple for a good command and a
description of each bad value otherwise (the controller then holds instead and counts it). Given the previous
command's base velocity it also checks the base acceleration (the change per tick the base can realise).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from common.robot_model import COMMAND_JOINTS

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class OutputLimits:
    """Limits of one command, in ``COMMAND_JOINTS`` order (velocity 0 = the joint must not move)."""

    q_lower: F64  # (22,)
    q_upper: F64  # (22,)
    dq_max: F64  # (22,)
    base_max: F64  # (3,) |vx|, |vy| m/s, |wz| rad/s in the base frame
    width_max: float
    base_speed_max: float | None = None  # |(vx, vy)| m/s when the translation limit is a disc
    zero_sum: tuple[int, ...] = ()  # indices whose velocities must sum to zero (upright)
    base_step_max: F64 | None = None  # (2,) max |d(vx, vy)| m/s and |d wz| rad/s per tick vs the previous command


class OutputCheck:
    def __init__(self, limits: OutputLimits, tolerance: float) -> None:
        self.limits = limits
        self.tol = float(tolerance)
        tol = self.tol
        # One stacked bound vector [q, dq, base_velocity, widths]; NaN compares false, so it fails too.
        self._lo = np.concatenate(
            [limits.q_lower - tol, -limits.dq_max - tol, -limits.base_max - tol, np.full(2, -tol)]
        )
        self._hi = np.concatenate(
            [limits.q_upper + tol, limits.dq_max + tol, limits.base_max + tol, np.full(2, limits.width_max + tol)]
        )
        self._zero_sum = np.array(limits.zero_sum, dtype=np.int64)

    def violations(
        self, q: F64, dq: F64, base_velocity: F64, widths: F64, prev_base_velocity: F64 | None = None
    ) -> tuple[str, ...]:
        """() if the command is within every limit, else one description per violated limit.
        ``prev_base_velocity`` (the previous command's, base frame) enables the base acceleration check."""
        x = np.concatenate([q, dq, base_velocity, widths])
        ok = bool(((x >= self._lo) & (x <= self._hi)).all())
        if ok and self._zero_sum.size:
            ok = abs(float(dq[self._zero_sum].sum())) <= self.tol
        if ok and self.limits.base_speed_max is not None:
            ok = math.hypot(float(base_velocity[0]), float(base_velocity[1])) <= self.limits.base_speed_max + self.tol
        step = self.limits.base_step_max
        if ok and step is not None and prev_base_velocity is not None:
            d = base_velocity - prev_base_velocity
            ok = math.hypot(float(d[0]), float(d[1])) <= step[0] + self.tol and abs(float(d[2])) <= step[1] + self.tol
        if ok:
            return ()
        return self._describe(q, dq, base_velocity, widths, prev_base_velocity)

    def _describe(
        self, q: F64, dq: F64, base_velocity: F64, widths: F64, prev_base_velocity: F64 | None = None
    ) -> tuple[str, ...]:
        lim, tol = self.limits, self.tol
        out: list[str] = []
        for name, arr in (("q", q), ("dq", dq), ("base_velocity", base_velocity), ("gripper_widths", widths)):
            if not np.all(np.isfinite(arr)):
                out.append(f"{name} is not finite: {arr}")
        for i, j in enumerate(COMMAND_JOINTS):
            if q[i] < lim.q_lower[i] - tol or q[i] > lim.q_upper[i] + tol:
                out.append(f"{j}: position {q[i]:.6f} outside [{lim.q_lower[i]:.6f}, {lim.q_upper[i]:.6f}]")
            if abs(dq[i]) > lim.dq_max[i] + tol:
                out.append(f"{j}: velocity {dq[i]:.6f} exceeds {lim.dq_max[i]:.6f}")
        for i, axis in enumerate(("vx", "vy", "wz")):
            if abs(base_velocity[i]) > lim.base_max[i] + tol:
                out.append(f"base {axis}: {base_velocity[i]:.6f} exceeds {lim.base_max[i]:.6f}")
        if lim.base_speed_max is not None:
            speed = math.hypot(float(base_velocity[0]), float(base_velocity[1]))
            if speed > lim.base_speed_max + tol:
                out.append(f"base speed {speed:.6f} exceeds {lim.base_speed_max:.6f}")
        if lim.base_step_max is not None and prev_base_velocity is not None:
            d = base_velocity - prev_base_velocity
            dv = math.hypot(float(d[0]), float(d[1]))
            if dv > lim.base_step_max[0] + tol:
                out.append(f"base velocity change {dv:.6f} m/s in one tick exceeds {lim.base_step_max[0]:.6f}")
            if abs(float(d[2])) > lim.base_step_max[1] + tol:
                out.append(f"base wz change {float(d[2]):.6f} rad/s in one tick exceeds {lim.base_step_max[1]:.6f}")
        for i, side in enumerate(("left", "right")):
            if widths[i] < -tol or widths[i] > lim.width_max + tol:
                out.append(f"gripper {side}: width {widths[i]:.6f} outside [0, {lim.width_max}]")
        if lim.zero_sum:
            s = float(dq[list(lim.zero_sum)].sum())
            if abs(s) > tol:
                names = ", ".join(COMMAND_JOINTS[i] for i in lim.zero_sum)
                out.append(f"velocities of {names} sum to {s:.3e}, not 0")
        return tuple(out) or ("non-finite value",)
