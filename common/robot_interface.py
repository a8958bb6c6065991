"""The robot interface shared by the sim and the RB-Y1 driver: what a closed loop needs from a robot (``Plant``),
and the one gate every incoming ``RobotCommand`` passes before it reaches a servo (``CommandGate``).

The gate, in order:

1. **Layout** (``check_command``): ``joint_names`` must hold every joint of ``COMMAND_JOINTS`` exactly once (any
   order; values are re-ordered). Anything else is refused (``CommandRejected``, counted
   ``command_rejected_layout``). NaN / inf never get here: the wire schema rejects them at decode time.
2. **Clamping** to the robot's limits: ``q`` to the joint ranges, ``dq`` to the joint velocity limits, the base
   velocity to its speed (norm of vx, vy: the direction is kept) and yaw-rate limits, gripper widths to their
   range. Counted per field: ``clamped_q``, ``clamped_dq``, ``clamped_base``, ``clamped_gripper``.
3. **Slew limit against the measured state** (``limit_slew``): a valid command can still ask for a jump (every joint
   at its upper limit, full speed backwards): a joint target farther than ``v_max dt + margin`` from the measured
   position is moved to that distance (``slew_q``), and a base velocity that differs from the previously applied
   one by more than the acceleration limit x dt, or from the measured one by more than that plus a margin, is
   limited (``slew_base``). So whatever a peer sends, the servos see references the robot can follow.
4. **Watchdog** (``CommandWatchdog``): no valid command for ``timeout`` -> the plant holds (joint targets kept,
   base ramped / set to zero) and counts ``watchdog_holds``; the next valid command ends the hold.

``mode="hold"`` commands keep their joint and gripper targets but get zero base velocity and feed-forward.
The gate is pure logic (no zenoh, no clock): the caller passes the measured state and the time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from common.errors import HommiError, options
from common.robot_model import (
    BASE_MAX_ANGULAR_ACC,
    BASE_MAX_ANGULAR_VELOCITY,
    BASE_MAX_LINEAR_ACC,
    BASE_MAX_LINEAR_VELOCITY,
    COMMAND_JOINTS,
    GRIPPER_WIDTH_MAX,
    velocity_limits,
)
from common.schemas import RobotCommand, RobotState

F64 = NDArray[np.float64]
_ORDER = {n: i for i, n in enumerate(COMMAND_JOINTS)}


class Plant(Protocol):
    """A robot (or a model of one) that a closed loop runs around: a ``RobotState`` at a time, and a
    ``RobotCommand`` applied over one period. Implemented by ``services.sim`` (``SimPlant``) and the WBC's
    kinematic test plant; the RB-Y1 driver offers the same through its keys."""

    def state(self, t_ns: int) -> RobotState: ...

    def apply(self, command: RobotCommand, dt_s: float) -> None: ...


class CommandRejected(HommiError):
    """A RobotCommand the robot interface refuses (unknown joint layout)."""


@dataclass(frozen=True)
class CommandLimits:
    """Limits a command is clamped to (arrays in COMMAND_JOINTS order)."""

    q_lo: F64
    q_hi: F64
    dq_max: F64 | float  # rad/s, per joint or one value
    lin_vel_max: float = BASE_MAX_LINEAR_VELOCITY
    ang_vel_max: float = BASE_MAX_ANGULAR_VELOCITY
    width_min: float = 0.0
    width_max: float = GRIPPER_WIDTH_MAX


@dataclass(frozen=True)
class SlewLimits:
    """How far a command may be from the measured state (``limit_slew``).

    ``v_max`` (rad/s, COMMAND_JOINTS order) x ``dt`` (the command period, s) plus ``joint_margin`` (rad) bounds
    ``|q_target - q_measured|``; the margin covers a tick of command latency and the servos' tracking lag.
    The base velocity may change by ``lin_acc dt`` / ``ang_acc dt`` from the previously applied command, and may
    be at most that plus ``base_margin`` (m/s, rad/s) from the measured base velocity.
    """

    v_max: F64
    dt: float
    joint_margin: float = 0.05
    lin_acc: float = BASE_MAX_LINEAR_ACC
    ang_acc: float = BASE_MAX_ANGULAR_ACC
    base_margin: tuple[float, float] = (0.25, 0.5)

    @staticmethod
    def for_robot(dt: float, **kw: float | tuple[float, float]) -> SlewLimits:
        """The RB-Y1M's velocity and acceleration limits (``common.robot_model``) at command period ``dt``."""
        if not dt > 0:
            raise ValueError(f"slew limit period must be > 0 s, got {dt}")
        return SlewLimits(v_max=velocity_limits(), dt=dt, **kw)  # type: ignore[arg-type]


