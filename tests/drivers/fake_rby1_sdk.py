"""A fake of the rby1-sdk 0.10 module, built from the wheel's bundled stubs (``rby1_sdk/_bindings/__init__.pyi``):
the same class, method and enum names and argument orders the driver uses, with a robot behind them that tests
can script (``FakeRobot``). ``test_fake_matches_the_wheel`` checks every name against the real module.

``FakeRobot`` records every SDK call in ``calls`` (name, args); its joints follow the last streamed targets when
``follow`` is on (a perfect position servo), its base integrates the streamed SE(2) twist; ``emit()`` delivers
one state to the registered state callback, as the SDK's state thread would.
"""

from __future__ import annotations

import datetime as _dt
import enum
from types import SimpleNamespace
from typing import Any, ClassVar

import numpy as np

JOINT_NAMES = [
    "wheel_fr", "wheel_fl", "wheel_rr", "wheel_rl",
    *[f"torso_{i}" for i in range(6)],
    *[f"right_arm_{i}" for i in range(7)],
    *[f"left_arm_{i}" for i in range(7)],
    "head_0", "head_1",
]  # fmt: skip
DOF = len(JOINT_NAMES)


class _Enum(enum.IntEnum):
    pass


class ControlManagerState:
    class State(_Enum):
        Unknown = 0
        Idle = 1
        Enabled = 2
        MinorFault = 3
        MajorFault = 4

    class ControlState(_Enum):
        Unknown = 0
        Idle = 1
        Executing = 2
        Switching = 3

    def __init__(self, state: ControlManagerState.State = State.Idle) -> None:
        self.state = state
        self.control_state = ControlManagerState.ControlState.Idle
        self.time_scale = 1.0
        self.enabled_joint_idx: list[int] = []
        self.unlimited_mode_enabled = False


class EMOState:
    class State(_Enum):
        Released = 0
        Pressed = 1

    def __init__(self, state: EMOState.State = State.Released) -> None:
        self.state = state


class RobotCommandFeedback:
    class Status(_Enum):
        Idle = 0
        Initializing = 1
        Running = 2
        Finished = 3

    class FinishCode(_Enum):
        Unknown = 0
        Ok = 1
        Canceled = 2
        Preempted = 3
        InitializationFailed = 4
        ControlManagerIdle = 5
        ControlManagerFault = 6
        UnexpectedState = 7

    def __init__(self, status: Status = Status.Running, finish_code: FinishCode = FinishCode.Unknown) -> None:
        self.status = status
        self.finish_code = finish_code


class Model_M:
    model_name = "M"
    robot_dof = DOF
    robot_joint_names = JOINT_NAMES
    mobility_idx: ClassVar[list[int]] = [0, 1, 2, 3]
    torso_idx: ClassVar[list[int]] = [4, 5, 6, 7, 8, 9]
    right_arm_idx: ClassVar[list[int]] = list(range(10, 17))
    left_arm_idx: ClassVar[list[int]] = list(range(17, 24))
    head_idx: ClassVar[list[int]] = [24, 25]
    body_idx: ClassVar[list[int]] = list(range(4, 24))
    control_period = 0.002


# ------------------------------------------------------------------------------------------------ builders
class _Builder:
    """Records every ``set_*`` call as an attribute (``position``, ``minimum_time``, ...)."""

    def _set(self, **kw: Any) -> Any:
        for k, v in kw.items():
            setattr(self, k, v)
        return self


class CommandHeaderBuilder(_Builder):
    def set_control_hold_time(self, control_hold_time: float) -> CommandHeaderBuilder:
        return self._set(control_hold_time=control_hold_time)


class JointPositionCommandBuilder(_Builder):
    def set_command_header(self, command_header_builder: CommandHeaderBuilder) -> JointPositionCommandBuilder:
        return self._set(header=command_header_builder)

    def set_minimum_time(self, minimum_time: float) -> JointPositionCommandBuilder:
        return self._set(minimum_time=minimum_time)

    def set_position(self, position: np.ndarray) -> JointPositionCommandBuilder:
        return self._set(position=np.array(position, dtype=np.float64))

    def set_velocity_limit(self, velocity_limit: np.ndarray) -> JointPositionCommandBuilder:
        return self._set(velocity_limit=np.array(velocity_limit, dtype=np.float64))

    def set_acceleration_limit(self, acceleration_limit: np.ndarray) -> JointPositionCommandBuilder:
        return self._set(acceleration_limit=np.array(acceleration_limit, dtype=np.float64))


