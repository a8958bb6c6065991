"""A hand-eye plan: timed keyframes of a virtual base pose, both TCP poses in that base's frame, a gaze point and
gripper widths, sampled as the 23-D wire actions (``common.action_layout``, odometry frame) at any robot time.

Between keyframes every quantity follows a minimum-jerk profile (zero velocity and acceleration at both ends):
the base pose (x, y, yaw) and each hand pose in the base frame separately, so a carried object turns with the
base on an arc instead of cutting the corner. Segment durations come from the distances and the speed limits
(``Limits``): the minimum-jerk peak speed is 1.875 x the mean, so a segment lasts at least 1.875 d / v_max, and
its peak acceleration 5.77 d / T^2, so a base move lasts at least sqrt(5.77 d / a_max). The
hands' speed in the odometry frame (base motion, turn x lever arm and arm motion together) is bounded as well
(``Limits.hand_world_mps``): the WBC clamps each 10 Hz target to 5 cm from the current hand command
(``services.wbc.target_step``), so a plan faster than 0.5 m/s at a hand is not tracked, and each hand is clamped
separately: the hands fall behind on different chords and pull apart a carried object.

This is the motion that a body and two hands make; who realises it (the WBC on the robot, free-floating grippers
and a head camera for a simulated human) is not this module's business. Nothing here reads a clock.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from common import action_layout as al
from common.geometry import make_T, mat_to_quat, point_ahead, pose7_to_T, quat_angle, quat_to_mat, rot_z, slerp
from common.robot_model import HEAD_FORWARD_AXIS
from tasks.pose2 import Pose2
from tasks.scene_state import ROBOT_BASE, ROBOT_HEAD, ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, SceneState

F64 = NDArray[np.float64]
#: Peak / mean speed of a minimum-jerk segment.
MIN_JERK_PEAK = 1.875
#: Peak acceleration of a minimum-jerk segment of length d and duration T, in units of d / T^2 (10 / sqrt(3)).
MIN_JERK_PEAK_ACC = 10.0 / np.sqrt(3.0)


def min_jerk(s: F64) -> F64:
    """The minimum-jerk profile 10 s^3 - 15 s^4 + 6 s^5 on [0, 1] (clipped outside)."""
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


@dataclass(frozen=True)
class Limits:
    """Speed limits the plan respects (peak of each minimum-jerk segment)."""

    hand_mps: float = 0.25  #: TCP speed relative to the base (m/s)
    hand_radps: float = 1.0  #: TCP rotation speed relative to the base (rad/s)
    #: TCP speed in the odometry frame (m/s): below the WBC's incremental target bound (5 cm per 100 ms target)
    hand_world_mps: float = 0.4
    base_mps: float = 0.4  #: base translation (m/s)
    base_radps: float = 0.6  #: base rotation (rad/s)
    #: base acceleration (m/s^2, rad/s^2): half the RB-Y1M base's (common.robot_model: 1 m/s^2, 2 rad/s^2), so
    #: the WBC's base keeps up with the virtual base (a short minimum-jerk move at full speed accelerates at
    #: 1.64 v^2 / d: 1.5 m/s^2 for 17 cm at 0.4 m/s, and a base that cannot follow leaves the arms to reach)
    base_mps2: float = 0.5
    base_radps2: float = 1.0
    gaze_mps: float = 1.5  #: gaze point (m/s)
    width_mps: float = 0.1  #: gripper opening (m/s)
    min_segment_s: float = 0.4


@dataclass(frozen=True)
class Keyframe:
    """The state at the end of a segment. ``left``/``right`` are TCP poses (4x4) in the ``base`` frame."""

    t_s: float
    base: Pose2
    left: F64
    right: F64
    look_at: F64  # (3,) odometry frame
    widths: F64  # (2,) [left, right] metres
    phase: str = ""


@dataclass
class HandEyePlan:
    """Keyframes from ``t0_ns`` on; before the first and after the last the plan holds."""

    t0_ns: int
    keyframes: list[Keyframe] = field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return self.keyframes[-1].t_s if self.keyframes else 0.0

    def phase_at(self, t_ns: int) -> str:
        """The phase of the segment that ``t_ns`` falls in (the first keyframe's before it)."""
        t = (t_ns - self.t0_ns) / 1e9
        for k in self.keyframes:
            if t <= k.t_s:
                return k.phase
        return self.keyframes[-1].phase if self.keyframes else ""

    def sample(self, t_ns: NDArray[np.int64]) -> F64:
        """Actions (N, 23) at robot times ``t_ns`` (N,)."""
        if not self.keyframes:
            raise ValueError("an empty plan has no actions")
        t = (np.asarray(t_ns, dtype=np.int64) - self.t0_ns) / 1e9
        out = np.empty((t.shape[0], al.ACTION_DIM))
        for i, ti in enumerate(t):
            out[i] = self._at(float(ti))
        return out

    def base_at(self, t: float) -> Pose2:
        """The virtual base at ``t`` s from the plan's start."""
        ks = self.keyframes
        for a, b in itertools.pairwise(ks):
            if a.t_s <= t <= b.t_s:
                return a.base.interp(b.base, float(min_jerk(np.array((t - a.t_s) / max(b.t_s - a.t_s, 1e-9)))))
        return ks[0].base if t < ks[0].t_s else ks[-1].base

    def _at(self, t: float) -> F64:
        ks = self.keyframes
        if t <= ks[0].t_s:
            return _row(ks[0], ks[0], 0.0)
        for a, b in itertools.pairwise(ks):
            if t <= b.t_s:
                s = float(min_jerk(np.array((t - a.t_s) / max(b.t_s - a.t_s, 1e-9))))
                return _row(a, b, s)
        return _row(ks[-1], ks[-1], 0.0)


def _lerp(a: F64, b: F64, s: float) -> F64:
    return (1.0 - s) * a + s * b


def _interp_T(a: F64, b: F64, s: float) -> F64:
    q = slerp(mat_to_quat(a[:3, :3]), mat_to_quat(b[:3, :3]), s)
    return make_T(quat_to_mat(q), _lerp(a[:3, 3], b[:3, 3], s))


def _row(a: Keyframe, b: Keyframe, s: float) -> F64:
    base = a.base.interp(b.base, s).T()
    T_left = base @ _interp_T(a.left, b.left, s)
    T_right = base @ _interp_T(a.right, b.right, s)
    return al.pack(T_left, T_right, _lerp(a.look_at, b.look_at, s), _lerp(a.widths, b.widths, s))


def segment_duration(
    a: Keyframe, b_base: Pose2, b_left: F64, b_right: F64, look: F64, widths: F64, lim: Limits
) -> float:
    """The shortest minimum-jerk duration from ``a`` to the given end state within ``lim``."""
    d_base = float(np.hypot(b_base.x - a.base.x, b_base.y - a.base.y))
    d_yaw = abs(float(np.angle(np.exp(1j * (b_base.yaw - a.base.yaw)))))
    d_hand = max(
        float(np.linalg.norm(b_left[:3, 3] - a.left[:3, 3])), float(np.linalg.norm(b_right[:3, 3] - a.right[:3, 3]))
    )
    d_rot = max(
        quat_angle(mat_to_quat(a.left[:3, :3]), mat_to_quat(b_left[:3, :3])),
        quat_angle(mat_to_quat(a.right[:3, :3]), mat_to_quat(b_right[:3, :3])),
    )
    d_world = _world_hand_path_rate(a, b_base, b_left, b_right)
    d_look = float(np.linalg.norm(look - a.look_at))
    d_width = float(np.max(np.abs(widths - a.widths)))
    need = max(
        d_base / lim.base_mps,
        d_yaw / lim.base_radps,
        d_hand / lim.hand_mps,
        d_rot / lim.hand_radps,
        d_world / lim.hand_world_mps,
        d_look / lim.gaze_mps,
        d_width / lim.width_mps,
    )
    need_acc = max(d_base / lim.base_mps2, d_yaw / lim.base_radps2)
    return max(lim.min_segment_s, MIN_JERK_PEAK * need, float(np.sqrt(MIN_JERK_PEAK_ACC * need_acc)))


#: Samples of a segment's path for the hands' odometry-frame speed.
_PATH_SAMPLES = 24


def _world_hand_path_rate(a: Keyframe, b_base: Pose2, b_left: F64, b_right: F64) -> float:
    """max |dp/ds| (m per unit path parameter) of either TCP in the odometry frame along the segment from ``a``
    (base on its straight line and shortest turn, hands interpolated in the base frame, as ``_row`` samples it):
    with a minimum-jerk s(t) over T the hand's peak speed is at most this x 1.875 / T."""
    s = np.linspace(0.0, 1.0, _PATH_SAMPLES + 1)
    rate = 0.0
    for T_a, T_b in ((a.left, b_left), (a.right, b_right)):
        pts = np.array([(a.base.interp(b_base, float(si)).T() @ _interp_T(T_a, T_b, float(si)))[:3, 3] for si in s])
        rate = max(rate, float(np.max(np.linalg.norm(np.diff(pts, axis=0), axis=1))) * _PATH_SAMPLES)
    return rate


def start_keyframe(initial: SceneState, open_width: float) -> Keyframe:
    """An expert plan's first keyframe (t = 0, phase ``start``), from the scene as it was at the episode's start:
    the robot's base, both TCPs in that base's frame (the nominal posture: ``tasks.hands.Hands(k.left,
    k.right)``), the gaze point straight ahead of the head and both grippers at ``open_width``."""
    base0 = Pose2.from_pose7(initial.pose(ROBOT_BASE))
    T_inv = base0.inv_T()
    return Keyframe(
        0.0,
        base0,
        T_inv @ pose7_to_T(initial.pose(ROBOT_TCP_LEFT)),
        T_inv @ pose7_to_T(initial.pose(ROBOT_TCP_RIGHT)),
        point_ahead(initial.pose(ROBOT_HEAD), HEAD_FORWARD_AXIS),
        np.full(2, float(open_width)),
        "start",
    )


class PlanBuilder:
    """Appends segments: each call names what changes; everything else holds."""

    def __init__(self, t0_ns: int, start: Keyframe, limits: Limits | None = None) -> None:
        self.limits = limits or Limits()
        self.plan = HandEyePlan(t0_ns, [start])

    @property
    def last(self) -> Keyframe:
        return self.plan.keyframes[-1]

    def move(
        self,
        phase: str,
        *,
        base: Pose2 | None = None,
        left: F64 | None = None,
        right: F64 | None = None,
        look_at: F64 | None = None,
        widths: F64 | tuple[float, float] | None = None,
        world_left: F64 | None = None,
        world_right: F64 | None = None,
        min_s: float = 0.0,
        limits: Limits | None = None,
    ) -> PlanBuilder:
        """One segment. Hand poses are in the (new) base frame, or in odometry via ``world_left/right``."""
        a = self.last
        b_base = base if base is not None else a.base
        T_inv = b_base.inv_T()
        b_left = T_inv @ world_left if world_left is not None else (left if left is not None else a.left)
        b_right = T_inv @ world_right if world_right is not None else (right if right is not None else a.right)
        look = np.asarray(look_at, dtype=np.float64) if look_at is not None else a.look_at
        w = np.asarray(widths, dtype=np.float64) if widths is not None else a.widths
        dur = max(min_s, segment_duration(a, b_base, b_left, b_right, look, w, limits or self.limits))
        self.plan.keyframes.append(Keyframe(a.t_s + dur, b_base, b_left, b_right, look, w, phase))
        return self

    def hold(self, phase: str, seconds: float) -> PlanBuilder:
        a = self.last
        self.plan.keyframes.append(Keyframe(a.t_s + seconds, a.base, a.left, a.right, a.look_at, a.widths, phase))
        return self

    def build(self) -> HandEyePlan:
        return self.plan


def grasp_rotation(lateral: F64, approach_pitch_rad: float, forward: F64) -> F64:
    """A TCP rotation whose fingers close along ``lateral`` (horizontal unit vector: the TCP's x axis) and whose
    approach (the TCP's -z) points down, tilted by ``approach_pitch_rad`` toward ``forward`` (horizontal)."""
    x = np.asarray(lateral, dtype=np.float64)
    x = x - x[2] * np.array([0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    f = np.asarray(forward, dtype=np.float64)
    f = f - np.dot(f, x) * x
    f[2] = 0.0
    f /= np.linalg.norm(f)
    approach = np.sin(approach_pitch_rad) * f - np.cos(approach_pitch_rad) * np.array([0.0, 0.0, 1.0])
    z = -approach
    y = np.cross(z, x)
    return np.stack([x, y / np.linalg.norm(y), z], axis=1)


def yaw_rotation(yaw: float) -> F64:
    return rot_z(yaw)