@dataclass(frozen=True)
class CheckedCommand:
    """A command after the gate: values in COMMAND_JOINTS order, within limits."""

    seq: int
    stamp_ns: int
    q: F64  # (22,) rad
    dq: F64  # (22,) rad/s
    base_velocity: F64  # (3,) vx, vy [m/s], wz [rad/s] in the base frame
    gripper_widths: F64  # (2,) [left, right] m
    hold: bool
    clamped: tuple[str, ...]  # counter names of the clamped fields


@dataclass(frozen=True)
class Measured:
    """What the robot measures now: joint positions (COMMAND_JOINTS order, rad) and base velocity (base frame)."""

    q: F64
    base_velocity: F64


def permutation(joint_names: tuple[str, ...]) -> NDArray[np.int64]:
    """Index array mapping the command's joint order onto COMMAND_JOINTS; raises ``CommandRejected``."""
    if joint_names == COMMAND_JOINTS:
        return np.arange(len(COMMAND_JOINTS))
    unknown = sorted(set(joint_names) - set(COMMAND_JOINTS))
    missing = sorted(set(COMMAND_JOINTS) - set(joint_names))
    dupes = sorted({n for n in joint_names if joint_names.count(n) > 1})
    if unknown or missing or dupes:
        parts = []
        if unknown:
            parts.append(f"unknown joints {unknown}")
        if missing:
            parts.append(f"missing joints {missing}")
        if dupes:
            parts.append(f"duplicate joints {dupes}")
        raise CommandRejected(
            f"RobotCommand joint layout refused: {'; '.join(parts)}; expected {options(COMMAND_JOINTS)}"
        )
    perm = np.empty(len(COMMAND_JOINTS), dtype=np.int64)
    for i, n in enumerate(joint_names):
        perm[_ORDER[n]] = i
    return perm


def check_command(cmd: RobotCommand, lim: CommandLimits) -> CheckedCommand:
    """Validate the layout and clamp to the limits (pure function; the caller counts the result)."""
    perm = permutation(cmd.joint_names)
    q_in = np.asarray(cmd.q, dtype=np.float64)[perm]
    dq_in = np.asarray(cmd.dq, dtype=np.float64)[perm]
    clamped = []
    q = np.clip(q_in, lim.q_lo, lim.q_hi)
    if np.any(q != q_in):
        clamped.append("clamped_q")
    dq = np.clip(dq_in, -np.asarray(lim.dq_max), lim.dq_max)
    if np.any(dq != dq_in):
        clamped.append("clamped_dq")
    v = np.asarray(cmd.base_velocity, dtype=np.float64).copy()
    speed = float(np.hypot(v[0], v[1]))
    base_clamped = False
    if speed > lim.lin_vel_max:
        v[:2] *= lim.lin_vel_max / speed
        base_clamped = True
    if abs(v[2]) > lim.ang_vel_max:
        v[2] = np.sign(v[2]) * lim.ang_vel_max
        base_clamped = True
    if base_clamped:
        clamped.append("clamped_base")
    w_in = np.asarray(cmd.gripper_widths, dtype=np.float64)
    w = np.clip(w_in, lim.width_min, lim.width_max)
    if np.any(w != w_in):
        clamped.append("clamped_gripper")
    hold = cmd.mode == "hold"
    return CheckedCommand(
        seq=cmd.seq,
        stamp_ns=cmd.stamp_ns,
        q=q,
        dq=np.zeros_like(dq) if hold else dq,
        base_velocity=np.zeros(3) if hold else v,
        gripper_widths=w,
        hold=hold,
        clamped=tuple(clamped),
    )


def _limit_planar(v: F64, center: F64, radius: float) -> F64:
    """``v`` (2,) moved onto the disc of ``radius`` around ``center`` if outside it."""
    d = v - center
    n = math.hypot(float(d[0]), float(d[1]))
    return v if n <= radius else center + d * (radius / n)


def limit_base(v: F64, center: F64, lin: float, ang: float) -> F64:
    """``v`` (vx, vy, wz) within ``lin`` of ``center``'s translation (disc) and ``ang`` of its yaw rate."""
    out = v.copy()
    out[:2] = _limit_planar(v[:2], center[:2], lin)
    out[2] = min(max(float(v[2]), float(center[2]) - ang), float(center[2]) + ang)
    return out