class SE2VelocityCommandBuilder(_Builder):
    def set_command_header(self, command_header_builder: CommandHeaderBuilder) -> SE2VelocityCommandBuilder:
        return self._set(header=command_header_builder)

    def set_minimum_time(self, minimum_time: float) -> SE2VelocityCommandBuilder:
        return self._set(minimum_time=minimum_time)

    def set_velocity(self, linear: np.ndarray, angular: float) -> SE2VelocityCommandBuilder:
        return self._set(linear=np.array(linear, dtype=np.float64), angular=float(angular))

    def set_acceleration_limit(self, linear: np.ndarray, angular: float) -> SE2VelocityCommandBuilder:
        return self._set(linear_acc=np.array(linear, dtype=np.float64), angular_acc=float(angular))


class MobilityCommandBuilder(_Builder):
    def __init__(self, se2_velocity_command_builder: SE2VelocityCommandBuilder | None = None) -> None:
        self.se2 = se2_velocity_command_builder


class HeadCommandBuilder(_Builder):
    def __init__(self, joint_position_command_builder: JointPositionCommandBuilder | None = None) -> None:
        self.joints = joint_position_command_builder


class BodyComponentBasedCommandBuilder(_Builder):
    def set_torso_command(self, torso_command_builder: Any) -> BodyComponentBasedCommandBuilder:
        return self._set(torso=torso_command_builder)

    def set_right_arm_command(self, arm_command_builder: Any) -> BodyComponentBasedCommandBuilder:
        return self._set(right_arm=arm_command_builder)

    def set_left_arm_command(self, arm_command_builder: Any) -> BodyComponentBasedCommandBuilder:
        return self._set(left_arm=arm_command_builder)


class ComponentBasedCommandBuilder(_Builder):
    def set_body_command(self, body_command_builder: Any) -> ComponentBasedCommandBuilder:
        return self._set(body=body_command_builder)

    def set_head_command(self, head_command_builder: HeadCommandBuilder) -> ComponentBasedCommandBuilder:
        return self._set(head=head_command_builder)

    def set_mobility_command(self, mobility_command_builder: MobilityCommandBuilder) -> ComponentBasedCommandBuilder:
        return self._set(mobility=mobility_command_builder)


class RobotCommandBuilder(_Builder):
    def set_command(self, component_based_command_builder: ComponentBasedCommandBuilder) -> RobotCommandBuilder:
        return self._set(command=component_based_command_builder)


# ------------------------------------------------------------------------------------------------ robot
class FakeCommandStream:
    """``Robot_M_CommandStreamHandler``: ``send_command(builder, timeout_ms)`` -> feedback."""

    def __init__(self, robot: FakeRobot) -> None:
        self.robot = robot
        self.sent: list[RobotCommandBuilder] = []
        self.cancelled = False
        self.fail_with: Exception | None = None
        self.feedback = RobotCommandFeedback()
        self.done = False

    def send_command(self, builder: RobotCommandBuilder, timeout_ms: int = 1000) -> RobotCommandFeedback:
        self.robot.calls.append(("stream.send_command", (timeout_ms,)))
        if self.fail_with is not None:
            raise self.fail_with
        self.sent.append(builder)
        self.robot.execute(builder)
        return self.feedback

    def cancel(self) -> None:
        self.robot.calls.append(("stream.cancel", ()))
        self.cancelled = True

    def is_done(self) -> bool:
        return self.done

    def request_feedback(self, timeout_ms: int = 1000) -> RobotCommandFeedback:
        return self.feedback


