"""The RB-Y1 driver against a fake of rby1-sdk (``fake_rby1_sdk``): bring-up order, the ramp, state and command
mapping (units, joint order, base frame), every fault path, the watchdog, the slew limit, reset and stop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.robot_interface import SlewLimits
from common.robot_model import COMMAND_JOINTS, nominal_pose, velocity_limits
from common.schemas import RobotCommand
from services.drivers.rby1.driver import BringUpError, Rby1Driver
from tests.drivers import fake_rby1_sdk as fake
from tests.drivers.conftest import DriverFactory, ManualClock, running, step

N = len(COMMAND_JOINTS)
SDK = fake.JOINT_NAMES


def command(q: np.ndarray, v: tuple[float, float, float] = (0.0, 0.0, 0.0), seq: int = 1, **kw: object) -> RobotCommand:
    return RobotCommand(
        seq=seq,
        stamp_ns=0,
        joint_names=COMMAND_JOINTS,
        q=q,
        dq=np.zeros(N),
        base_velocity=np.array(v, dtype=float),
        gripper_widths=np.array(kw.pop("widths", (0.05, 0.05)), dtype=float),  # type: ignore[arg-type]
        **kw,  # type: ignore[arg-type]
    )


def last_sent(robot: fake.FakeRobot) -> fake.RobotCommandBuilder:
    return robot.streams[-1].sent[-1]


def sent_q(b: fake.RobotCommandBuilder) -> np.ndarray:
    """The joint targets of one SDK command, back in COMMAND_JOINTS order (via the SDK's own index lists)."""
    sdk = np.zeros(fake.DOF)
    body = b.command.body
    sdk[fake.Model_M.torso_idx] = body.torso.position
    sdk[fake.Model_M.right_arm_idx] = body.right_arm.position
    sdk[fake.Model_M.left_arm_idx] = body.left_arm.position
    sdk[fake.Model_M.head_idx] = b.command.head.joints.position
    return np.array([sdk[SDK.index(j)] for j in COMMAND_JOINTS])


# ------------------------------------------------------------------------------------------------ bring-up
def test_bring_up_order(make_driver: DriverFactory) -> None:
    d = make_driver()
    d.bring_up()
    calls = [n for n, _ in fake.ROBOTS[-1].calls]
    assert calls == [
        "connect",
        "power_on",
        "servo_on",
        "enable_control_manager",
        "wait_for_control_ready",
        "set_time_scale",
        "set_tool_flange_output_voltage",
        "set_tool_flange_output_voltage",
        "start_state_update",
        "create_command_stream",
    ]
    assert fake.ROBOTS[-1].state_rate == 100.0 and d.phase == "ramping"


def test_bring_up_resets_a_control_manager_fault_only_when_configured(make_driver: DriverFactory) -> None:
    d = make_driver()
    orig = fake.create_robot

    def faulted(address: str, model: str) -> fake.FakeRobot:
        r = orig(address, model)
        r.cm = fake.ControlManagerState(fake.ControlManagerState.State.MajorFault)
        return r

    fake.create_robot = faulted  # type: ignore[assignment]
    try:
        with pytest.raises(BringUpError, match=r"MajorFault.*reset_fault_on_start"):
            d.bring_up()
        d = make_driver(reset_fault_on_start=True)
        d.bring_up()
    finally:
        fake.create_robot = orig  # type: ignore[assignment]
    calls = [n for n, _ in fake.ROBOTS[-1].calls]
    assert calls.index("reset_fault_control_manager") < calls.index("enable_control_manager")


def test_bring_up_failure_names_the_step(make_driver: DriverFactory) -> None:
    d = make_driver()
    orig = fake.create_robot

    def unreachable(address: str, model: str) -> fake.FakeRobot:
        r = orig(address, model)
        r.connect_ok = False
        return r

    fake.create_robot = unreachable  # type: ignore[assignment]
    try:
        with pytest.raises(BringUpError, match=r"connect to 192\.168\.30\.1:50051"):
            d.bring_up()
    finally:
        fake.create_robot = orig  # type: ignore[assignment]


# ------------------------------------------------------------------------------------------------ ramp
def test_ramp_moves_to_the_nominal_pose_in_small_steps_before_accepting_commands(
    make_driver: DriverFactory, clock: ManualClock
) -> None:
    d = make_driver(preset="delivery")
    d.bring_up()
    robot = fake.ROBOTS[-1]
    target = nominal_pose("delivery")
    prev = np.zeros(N)
    steps = 0
    while d.phase == "ramping" and steps < 1000:
        d.on_command(command(np.zeros(N)))  # ignored while ramping
        step(d, clock)
        q = sent_q(last_sent(robot))
        assert np.abs(q - prev).max() <= math.radians(d.cfg.ramp.max_step_deg) + 1e-12
        assert d.mode == ("hold" if d.phase == "ramping" else "ok")
        prev = q
        steps += 1
    assert d.phase == "running" and d.mode == "ok"
    np.testing.assert_allclose(prev, target)
    expected = math.ceil(np.abs(target).max() / math.radians(d.cfg.ramp.max_step_deg))
    assert expected <= steps <= expected + 2
    assert d.counters["commands_dropped_not_running"] == steps


def test_ramp_that_does_not_converge_is_a_fault(make_driver: DriverFactory, clock: ManualClock) -> None:
    d = make_driver(ramp={"timeout_s": 0.5})
    d.bring_up()
    fake.ROBOTS[-1].follow = False  # the joints do not move (brakes on, blocked arm)
    step(d, clock, 100)
    assert d.phase == "fault" and "did not converge" in d.fault_reason


# ------------------------------------------------------------------------------------------------ state
def test_state_maps_joint_names_through_the_robot_model(make_driver: DriverFactory, clock: ManualClock) -> None:
    d = make_driver()
    robot = running(d, clock)
    robot.follow = False
    robot.position = np.arange(fake.DOF) * 0.01  # SDK index i holds 0.01 i
    robot.velocity = -np.arange(fake.DOF) * 0.1
    step(d, clock)
    s = d.state_message(d.latest, 7)  # type: ignore[arg-type]
    assert s.joint_names == COMMAND_JOINTS and s.seq == 7
    np.testing.assert_allclose(s.q, [SDK.index(j) * 0.01 for j in COMMAND_JOINTS])
    np.testing.assert_allclose(s.dq, [-SDK.index(j) * 0.1 for j in COMMAND_JOINTS])
    assert s.q[COMMAND_JOINTS.index("left_arm_0")] == pytest.approx(0.17)  # SDK: right arm before left
    left, _, head = d.kin.poses(np.zeros(3), np.asarray(s.q))
    np.testing.assert_allclose(s.ee_left, left)
    np.testing.assert_allclose(s.head_pose, head)


def test_base_pose_and_velocity_from_odometry_in_the_base_frame(make_driver: DriverFactory, clock: ManualClock) -> None:
    """Facing +y (yaw 90 deg) and moving along world +y at 0.5 m/s is vx = +0.5 in the base frame."""
    d = make_driver()
    robot = running(d, clock)
    yaw = math.pi / 2
    for k in range(20):
        y = 0.005 * k
        robot.odometry = np.array([[math.cos(yaw), -math.sin(yaw), 1.0], [math.sin(yaw), math.cos(yaw), y], [0, 0, 1]])
        step(d, clock)
    s = d.state_message(d.latest, 1)  # type: ignore[arg-type]
    np.testing.assert_allclose(s.base_pose[:2], (1.0, 0.095))
    np.testing.assert_allclose(s.base_pose[3:], (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)), atol=1e-12)
    np.testing.assert_allclose(s.base_velocity, (0.5, 0.0, 0.0), atol=1e-3)  # SDK stamps: 1 us resolution


