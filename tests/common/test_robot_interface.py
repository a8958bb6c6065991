"""The robot interface's gate (``common.robot_interface``): layout, clamping, slew limit, watchdog (pure logic)."""

from __future__ import annotations

import numpy as np
import pytest

from common.robot_interface import (
    CommandGate,
    CommandLimits,
    CommandRejected,
    CommandWatchdog,
    Measured,
    SlewLimits,
    check_command,
    limit_slew,
)
from common.robot_model import BASE_MAX_LINEAR_ACC, COMMAND_JOINTS, velocity_limits
from common.schemas import RobotCommand

N = len(COMMAND_JOINTS)
DT = 0.01
LIMITS = CommandLimits(q_lo=np.full(N, -1.0), q_hi=np.full(N, 1.0), dq_max=velocity_limits())
SLEW = SlewLimits.for_robot(DT)


def cmd(q: float | np.ndarray = 0.0, v: tuple[float, float, float] = (0.0, 0.0, 0.0), **kw: object) -> RobotCommand:
    names: tuple[str, ...] = kw.pop("names", COMMAND_JOINTS)  # type: ignore[assignment]
    n = len(names)
    return RobotCommand(
        seq=0,
        stamp_ns=0,
        joint_names=names,
        q=np.broadcast_to(np.asarray(q, dtype=float), (n,)).copy(),
        dq=np.zeros(n),
        base_velocity=np.array(v, dtype=float),
        gripper_widths=np.array([0.05, 0.05]),
        **kw,  # type: ignore[arg-type]
    )


def at_rest() -> Measured:
    return Measured(q=np.zeros(N), base_velocity=np.zeros(3))


def test_layout_is_refused_with_the_reason() -> None:
    with pytest.raises(CommandRejected, match="missing joints"):
        check_command(cmd(names=COMMAND_JOINTS[:-1]), LIMITS)


def test_joint_target_beyond_vmax_dt_plus_margin_is_limited_and_counted() -> None:
    c = limit_slew(check_command(cmd(q=1.0), LIMITS), at_rest(), np.zeros(3), SLEW)
    window = velocity_limits() * DT + SLEW.joint_margin
    np.testing.assert_allclose(c.q, window)
    assert "slew_q" in c.clamped and "clamped_q" not in c.clamped


def test_joint_target_within_the_window_passes_unchanged() -> None:
    q = 0.5 * (velocity_limits() * DT + SLEW.joint_margin)
    c = limit_slew(check_command(cmd(q=q), LIMITS), at_rest(), np.zeros(3), SLEW)
    np.testing.assert_array_equal(c.q, q)
    assert c.clamped == ()


def test_window_is_around_the_measured_position_not_zero() -> None:
    meas = Measured(q=np.full(N, 0.5), base_velocity=np.zeros(3))
    c = limit_slew(check_command(cmd(q=-1.0), LIMITS), meas, np.zeros(3), SLEW)
    np.testing.assert_allclose(c.q, 0.5 - (velocity_limits() * DT + SLEW.joint_margin))


def test_base_step_beyond_the_acceleration_limit_is_limited_along_its_direction() -> None:
    c = limit_slew(check_command(cmd(v=(0.6, 0.8, 0.0)), LIMITS), at_rest(), np.zeros(3), SLEW)
    np.testing.assert_allclose(c.base_velocity[:2], np.array([0.6, 0.8]) * BASE_MAX_LINEAR_ACC * DT)
    assert "slew_base" in c.clamped


def test_base_is_limited_against_the_measured_velocity_too() -> None:
    """The previous command was fast but the robot did not follow (blocked wheel): the command may not run away
    from the measured velocity by more than a step plus the margin."""
    prev = np.array([0.9, 0.0, 0.0])
    c = limit_slew(check_command(cmd(v=(0.9, 0.0, 0.0)), LIMITS), at_rest(), prev, SLEW)
    assert c.base_velocity[0] == pytest.approx(BASE_MAX_LINEAR_ACC * DT + SLEW.base_margin[0])


def test_hold_command_has_no_base_velocity_or_feed_forward() -> None:
    c = check_command(cmd(v=(0.5, 0.0, 0.3), mode="hold"), LIMITS)
    assert c.hold and not c.base_velocity.any() and not c.dq.any()


def test_watchdog_trips_once_and_feed_rearms() -> None:
    w = CommandWatchdog(100, start_ns=0)
    assert not w.poll(100)
    assert w.poll(101) and w.active
    assert not w.poll(500)  # tripped once
    w.feed(600)
    assert not w.active and not w.poll(700) and w.poll(701)


def test_gate_counts_everything_and_the_watchdog() -> None:
    counters: dict[str, int] = {}
    gate = CommandGate(LIMITS, SLEW, watchdog_ns=200, counters=counters)
    assert gate.accept(cmd(q=5.0, v=(50.0, 0.0, 0.0)), at_rest(), 0) is not None
    assert gate.accept(cmd(names=COMMAND_JOINTS[:-1]), at_rest(), 10) is None
    assert counters == {
        "clamped_q": 1,
        "clamped_base": 1,
        "slew_q": 1,
        "slew_base": 1,
        "commands_applied": 1,
        "command_rejected_layout": 1,
    }
    assert "missing joints" in gate.last_reject
    assert not gate.poll(200) and gate.poll(201) and gate.holding and counters["watchdog_holds"] == 1
    gate.accept(cmd(), at_rest(), 300)
    assert not gate.holding
