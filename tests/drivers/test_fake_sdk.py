"""The fake is faithful to rby1-sdk 0.10: every name the driver uses exists in the wheel, with the fake's
argument names, and the driver's SDK command builds with the real builders; the driver imports the SDK lazily."""

from __future__ import annotations

import inspect
import subprocess
import sys

import numpy as np
import pytest

from services.drivers.rby1.commands import StreamTiming, build_command
from services.drivers.rby1.sdk import JointLayout, SdkMissing, import_sdk
from tests.drivers import fake_rby1_sdk as fake

USED = {
    "FakeRobot": [
        "model", "connect", "is_connected", "disconnect", "is_power_on", "power_on", "power_off", "is_servo_on",
        "servo_on", "get_control_manager_state", "reset_fault_control_manager", "enable_control_manager",
        "disable_control_manager", "wait_for_control_ready", "cancel_control", "set_time_scale", "set_parameter",
        "set_tool_flange_output_voltage", "start_state_update", "stop_state_update", "create_command_stream",
        "get_fault_log_list",
    ],
    "FakeCommandStream": ["send_command", "cancel", "is_done", "request_feedback"],
    "DynamixelBus": [
        "open_port", "set_baud_rate", "set_torque_constant", "ping", "group_sync_write_torque_enable",
        "group_sync_write_operating_mode", "group_sync_write_send_torque", "group_sync_write_send_position",
        "group_fast_sync_read_encoder",
    ],
    "JointPositionCommandBuilder": ["set_command_header", "set_minimum_time", "set_position", "set_velocity_limit"],
    "SE2VelocityCommandBuilder": ["set_command_header", "set_minimum_time", "set_velocity", "set_acceleration_limit"],
    "BodyComponentBasedCommandBuilder": ["set_torso_command", "set_right_arm_command", "set_left_arm_command"],
    "ComponentBasedCommandBuilder": ["set_body_command", "set_head_command", "set_mobility_command"],
    "CommandHeaderBuilder": ["set_control_hold_time"],
    "RobotCommandBuilder": ["set_command"],
}  # fmt: skip
REAL_NAME = {"FakeRobot": "Robot_M", "FakeCommandStream": "Robot_M_CommandStreamHandler"}


def _real_params(fn: object) -> list[list[str]]:
    """Parameter names of each overload, from pybind11's docstring signatures."""
    out = []
    for raw in (getattr(fn, "__doc__", "") or "").splitlines():
        line = raw.strip()
        if "(" in line and ") ->" in line:
            args = line[line.index("(") + 1 : line.rindex(") ->")]
            parts, depth, cur = [], 0, ""
            for ch in args:  # split at top-level commas only (annotations hold nested brackets)
                depth += (ch == "[") - (ch == "]")
                if ch == "," and depth == 0:
                    parts.append(cur)
                    cur = ""
                else:
                    cur += ch
            parts.append(cur)
            names = [a.split(":")[0].strip() for a in parts if a.strip()]
            out.append([n for n in names if n != "self"])
    return out


def test_fake_matches_the_wheel() -> None:
    rby = pytest.importorskip("rby1_sdk")
    for fake_cls, methods in USED.items():
        real = getattr(rby, REAL_NAME.get(fake_cls, fake_cls))
        for m in methods:
            assert hasattr(real, m), f"rby1_sdk.{real.__name__} has no {m}"
            ours = [p for p in inspect.signature(getattr(getattr(fake, fake_cls), m)).parameters if p != "self"]
            overloads = _real_params(getattr(real, m))
            assert not overloads or any(o[: len(ours)] == ours for o in overloads), (fake_cls, m, ours, overloads)
    for enum_path in (
        "ControlManagerState.State.MajorFault",
        "ControlManagerState.State.MinorFault",
        "ControlManagerState.State.Enabled",
        "EMOState.State.Pressed",
        "RobotCommandFeedback.Status.Finished",
        "DynamixelBus.CurrentControlMode",
        "DynamixelBus.CurrentBasedPositionControlMode",
    ):
        a, b = rby, fake
        for part in enum_path.split("."):
            a, b = getattr(a, part), getattr(b, part)
        assert int(a) == int(b), enum_path
    assert list(rby.Robot_M.model().robot_joint_names) == fake.JOINT_NAMES
    for idx in ("torso_idx", "right_arm_idx", "left_arm_idx", "head_idx", "mobility_idx"):
        assert list(getattr(rby.Robot_M.model(), idx)) == getattr(fake.Model_M, idx)


def test_the_driver_command_builds_with_the_real_sdk() -> None:
    rby = pytest.importorskip("rby1_sdk")
    layout = JointLayout.of(rby.Robot_M.model())
    b = build_command(rby, layout, np.zeros(22), np.array([0.1, 0.0, 0.2]), StreamTiming(0.0105, 0.2, (1.0, 2.0)))
    assert type(b).__name__ == "RobotCommandBuilder"


def test_importing_the_driver_does_not_import_the_sdk() -> None:
    code = (
        "import sys; import services.drivers.rby1.service, services.drivers.rby1.driver; "
        "assert 'rby1_sdk' not in sys.modules, 'imported eagerly'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_a_missing_sdk_says_how_to_install_it() -> None:
    with pytest.raises(SdkMissing, match=r"robot' extra"):
        import_sdk("rby1_sdk_that_is_not_installed")