class FakeRobot:
    """``Robot_M`` with a scriptable robot behind it (see the module docstring)."""

    def __init__(self, address: str, model: str) -> None:
        self.address = address
        self.model_name = model
        self.calls: list[tuple[str, tuple[Any, ...]]] = []
        self.connected = False
        self.connect_ok = True
        self.power = False
        self.servo = False
        self.cm = ControlManagerState(ControlManagerState.State.Idle)
        self.emo = EMOState.State.Released
        self.position = np.zeros(DOF)
        self.velocity = np.zeros(DOF)
        self.odometry = np.eye(3)
        self.t = 1000.0  # robot PC clock (s)
        self.follow = True
        self.state_cb: Any = None
        self.state_rate = 0.0
        self.streams: list[FakeCommandStream] = []
        self.fault_log = ["fault_log_0001.log"]
        self.time_scale = 1.0
        self.parameters: dict[str, str] = {}
        self.flange_voltage: dict[str, int] = {}

    def _call(self, name: str, *args: Any) -> None:
        self.calls.append((name, args))

    # -- the SDK's methods (names and argument order of Robot_M) ---------------------------------------
    @staticmethod
    def model() -> Model_M:
        return Model_M()

    def connect(self, max_retries: int = 5, timeout_ms: int = 1000) -> bool:
        self._call("connect", max_retries, timeout_ms)
        self.connected = self.connect_ok
        return self.connected

    def is_connected(self) -> bool:
        return self.connected

    def disconnect(self) -> None:
        self._call("disconnect")
        self.connected = False

    def is_power_on(self, dev_name: str) -> bool:
        return self.power

    def power_on(self, dev_name: str) -> bool:
        self._call("power_on", dev_name)
        self.power = True
        return True

    def power_off(self, dev_name: str) -> bool:
        self._call("power_off", dev_name)
        self.power = False
        return True

    def is_servo_on(self, dev_name: str) -> bool:
        return self.servo

    def servo_on(self, dev_name: str) -> bool:
        self._call("servo_on", dev_name)
        self.servo = self.power
        return self.servo

    def get_control_manager_state(self) -> ControlManagerState:
        return self.cm

    def reset_fault_control_manager(self) -> bool:
        self._call("reset_fault_control_manager")
        if self.emo == EMOState.State.Pressed:
            return False
        self.cm = ControlManagerState(ControlManagerState.State.Idle)
        return True

    def enable_control_manager(self, unlimited_mode_enabled: bool = False) -> bool:
        self._call("enable_control_manager", unlimited_mode_enabled)
        if self.cm.state in (ControlManagerState.State.MinorFault, ControlManagerState.State.MajorFault):
            return False
        self.cm = ControlManagerState(ControlManagerState.State.Enabled)
        return True

    def disable_control_manager(self) -> bool:
        self._call("disable_control_manager")
        self.cm = ControlManagerState(ControlManagerState.State.Idle)
        return True

    def wait_for_control_ready(self, timeout_ms: int) -> bool:
        self._call("wait_for_control_ready", timeout_ms)
        return self.cm.state == ControlManagerState.State.Enabled

    def cancel_control(self) -> bool:
        self._call("cancel_control")
        return True

    def set_time_scale(self, time_scale: float) -> float:
        self._call("set_time_scale", time_scale)
        self.time_scale = time_scale
        return time_scale

    def set_parameter(self, name: str, value: str, write_db: bool = True) -> bool:
        self._call("set_parameter", name, value)
        self.parameters[name] = value
        return True

    def set_tool_flange_output_voltage(self, name: str, voltage: int) -> bool:
        self._call("set_tool_flange_output_voltage", name, voltage)
        self.flange_voltage[name] = voltage
        return True

    def start_state_update(self, cb: Any, rate: float) -> None:
        self._call("start_state_update", rate)
        self.state_cb = cb
        self.state_rate = rate

    def stop_state_update(self) -> None:
        self._call("stop_state_update")
        self.state_cb = None

    def create_command_stream(self, priority: int = 1) -> FakeCommandStream:
        self._call("create_command_stream", priority)
        s = FakeCommandStream(self)
        self.streams.append(s)
        return s

    def get_fault_log_list(self) -> list[str]:
        return list(self.fault_log)

    # -- the scripted robot ----------------------------------------------------------------------------
    def execute(self, builder: RobotCommandBuilder) -> None:
        """A streamed command reaches the robot: joints jump to their targets (``follow``), base twist kept."""
        c = builder.command
        body = c.body
        self.last_twist = (c.mobility.se2.linear.copy(), c.mobility.se2.angular)
        if not self.follow:
            return
        for group, idx in (
            ("torso", Model_M.torso_idx),
            ("right_arm", Model_M.right_arm_idx),
            ("left_arm", Model_M.left_arm_idx),
        ):
            self.position[idx] = getattr(body, group).position
        self.position[Model_M.head_idx] = c.head.joints.position

    def state(self) -> SimpleNamespace:
        return SimpleNamespace(
            timestamp=_dt.datetime.fromtimestamp(self.t, tz=_dt.UTC),
            position=self.position.copy(),
            velocity=self.velocity.copy(),
            odometry=self.odometry.copy(),
            emo_states=[EMOState(self.emo)],
            is_ready=np.ones(DOF, dtype=bool),
        )

    def emit(self, dt_s: float = 0.01) -> Any:
        """Advance the robot clock by ``dt_s`` and deliver one state to the state callback (if started)."""
        self.t += dt_s
        if self.state_cb is None:
            return None
        return self.state_cb(self.state(), self.cm)


