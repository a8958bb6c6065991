"""Reference bimanual hand-eye trajectories (bench and tests) and the 10 Hz target stream built from them.

Every trajectory is a function of time from the robot's start TCP poses (``Start``), so the same set works from
any initial pose. Motions are smooth (minimum-jerk ramps, sines) and within the robot's speed limits; some
need the base (far reaches, walking, turning) and some the torso (reaching low).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from common.geometry import mat_to_quat, quat_mul, quat_to_mat, rot_z
from common.schemas import WbcTarget

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class Start:
    """Start TCP poses (7-vectors, odometry) and the base pose (x, y, yaw) they are relative to."""

    ee_left: F64
    ee_right: F64
    base: F64 = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class Sample:
    ee_left: F64
    ee_right: F64
    look_at: F64
    gripper_widths: F64


TrajFn = Callable[[Start, float], Sample]


@dataclass(frozen=True)
class Trajectory:
    name: str
    duration_s: float
    fn: TrajFn
    uses: tuple[str, ...] = ("arms",)  # which parts the motion needs: arms, base, torso, neck


def min_jerk(s: float) -> float:
    """0 -> 1 minimum-jerk profile on s in [0, 1] (clipped)."""
    s = min(1.0, max(0.0, s))
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def ramp(t: float, t0: float, t1: float) -> float:
    return min_jerk((t - t0) / (t1 - t0))


def _rot_quat(axis: F64, angle: float) -> F64:
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2.0)], math.sin(angle / 2.0) * axis])


def translate(pose: F64, d: F64) -> F64:
    out = np.array(pose, dtype=np.float64)
    out[:3] += d
    return out


def rotate_local(pose: F64, axis: F64, angle: float) -> F64:
    """Rotate a pose about one of its own axes."""
    out = np.array(pose, dtype=np.float64)
    out[3:7] = quat_mul(out[3:7], _rot_quat(axis, angle))
    return out


def rotate_about_z(pose: F64, center: F64, yaw: float) -> F64:
    """Rotate a pose rigidly about the vertical axis through ``center``."""
    R = rot_z(yaw)
    out = np.array(pose, dtype=np.float64)
    out[:3] = center + R @ (out[:3] - center)
    out[3:7] = mat_to_quat(R @ quat_to_mat(out[3:7]))
    return out


def _gaze(left: F64, right: F64, ahead: float = 1.2, drop: float = 0.3) -> F64:
    """Look-at point: ahead of the hands' midpoint along their mean approach direction (the TCP's -z axis),
    slightly low."""
    mid = 0.5 * (left[:3] + right[:3])
    fwd = -(quat_to_mat(left[3:7])[:, 2] + quat_to_mat(right[3:7])[:, 2])
    fwd[2] = 0.0
    n = np.linalg.norm(fwd)
    fwd = fwd / n if n > 1e-6 else np.array([1.0, 0.0, 0.0])
    return mid + ahead * fwd - np.array([0.0, 0.0, drop])


def _both(start: Start, d: F64) -> Sample:
    left, right = translate(start.ee_left, d), translate(start.ee_right, d)
    return Sample(left, right, _gaze(left, right), np.array([0.08, 0.08]))


def _sym(start: Start, dl: F64, dr: F64, widths: tuple[float, float] = (0.08, 0.08)) -> Sample:
    left, right = translate(start.ee_left, dl), translate(start.ee_right, dr)
    return Sample(left, right, _gaze(left, right), np.array(widths))


def _mid(start: Start) -> F64:
    return 0.5 * (start.ee_left[:3] + start.ee_right[:3])


def _turn(start: Start, yaw: float, d: F64 | None = None) -> Sample:
    c = np.array([start.base[0], start.base[1], 0.0])
    left = rotate_about_z(start.ee_left, c, yaw)
    right = rotate_about_z(start.ee_right, c, yaw)
    if d is not None:
        left, right = translate(left, d), translate(right, d)
    return Sample(left, right, _gaze(left, right), np.array([0.08, 0.08]))


def _v(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> F64:
    return np.array([x, y, z])


def _lift_box(s: Start, t: float) -> Sample:
    z = 0.2 * (ramp(t, 0.5, 2.0) - ramp(t, 3.0, 4.5))
    return _sym(s, _v(z=z), _v(z=z), (0.02, 0.02))


def _push(s: Start, t: float) -> Sample:
    return _both(s, _v(x=0.15 * (ramp(t, 0.5, 2.0) - ramp(t, 2.5, 4.0))))


def _apart(s: Start, t: float) -> Sample:
    w = 0.12 * (ramp(t, 0.5, 2.0) - ramp(t, 2.5, 4.0))
    return _sym(s, _v(y=w), _v(y=-w))


def _together(s: Start, t: float) -> Sample:
    w = 0.12 * (ramp(t, 0.5, 2.0) - ramp(t, 2.5, 4.0))
    return _sym(s, _v(y=-w), _v(y=w), (0.0, 0.0))


def _circle(s: Start, t: float) -> Sample:
    a = 2.0 * math.pi * t / 2.0
    r = 0.08 * ramp(t, 0.0, 1.0)
    d = _v(x=r * (math.cos(a) - 1.0), z=r * math.sin(a))
    return _both(s, d)


def _figure8(s: Start, t: float) -> Sample:
    a = 2.0 * math.pi * t / 3.0
    g = ramp(t, 0.0, 1.0)
    dl = _v(y=0.08 * g * math.sin(a), z=0.06 * g * math.sin(2 * a))
    dr = _v(y=-0.08 * g * math.sin(a), z=0.06 * g * math.sin(2 * a))
    return _sym(s, dl, dr)


def _wrist_roll(s: Start, t: float) -> Sample:
    a = math.radians(40.0) * math.sin(2.0 * math.pi * t / 3.0) * ramp(t, 0.0, 0.8)
    left = rotate_local(s.ee_left, _v(z=1.0), a)
    right = rotate_local(s.ee_right, _v(z=1.0), -a)
    return Sample(left, right, _gaze(s.ee_left, s.ee_right), np.array([0.08, 0.08]))


def _wrist_pitch(s: Start, t: float) -> Sample:
    a = math.radians(30.0) * math.sin(2.0 * math.pi * t / 3.0) * ramp(t, 0.0, 0.8)
    left = rotate_local(s.ee_left, _v(y=1.0), a)
    right = rotate_local(s.ee_right, _v(y=1.0), a)
    return Sample(left, right, _gaze(s.ee_left, s.ee_right), np.array([0.05, 0.05]))


def _rotate_box(s: Start, t: float) -> Sample:
    yaw = math.radians(20.0) * math.sin(2.0 * math.pi * t / 4.0) * ramp(t, 0.0, 1.0)
    c = _mid(s)
    left, right = rotate_about_z(s.ee_left, c, yaw), rotate_about_z(s.ee_right, c, yaw)
    return Sample(left, right, _gaze(left, right), np.array([0.02, 0.02]))


def _reach_far(s: Start, t: float) -> Sample:
    return _both(s, _v(x=0.6 * ramp(t, 0.5, 3.0)))


def _walk_forward(s: Start, t: float) -> Sample:
    return _both(s, _v(x=1.0 * ramp(t, 0.5, 5.0)))


def _walk_back(s: Start, t: float) -> Sample:
    return _both(s, _v(x=-0.5 * ramp(t, 0.5, 3.5)))


def _strafe(s: Start, t: float) -> Sample:
    return _both(s, _v(y=0.6 * ramp(t, 0.5, 3.5)))


def _turn90(s: Start, t: float) -> Sample:
    return _turn(s, math.radians(90.0) * ramp(t, 0.5, 4.0))


def _walk_turn(s: Start, t: float) -> Sample:
    return _turn(s, math.radians(60.0) * ramp(t, 0.5, 4.5), _v(x=0.6 * ramp(t, 0.5, 4.5), y=0.3 * ramp(t, 1.0, 4.5)))


def _bend_low(s: Start, t: float) -> Sample:
    return _both(s, _v(z=-0.3 * (ramp(t, 0.5, 2.5) - ramp(t, 3.5, 5.0))))


def _pick_low(s: Start, t: float) -> Sample:
    g = ramp(t, 0.5, 3.0) - ramp(t, 3.5, 5.5)
    return _sym(s, _v(x=0.25 * g, z=-0.4 * g), _v(x=0.25 * g, z=-0.4 * g), (0.02, 0.02))


def _reach_high(s: Start, t: float) -> Sample:
    return _both(s, _v(x=0.1 * ramp(t, 0.5, 2.5), z=0.3 * (ramp(t, 0.5, 2.5) - ramp(t, 3.0, 4.5))))


def _sweep(s: Start, t: float) -> Sample:
    y = 0.2 * math.sin(2.0 * math.pi * t / 3.0) * ramp(t, 0.0, 1.0)
    return _both(s, _v(x=0.15 * ramp(t, 0.0, 1.0), y=y))


def _place_aside(s: Start, t: float) -> Sample:
    return _turn(s, math.radians(60.0) * ramp(t, 0.5, 3.5), _v(z=-0.25 * ramp(t, 2.0, 4.5)))


def _asymmetric(s: Start, t: float) -> Sample:
    g = math.sin(2.0 * math.pi * t / 3.0) * ramp(t, 0.0, 1.0)
    return _sym(s, _v(z=0.15 * g), _v(z=-0.15 * g))


def _one_arm(s: Start, t: float) -> Sample:
    g = ramp(t, 0.5, 2.0) - ramp(t, 3.0, 4.5)
    return _sym(s, _v(x=0.2 * g, y=0.15 * g, z=0.1 * g), _v(), (0.0, 0.08))


def _shake(s: Start, t: float) -> Sample:
    return _both(s, _v(z=0.03 * math.sin(2.0 * math.pi * 2.0 * t) * ramp(t, 0.0, 0.5)))


def _gaze_sweep(s: Start, t: float) -> Sample:
    out = _both(s, _v())
    look = _mid(s) + np.array([1.5, 1.2 * math.sin(2.0 * math.pi * t / 4.0), -0.4 + 0.3 * math.cos(math.pi * t / 2.0)])
    return Sample(out.ee_left, out.ee_right, look, out.gripper_widths)


REFERENCE_TRAJECTORIES: tuple[Trajectory, ...] = (
    Trajectory("lift_box", 5.0, _lift_box),
    Trajectory("push_forward", 4.5, _push),
    Trajectory("hands_apart", 4.5, _apart),
    Trajectory("hands_together", 4.5, _together),
    Trajectory("circle_xz", 5.0, _circle),
    Trajectory("figure8", 6.0, _figure8),
    Trajectory("wrist_roll", 4.0, _wrist_roll),
    Trajectory("wrist_pitch", 4.0, _wrist_pitch),
    Trajectory("rotate_box", 5.0, _rotate_box),
    Trajectory("reach_far_forward", 4.0, _reach_far, ("arms", "base")),
    Trajectory("walk_forward_1m", 5.5, _walk_forward, ("arms", "base")),
    Trajectory("walk_back", 4.0, _walk_back, ("arms", "base")),
    Trajectory("strafe_left", 4.0, _strafe, ("arms", "base")),
    Trajectory("turn_in_place_90", 4.5, _turn90, ("arms", "base")),
    Trajectory("walk_and_turn", 5.0, _walk_turn, ("arms", "base")),
    Trajectory("bend_low", 5.5, _bend_low, ("arms", "torso")),
    Trajectory("pick_low", 6.0, _pick_low, ("arms", "torso", "base")),
    Trajectory("reach_high", 5.0, _reach_high, ("arms", "torso")),
    Trajectory("table_sweep", 6.0, _sweep),
    Trajectory("place_aside", 5.0, _place_aside, ("arms", "base", "torso")),
    Trajectory("asymmetric", 6.0, _asymmetric),
    Trajectory("one_arm_reach", 5.0, _one_arm),
    Trajectory("shake", 3.0, _shake),
    Trajectory("gaze_sweep", 8.0, _gaze_sweep, ("neck",)),
)


def targets_for(
    traj: Trajectory,
    start: Start,
    *,
    rate_hz: float = 10.0,
    duration_s: float = 0.1,
    t0_ns: int = 0,
    first_seq: int = 1,
) -> list[WbcTarget]:
    """The 10 Hz target stream of a trajectory: target k is due at ``t0 + k / rate`` and reaches the pose of
    time ``(k + 1) / rate`` over ``duration_s`` (the bridge's latency-matched stream)."""
    out = []
    n = round(traj.duration_s * rate_hz)
    for k in range(n):
        t = (k + 1) / rate_hz
        s = traj.fn(start, t)
        out.append(
            WbcTarget(
                seq=first_seq + k,
                start_ns=t0_ns + round(k * 1e9 / rate_hz),
                duration_ns=round(duration_s * 1e9),
                ee_left=s.ee_left,
                ee_right=s.ee_right,
                look_at=s.look_at,
                gripper_widths=np.clip(s.gripper_widths, 0.0, 0.1),
            )
        )
    return out
