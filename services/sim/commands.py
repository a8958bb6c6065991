"""RobotCommand validation, exactly what the driver will accept: layout check, then clamping to limits.

- ``joint_names`` must hold every joint of ``common.robot_model.COMMAND_JOINTS`` exactly once (any order; values
  are re-ordered to COMMAND_JOINTS). Anything else is rejected (``CommandRejected``) and counted.
- ``q`` is clamped to the joint limits, ``dq`` to +-``max_velocity``, the base velocity to ``max_lin_vel`` (norm
  of vx, vy: the direction is kept) and ``max_ang_vel``, gripper widths to ``[width_min, width_max]``. Every
  clamped field is counted (``clamped_q``, ``clamped_dq``, ``clamped_base``, ``clamped_gripper``).
- NaN / inf never get here: the wire schema rejects them at decode time (counted as malformed by the inbox).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from common.errors import HommiError, options
from common.robot_model import COMMAND_JOINTS
from common.schemas import RobotCommand

_ORDER = {n: i for i, n in enumerate(COMMAND_JOINTS)}


class CommandRejected(HommiError):
    """A RobotCommand the robot interface refuses (unknown joint layout)."""


@dataclass(frozen=True)
class CommandLimits:
    """Limits a command is clamped to (arrays in COMMAND_JOINTS order)."""

    q_lo: np.ndarray
    q_hi: np.ndarray
    dq_max: float
    lin_vel_max: float
    ang_vel_max: float
    width_min: float
    width_max: float


@dataclass(frozen=True)
class CheckedCommand:
    """A command after validation: values in COMMAND_JOINTS order, within limits."""

    seq: int
    stamp_ns: int
    q: np.ndarray  # (22,) rad
    dq: np.ndarray  # (22,) rad/s
    base_velocity: np.ndarray  # (3,) vx, vy [m/s], wz [rad/s] in the base frame
    gripper_widths: np.ndarray  # (2,) [left, right] m
    hold: bool
    clamped: tuple[str, ...]  # counter names of the clamped fields


def permutation(joint_names: tuple[str, ...]) -> np.ndarray:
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
    """Validate and clamp one command (pure function; the caller counts the result)."""
    perm = permutation(cmd.joint_names)
    q_in = np.asarray(cmd.q, dtype=np.float64)[perm]
    dq_in = np.asarray(cmd.dq, dtype=np.float64)[perm]
    clamped = []
    q = np.clip(q_in, lim.q_lo, lim.q_hi)
    if np.any(q != q_in):
        clamped.append("clamped_q")
    dq = np.clip(dq_in, -lim.dq_max, lim.dq_max)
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
    return CheckedCommand(
        seq=cmd.seq,
        stamp_ns=cmd.stamp_ns,
        q=q,
        dq=dq,
        base_velocity=v,
        gripper_widths=w,
        hold=cmd.mode == "hold",
        clamped=tuple(clamped),
    )