# ------------------------------------------------------------------------------------------------ grippers
class DynamixelBus:
    """``rby1_sdk.DynamixelBus`` on a fake bus with two grippers whose encoders move with the applied current
    between end stops (``lo``, ``hi``, rad) and follow position goals in position mode."""

    CurrentControlMode = 0
    CurrentBasedPositionControlMode = 5
    instances: ClassVar[list[DynamixelBus]] = []
    lo: ClassVar[dict[int, float]] = {0: 0.2, 1: -0.4}
    hi: ClassVar[dict[int, float]] = {0: 1.7, 1: 1.1}

    def __init__(self, dev_name: str) -> None:
        self.dev_name = dev_name
        self.calls: list[str] = []
        self.mode = dict.fromkeys((0, 1), -1)
        self.torque = dict.fromkeys((0, 1), 0.0)
        self.q = {0: 0.9, 1: 0.3}
        self.goal: dict[int, float] = {}
        self.alive = {0, 1}
        DynamixelBus.instances.append(self)

    def open_port(self) -> bool:
        self.calls.append("open_port")
        return True

    def set_baud_rate(self, baudrate: int) -> bool:
        self.calls.append(f"set_baud_rate {baudrate}")
        return True

    def set_torque_constant(self, torque_constant: list[float]) -> None:
        self.calls.append("set_torque_constant")

    def ping(self, id: int) -> bool:
        return id in self.alive

    def group_sync_write_torque_enable(self, id_and_enable_vector: list[tuple[int, int]]) -> None:
        self.calls.append("torque_enable " + ",".join(f"{i}:{e}" for i, e in id_and_enable_vector))

    def group_sync_write_operating_mode(self, id_and_mode_vector: list[tuple[int, int]]) -> None:
        for i, m in id_and_mode_vector:
            self.mode[i] = m

    def group_sync_write_send_torque(self, id_and_torque_vector: list[tuple[int, float]]) -> None:
        for i, t in id_and_torque_vector:
            self.torque[i] = t

    def group_sync_write_send_position(self, id_and_position_vector: list[tuple[int, float]]) -> None:
        for i, q in id_and_position_vector:
            self.goal[i] = q
            self.q[i] = min(max(q, self.lo[i]), self.hi[i])

    def group_fast_sync_read_encoder(self, ids: list[int]) -> list[tuple[int, float]] | None:
        for i in ids:
            if self.mode[i] == self.CurrentControlMode and self.torque[i]:
                step = 0.1 if self.torque[i] > 0 else -0.1
                self.q[i] = min(max(self.q[i] + step, self.lo[i]), self.hi[i])
        return [(i, self.q[i]) for i in ids]


def create_robot(address: str, model_name: str) -> FakeRobot:
    robot = FakeRobot(address, model_name)
    ROBOTS.append(robot)
    return robot


ROBOTS: list[FakeRobot] = []
upc = SimpleNamespace(GripperDeviceName="/dev/rby1_gripper")