def test_capture_time_is_the_robot_time_on_this_hosts_clock(make_driver: DriverFactory, clock: ManualClock) -> None:
    """The SDK stamps on the robot PC's clock; the driver maps them with the smallest observed offset, so a
    state delivered late keeps its capture time instead of taking the receive time."""
    d = make_driver()
    robot = running(d, clock)
    step(d, clock)
    s0 = d.state_message(d.latest, 1)  # type: ignore[arg-type]
    clock.advance(30_000_000)  # this state arrives 30 ms late
    robot.emit(0.01)
    s1 = d.state_message(d.latest, 2)  # type: ignore[arg-type]
    assert s1.capture_ns - s0.capture_ns == 10_000_000
    assert s1.capture_ns <= clock.t_ns
    d2 = make_driver(state_timestamp="receive", state_latency_ms=5.0)
    running(d2, clock)
    step(d2, clock)
    assert d2.state_message(d2.latest, 1).capture_ns == clock.t_ns - 5_000_000  # type: ignore[arg-type]


# ------------------------------------------------------------------------------------------------ commands
def test_command_mapping_joint_order_units_and_base_frame(make_driver: DriverFactory, clock: ManualClock) -> None:
    d = make_driver()
    robot = running(d, clock)
    q = d.nominal + 0.001 * np.arange(1, N + 1)  # distinct, within the slew window
    d.on_command(command(q, v=(0.006, -0.004, 0.01), widths=(0.02, 0.07)))  # within one tick of acceleration
    step(d, clock)
    b = last_sent(robot)
    np.testing.assert_allclose(sent_q(b), q)
    body = b.command.body
    np.testing.assert_allclose(body.torso.position, q[[COMMAND_JOINTS.index(f"torso_{i}") for i in range(6)]])
    np.testing.assert_allclose(body.right_arm.position, q[[COMMAND_JOINTS.index(f"right_arm_{i}") for i in range(7)]])
    assert body.torso.minimum_time == pytest.approx(1.05 * 0.01)
    assert body.torso.header.control_hold_time == pytest.approx(0.2)
    left_idx = [COMMAND_JOINTS.index(f"left_arm_{i}") for i in range(7)]
    np.testing.assert_allclose(body.left_arm.velocity_limit, velocity_limits()[left_idx])
    se2 = b.command.mobility.se2
    np.testing.assert_allclose(se2.linear, (0.006, -0.004))  # base frame, m/s: passed through, not rotated
    assert se2.angular == pytest.approx(0.01)
    np.testing.assert_allclose(se2.linear_acc, (1.0, 1.0))
    bus = fake.DynamixelBus.instances[-1]
    cal = d.grippers.calibration  # type: ignore[union-attr]
    assert bus.goal[1] == pytest.approx(cal[0].q_of(0.02)) and bus.goal[0] == pytest.approx(cal[1].q_of(0.07))
    step(d, clock)
    np.testing.assert_allclose(d.state_message(d.latest, 1).gripper_widths, (0.02, 0.07), atol=1e-9)  # type: ignore[arg-type]


