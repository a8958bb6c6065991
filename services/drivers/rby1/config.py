"""Configuration of the RB-Y1 driver (pydantic v2; every field documented, unknown fields rejected).

Times are seconds, angles degrees in config (radians in code), widths metres. Robot facts (limits, the nominal
pose of each task preset) come from ``common.robot_model``; this file only holds how to talk to the robot.
"""

from __future__ import annotations

import itertools
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from common.config import ServiceConfig
from common.errors import options
from common.robot_model import COMMAND_JOINTS, GRIPPER_WIDTH_MAX, NOMINAL_POSES_DEG


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class RampConfig(_Section):
    """The move to the preset's nominal pose after bring-up, before any RobotCommand is accepted (the authors'
    rby1-wbc ramps in steps of at most 0.01 rad at 100 Hz)."""

    max_step_deg: float = Field(default=0.573, gt=0, le=5, description="largest joint step per tick (deg; 0.01 rad)")
    tolerance_deg: float = Field(default=0.5, gt=0, le=5, description="done when every joint is this close (deg)")
    timeout_s: float = Field(default=60.0, gt=0, description="a ramp that has not converged by then is a fault")


class GripperConfig(_Section):
    """The two Dynamixel grippers on the UPC's serial bus (rby1-sdk ``DynamixelBus``)."""

    enabled: bool = Field(default=True, description="drive the grippers (False: widths are reported as 0)")
    device: str = Field(default="/dev/rby1_gripper", description="serial device of the bus (rby1_sdk.upc)")
    baudrate: int = Field(default=2_000_000, gt=0, description="bus speed (bit/s)")
    ids: tuple[int, int] = Field(default=(1, 0), description="Dynamixel ids of the (left, right) gripper")
    flange_voltage: int = Field(default=12, ge=0, le=24, description="tool flange output that powers them (V)")
    homing_current_a: float = Field(default=0.5, gt=0, le=2, description="current driven each way while homing (A)")
    homing_stall_samples: int = Field(
        default=30, ge=3, description="homing: this many equal encoder readings in a row = end stop reached"
    )
    homing_period_s: float = Field(default=0.01, gt=0, description="homing: time between encoder readings")
    homing_timeout_s: float = Field(default=20.0, gt=0, description="homing that finds no end stop by then fails")
    grip_current_a: float = Field(default=5.0, gt=0, description="current limit of the position control (A)")
    min_range_rad: float = Field(
        default=0.5, gt=0, description="homing must find at least this encoder range, else the gripper is stuck"
    )
    calibration: list[tuple[float, float]] = Field(
        default_factory=lambda: [(0.0, GRIPPER_WIDTH_MAX), (1.0, 0.0)],
        min_length=2,
        description="width calibration: (encoder fraction 0 = the homing minimum .. 1 = maximum, width m) points, "
        "fractions increasing, widths monotonic; linear in between (measure with calipers per gripper)",
    )

    @field_validator("calibration")
    @classmethod
    def _monotonic(cls, v: list[tuple[float, float]]) -> list[tuple[float, float]]:
        f = [p[0] for p in v]
        w = [p[1] for p in v]
        if any(b <= a for a, b in itertools.pairwise(f)) or f[0] < 0 or f[-1] > 1:
            raise ValueError(f"calibration fractions must increase within [0, 1], got {f}")
        up = all(b > a for a, b in itertools.pairwise(w))
        down = all(b < a for a, b in itertools.pairwise(w))
        if not (up or down) or min(w) < 0 or max(w) > GRIPPER_WIDTH_MAX:
            raise ValueError(f"calibration widths must be strictly monotonic within [0, {GRIPPER_WIDTH_MAX}]: {w}")
        return v


