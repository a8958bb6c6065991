"""Incremental target safety (the HoMMI authors' rule, rby1-wbc ``control/rby1_wbc.py`` ``incremental_safety``):
a hand target more than ``max_translation_m`` or ``max_rotation_deg`` from the current hand command is not
taken as it is. The reference is where the interpolated command is when the target arrives (the start of its
segment), or the measured hand pose before tracking (first target, after a hold); the authors compare with the
measured pose, which also trips whenever the robot lags its stream by a tick (their 5 cm at 10 Hz is 0.5 m/s,
and a measured hand trails the target by one segment plus the servo lag), so a bounded step per segment is
enforced here instead; the robot's own speed is bounded by the QP's velocity limits and the robot interface's
slew limit. ``clamp`` (default) moves it onto that bound along the straight line / the slerp toward it;
``reject`` drops the whole target (the authors' behaviour); ``off`` accepts anything.

Why clamp by default: a rejected target is lost, and if the robot lags its stream by more than the bound (the
base at its acceleration limit, a hold that let the policy run ahead) every later target is rejected too and the
watchdog stops the robot for good; clamping bounds each step the same way (at 10 Hz, 0.5 m/s and 200 deg/s of
target motion) and keeps the stream alive. Both are counted (``target_step_clamped``, ``target_step_rejected``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from common.geometry import quat_angle, slerp

F64 = NDArray[np.float64]


def limit_pose_step(target: F64, current: F64, max_m: float, max_rad: float) -> tuple[F64, bool]:
    """``target`` (pose7) moved to within ``max_m`` / ``max_rad`` of ``current``; True if it had to move."""
    out = np.array(target, dtype=np.float64)
    d = out[:3] - current[:3]
    dist = math.sqrt(float(d @ d))
    changed = False
    if dist > max_m:
        out[:3] = current[:3] + d * (max_m / dist)
        changed = True
    ang = quat_angle(current[3:7], out[3:7])
    if ang > max_rad:
        out[3:7] = slerp(current[3:7], out[3:7], max_rad / ang)
        changed = True
    return out, changed


def exceeds(target: F64, current: F64, max_m: float, max_rad: float) -> bool:
    d = target[:3] - current[:3]
    return math.sqrt(float(d @ d)) > max_m or quat_angle(current[3:7], target[3:7]) > max_rad