def test_slew_limit_against_the_measured_pose(make_driver: DriverFactory, clock: ManualClock) -> None:
    """Every joint at its upper limit and 50 m/s: what reaches the robot is within v_max dt + margin of the
    measured position, and within one tick of acceleration of the base's last command."""
    d = make_driver()
    robot = running(d, clock)
    robot.follow = False
    meas = d.latest.q  # type: ignore[union-attr]
    d.on_command(command(d.limits.q_hi.copy(), v=(50.0, 0.0, 0.0)))
    step(d, clock)
    lim = SlewLimits.for_robot(0.01)
    assert np.abs(sent_q(last_sent(robot)) - meas).max() <= (lim.v_max * lim.dt + lim.joint_margin).max() + 1e-12
    assert np.all(np.abs(sent_q(last_sent(robot)) - meas) <= lim.v_max * lim.dt + lim.joint_margin + 1e-12)
    assert last_sent(robot).command.mobility.se2.linear[0] == pytest.approx(lim.lin_acc * lim.dt)
    assert d.counters["slew_q"] == 1 and d.counters["slew_base"] == 1 and d.counters["clamped_base"] == 1


def test_watchdog_holds_after_100_ms_without_commands(make_driver: DriverFactory, clock: ManualClock) -> None:
    """Joint targets kept, base velocity zero, mode hold (the authors' 100 ms driver watchdog); the next command
    ends the hold."""
    d = make_driver()
    robot = running(d, clock)
    q = d.nominal + 0.01
    d.on_command(command(q, v=(0.01, 0.0, 0.0)))
    step(d, clock)
    assert last_sent(robot).command.mobility.se2.linear[0] == pytest.approx(0.01)
    step(d, clock, 10)  # 100 ms after the command: still inside the window
    assert d.mode == "ok"
    step(d, clock)
    assert d.mode == "hold" and d.counters["watchdog_holds"] == 1
    b = last_sent(robot)
    np.testing.assert_allclose(sent_q(b), q)
    assert not b.command.mobility.se2.linear.any() and b.command.mobility.se2.angular == 0.0
    d.on_command(command(q, seq=2))
    step(d, clock)
    assert d.mode == "ok"


# ------------------------------------------------------------------------------------------------ faults
def _disconnect(d: Rby1Driver, r: fake.FakeRobot) -> None:
    r.connected = False


def _cm_fault(d: Rby1Driver, r: fake.FakeRobot) -> None:
    r.cm = fake.ControlManagerState(fake.ControlManagerState.State.MinorFault)


def _estop(d: Rby1Driver, r: fake.FakeRobot) -> None:
    r.emo = fake.EMOState.State.Pressed


def _stream_raises(d: Rby1Driver, r: fake.FakeRobot) -> None:
    r.streams[-1].fail_with = RuntimeError("deadline exceeded")