class Rby1DriverConfig(ServiceConfig):
    """RB-Y1M driver: rby1-sdk bring-up, RobotState at >= 100 Hz, RobotCommand through the SDK command stream."""

    mjcf: str | None = Field(default=None, description="RB-Y1M MJCF for the kinematics; None = $HOMMI_RBY1_MJCF")
    address: str = Field(default="192.168.30.1:50051", description="robot gRPC address (sim image: localhost:50051)")
    model: Literal["m"] = Field(default="m", description="rby1-sdk model (the mecanum RB-Y1M)")
    connect_timeout_s: float = Field(default=5.0, gt=0, description="connection attempt timeout")
    power_pattern: str = Field(default=".*", description="power_on device regex")
    servo_pattern: str = Field(default=".*", description="servo_on device regex")
    reset_fault_on_start: bool = Field(
        default=False, description="reset a control-manager fault found at bring-up (else it is a start error)"
    )
    ready_timeout_s: float = Field(default=15.0, gt=0, description="wait this long for every joint to be ready")
    preset: str = Field(
        default="laundry",
        description=f"task preset whose nominal pose the robot ramps to, one of {options(NOMINAL_POSES_DEG)}",
    )
    nominal_pose_deg: dict[str, float] = Field(
        default_factory=dict, description="per-joint overrides of the preset's nominal pose (deg)"
    )
    ramp: RampConfig = Field(default_factory=RampConfig)
    rate_hz: float = Field(default=100.0, ge=100, le=500, description="command and RobotState rate (>= 100 Hz)")
    state_timestamp: Literal["robot", "receive"] = Field(
        default="robot",
        description="RobotState.capture_ns: 'robot' = the SDK's state time mapped onto this host's clock (minimum "
        "observed offset over offset_window_s), 'receive' = receive time minus state_latency_ms",
    )
    state_latency_ms: float = Field(default=0.0, ge=0, description="'receive' mode: subtracted from receive time")
    offset_window_s: float = Field(default=10.0, gt=0, description="'robot' mode: window of the offset minimum")
    minimum_time_factor: float = Field(
        default=1.05,
        ge=1.0,
        le=10.0,
        description="each streamed joint command's minimum_time = this x the period (arrive at the end of the "
        "period, as the sim does; rby1-lerobot/examples use 1.01-1.05)",
    )
    control_hold_time_s: float = Field(
        default=0.2, gt=0, description="the robot keeps executing a streamed command this long without a new one"
    )
    stream_timeout_ms: int = Field(default=100, ge=10, description="send_command timeout of the command stream")
    watchdog_s: float = Field(
        default=0.1,
        gt=0,
        description="no RobotCommand for this long -> hold: joint targets kept, base velocity 0 (the authors' 100 ms)",
    )
    state_timeout_s: float = Field(default=0.1, gt=0, description="no SDK state for this long -> fault")
    connection_check_every: int = Field(default=10, ge=1, description="check is_connected() every N ticks")
    time_scale: float = Field(
        default=1.0, gt=0, le=1, description="the control manager's global speed scale (first motions: 0.2-0.5)"
    )
    base_acceleration: tuple[float, float] = Field(
        default=(1.0, 2.0), description="SE(2) command acceleration limit on the robot (m/s^2, rad/s^2)"
    )
    cutoff_frequency_hz: float | None = Field(
        default=None, gt=0, description="joint_position_command.cutoff_frequency parameter (None: robot default)"
    )
    power_off_on_stop: bool = Field(default=False, description="power the robot off after the ordered stop")
    grippers: GripperConfig = Field(default_factory=GripperConfig)

    @field_validator("preset")
    @classmethod
    def _preset(cls, v: str) -> str:
        if v not in NOMINAL_POSES_DEG:
            raise ValueError(f"unknown preset {v!r}; valid: {options(NOMINAL_POSES_DEG)}")
        return v

    @field_validator("nominal_pose_deg")
    @classmethod
    def _joints(cls, v: dict[str, float]) -> dict[str, float]:
        bad = sorted(set(v) - set(COMMAND_JOINTS))
        if bad:
            raise ValueError(f"unknown joints {bad}; valid: {options(COMMAND_JOINTS)}")
        return v

    @model_validator(mode="after")
    def _timing(self) -> Rby1DriverConfig:
        if self.watchdog_s * self.rate_hz < 2:
            raise ValueError(f"watchdog_s {self.watchdog_s} must cover at least 2 periods at {self.rate_hz} Hz")
        return self

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)
