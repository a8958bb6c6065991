"""One checked command -> one rby1-sdk ``RobotCommandBuilder`` (body + head + mobility, applied together).

- Torso, right arm, left arm: ``JointPositionCommandBuilder`` with the targets in the SDK's order (torso_0..5,
  right_arm_0..6, left_arm_0..6; radians), ``minimum_time`` = factor x period so the target is reached at the end
  of the period, and the robot's velocity limits (rad/s) so its own trajectory generator never exceeds them.
- Neck: ``HeadCommandBuilder(JointPositionCommandBuilder)`` with head_0, head_1 (the head supports positions only).
- Base: ``MobilityCommandBuilder(SE2VelocityCommandBuilder)``: linear (vx, vy) m/s and angular wz rad/s in the
  base frame (the robot turns the body twist into mecanum wheel speeds), with the base acceleration limit.
- Every component carries a command header with ``control_hold_time``: without a new command the robot stops
  executing after that time (its own watchdog).
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from common.robot_model import velocity_limits
from services.drivers.rby1.sdk import JointLayout

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class StreamTiming:
    minimum_time_s: float
    hold_time_s: float
    base_acceleration: tuple[float, float]  # m/s^2, rad/s^2


def _header(rby: ModuleType, t: StreamTiming) -> Any:
    return rby.CommandHeaderBuilder().set_control_hold_time(t.hold_time_s)


def _joints(rby: ModuleType, q: F64, vmax: F64, t: StreamTiming) -> Any:
    return (
        rby.JointPositionCommandBuilder()
        .set_command_header(_header(rby, t))
        .set_minimum_time(t.minimum_time_s)
        .set_position(np.ascontiguousarray(q, dtype=np.float64))
        .set_velocity_limit(np.ascontiguousarray(vmax, dtype=np.float64))
    )


def build_command(rby: ModuleType, layout: JointLayout, q: F64, base_velocity: F64, timing: StreamTiming) -> Any:
    """The SDK builder for joint targets ``q`` (COMMAND_JOINTS order, rad) and a base-frame twist."""
    vmax = velocity_limits()
    body = (
        rby.BodyComponentBasedCommandBuilder()
        .set_torso_command(_joints(rby, q[layout.torso], vmax[layout.torso], timing))
        .set_right_arm_command(_joints(rby, q[layout.right_arm], vmax[layout.right_arm], timing))
        .set_left_arm_command(_joints(rby, q[layout.left_arm], vmax[layout.left_arm], timing))
    )
    head = rby.HeadCommandBuilder(_joints(rby, q[layout.head], vmax[layout.head], timing))
    lin_acc, ang_acc = timing.base_acceleration
    se2 = (
        rby.SE2VelocityCommandBuilder()
        .set_command_header(_header(rby, timing))
        .set_minimum_time(timing.minimum_time_s)
        .set_velocity(np.array([base_velocity[0], base_velocity[1]], dtype=np.float64), float(base_velocity[2]))
        .set_acceleration_limit(np.array([lin_acc, lin_acc], dtype=np.float64), float(ang_acc))
    )
    component = (
        rby.ComponentBasedCommandBuilder()
        .set_body_command(body)
        .set_head_command(head)
        .set_mobility_command(rby.MobilityCommandBuilder(se2))
    )
    return rby.RobotCommandBuilder().set_command(component)