def _stream_finished(d: Rby1Driver, r: fake.FakeRobot) -> None:
    r.streams[-1].feedback = fake.RobotCommandFeedback(
        fake.RobotCommandFeedback.Status.Finished, fake.RobotCommandFeedback.FinishCode.ControlManagerFault
    )


def _stream_done(d: Rby1Driver, r: fake.FakeRobot) -> None:
    r.streams[-1].done = True


@pytest.mark.parametrize(
    ("inject", "reason"),
    [
        (_disconnect, "SDK disconnected"),
        (_cm_fault, "control manager fault: MinorFault"),
        (_estop, "e-stop pressed"),
        (_stream_raises, "command stream failed: RuntimeError: deadline exceeded"),
        (_stream_finished, "command stream finished: ControlManagerFault"),
        (_stream_done, "command stream ended"),
    ],
    ids=["disconnect", "cm_fault", "estop", "stream_error", "stream_finished", "stream_done"],
)
def test_every_fault_stops_in_order_and_forwards_nothing_until_reset(
    make_driver: DriverFactory, clock: ManualClock, inject: object, reason: str, caplog: pytest.LogCaptureFixture
) -> None:
    d = make_driver()
    robot = running(d, clock)
    inject(d, robot)  # type: ignore[operator]
    step(d, clock, 10)
    assert d.phase == "fault" and d.mode == "fault" and d.fault_reason == reason
    assert d.counters["faults"] == 1
    assert robot.streams[-1].cancelled and ("cancel_control", ()) in robot.calls
    assert any("RB-Y1 FAULT" in r.message and r.levelname == "ERROR" for r in caplog.records)
    sent = sum(len(s.sent) for s in robot.streams)
    d.on_command(command(d.nominal + 0.01))
    step(d, clock, 5)
    assert sum(len(s.sent) for s in robot.streams) == sent  # nothing forwarded
    assert d.state_message(d.latest, 1).mode == "fault"  # type: ignore[arg-type]


def test_state_stream_timeout_is_a_fault(make_driver: DriverFactory, clock: ManualClock) -> None:
    d = make_driver()
    running(d, clock)
    clock.advance(150_000_000)  # no SDK state for 150 ms
    d.tick()
    assert d.phase == "fault" and d.fault_reason.startswith("state stream timeout")


def test_no_first_state_is_a_fault(make_driver: DriverFactory, clock: ManualClock) -> None:
    d = make_driver(ready_timeout_s=1.0)
    d.bring_up()
    for _ in range(120):
        clock.advance()
        d.tick()  # the robot never publishes
    assert d.phase == "fault" and "no robot state" in d.fault_reason


def test_explicit_reset_resumes_from_the_measured_pose(make_driver: DriverFactory, clock: ManualClock) -> None:
    d = make_driver()
    robot = running(d, clock)
    _estop(d, robot)
    step(d, clock)
    assert d.phase == "fault"
    with pytest.raises(BringUpError, match="e-stop is still pressed"):
        d.reset()
    robot.emo = fake.EMOState.State.Released
    robot.cm = fake.ControlManagerState(fake.ControlManagerState.State.MajorFault)
    step(d, clock)
    d.reset()
    assert d.phase == "running" and d.counters["resets"] == 1 and len(robot.streams) == 2
    calls = [n for n, _ in robot.calls]
    assert calls[-3:] == ["reset_fault_control_manager", "enable_control_manager", "wait_for_control_ready"][-3:] or (
        "create_command_stream" in calls[-2:]
    )
    step(d, clock)  # no command yet: holds the measured pose
    np.testing.assert_allclose(sent_q(last_sent(robot)), d.latest.q)  # type: ignore[union-attr]
    d.on_command(command(d.latest.q + 0.01))  # type: ignore[union-attr]
    step(d, clock)
    assert d.mode == "ok"


def test_ordered_stop(make_driver: DriverFactory, clock: ManualClock) -> None:
    d = make_driver(power_off_on_stop=True)
    robot = running(d, clock)
    robot.calls.clear()
    d.stop()
    assert [n for n, _ in robot.calls] == [
        "stream.cancel",
        "cancel_control",
        "disable_control_manager",
        "stop_state_update",
        "set_tool_flange_output_voltage",
        "set_tool_flange_output_voltage",
        "power_off",
        "disconnect",
    ]
    assert d.phase == "stopped"
    assert "torque_enable 1:0,0:0" in fake.DynamixelBus.instances[-1].calls