def limit_slew(c: CheckedCommand, measured: Measured, prev_base: F64, lim: SlewLimits) -> CheckedCommand:
    """Move ``c``'s joint targets into ``v_max dt + joint_margin`` of the measured positions, and its base velocity
    within the acceleration limit of ``prev_base`` (the last applied command) and of the measured velocity
    (plus ``base_margin``); adds ``slew_q`` / ``slew_base`` to ``clamped`` when it changed something."""
    q_meas = np.asarray(measured.q, dtype=np.float64)
    window = lim.v_max * lim.dt + lim.joint_margin
    q = np.clip(c.q, q_meas - window, q_meas + window)
    clamped = list(c.clamped)
    if np.any(q != c.q):
        clamped.append("slew_q")
    lin, ang = lim.lin_acc * lim.dt, lim.ang_acc * lim.dt
    v = limit_base(c.base_velocity, np.asarray(prev_base, dtype=np.float64), lin, ang)
    v_meas = np.asarray(measured.base_velocity, dtype=np.float64)
    v = limit_base(v, v_meas, lin + lim.base_margin[0], ang + lim.base_margin[1])
    if np.any(np.abs(v - c.base_velocity) > 1e-12):
        clamped.append("slew_base")
    if len(clamped) == len(c.clamped):
        return c
    return replace(c, q=q, base_velocity=v, clamped=tuple(clamped))


class CommandWatchdog:
    """Trips when no valid command arrived for ``timeout_ns`` of robot time; ``feed`` re-arms it."""

    def __init__(self, timeout_ns: int, start_ns: int = 0) -> None:
        if timeout_ns <= 0:
            raise ValueError(f"watchdog timeout must be > 0 ns, got {timeout_ns}")
        self.timeout_ns = int(timeout_ns)
        self.last_ns = int(start_ns)
        self.active = False

    def feed(self, t_ns: int) -> None:
        self.last_ns = int(t_ns)
        self.active = False

    def poll(self, t_ns: int) -> bool:
        """True exactly once, at the first ``t_ns`` past the timeout (then ``active`` until the next feed)."""
        if not self.active and t_ns - self.last_ns > self.timeout_ns:
            self.active = True
            return True
        return False

    def shift(self, dt_ns: int) -> None:
        """Move the reference time with a clock re-anchoring (a jump of the clock is not silence)."""
        self.last_ns += int(dt_ns)


class CommandGate:
    """Layout check, clamping, slew limit and watchdog over one robot's command stream, with counters.

    ``accept(cmd, measured, now_ns)`` returns the command to apply or None (refused, counted);
    ``poll(now_ns)`` returns True when the watchdog just tripped. ``counters`` is the caller's dict (the sim's
    and the driver's health counters), so the same names appear for both.
    """

    def __init__(
        self,
        limits: CommandLimits,
        slew: SlewLimits | None,
        watchdog_ns: int,
        *,
        counters: dict[str, int] | None = None,
        start_ns: int = 0,
    ) -> None:
        self.limits = limits
        self.slew = slew
        self.watchdog = CommandWatchdog(watchdog_ns, start_ns)
        self.counters = counters if counters is not None else {}
        self.prev_base = np.zeros(3)
        self.last: CheckedCommand | None = None
        self.last_reject = ""

    def reset(self, start_ns: int) -> None:
        self.watchdog = CommandWatchdog(self.watchdog.timeout_ns, start_ns)
        self.prev_base = np.zeros(3)
        self.last = None
        self.last_reject = ""

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] = self.counters.get(name, 0) + n

    def accept(self, cmd: RobotCommand, measured: Measured | None, now_ns: int) -> CheckedCommand | None:
        try:
            c = check_command(cmd, self.limits)
        except CommandRejected as e:
            self.count("command_rejected_layout")
            self.last_reject = str(e)
            return None
        if self.slew is not None and measured is not None:
            c = limit_slew(c, measured, self.prev_base, self.slew)
        for name in c.clamped:
            self.count(name)
        self.count("commands_applied")
        self.prev_base = c.base_velocity.copy()
        self.watchdog.feed(now_ns)
        self.last = c
        return c

    def poll(self, now_ns: int) -> bool:
        if self.watchdog.poll(now_ns):
            self.count("watchdog_holds")
            self.prev_base = np.zeros(3)
            return True
        return False

    @property
    def holding(self) -> bool:
        return self.watchdog.active
