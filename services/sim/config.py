"""Configuration of the simulation service (pydantic v2; every field documented, unknown fields rejected).

Times are seconds in config and integer nanoseconds on the wire. Angles are degrees in config, radians in code.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from common.config import ServiceConfig
from common.errors import options
from common.robot_model import (
    BASE_MAX_ANGULAR_ACC,
    BASE_MAX_ANGULAR_VELOCITY,
    BASE_MAX_LINEAR_ACC,
    BASE_MAX_LINEAR_VELOCITY,
    COMMAND_JOINTS,
    GRIPPER_WIDTH_MAX,
    HEAD_CAMERA_PITCH_DEG,
    HEAD_CAMERA_POS,
    WRIST_CAMERA_PITCH_DEG,
    WRIST_CAMERA_POS,
)

CameraId = Literal["head", "wrist_left", "wrist_right"]
StreamKind = Literal["rgb", "depth", "pointmap"]
SCENES = ("empty", "laundry", "delivery", "tablescape")

#: The RB-Y1 SDK's "ready" posture (torso pitch sum 0, arms forward, grippers ~0.5 m in front at 0.84 m),
#: neck tilted 30 deg down so the head camera sees the workspace.
READY_POSE_DEG: dict[str, float] = {
    "torso_1": 45.0,
    "torso_2": -90.0,
    "torso_3": 45.0,
    "left_arm_1": 5.0,
    "left_arm_3": -120.0,
    "left_arm_5": 70.0,
    "right_arm_1": -5.0,
    "right_arm_3": -120.0,
    "right_arm_5": 70.0,
    "head_1": 30.0,
}


#: A "reach" posture for the task scenes: both TCPs 0.62 m ahead of the base origin, 0.85 m high, 0.32 m apart,
#: fingers opening sideways (TCP x axis along -+y), approach tilted 35 deg forward from vertical (least-squares IK
#: on the model, torso pitch sum kept). The WBC's nominal posture is the start posture, so with this one the base
#: stands 0.27 m behind the hands instead of 0.13 m (ready): the hands reach onto a table without the whole-body
#: IK pushing the base into it.
REACH_POSE_DEG: dict[str, float] = {
    "torso_1": 49.1,
    "torso_2": -98.2,
    "torso_3": 49.1,
    "left_arm_0": -52.6,
    "left_arm_1": -1.0,
    "left_arm_2": 15.7,
    "left_arm_3": -65.3,
    "left_arm_4": -8.1,
    "left_arm_5": 79.1,
    "left_arm_6": 93.7,
    "right_arm_0": -52.6,
    "right_arm_1": 1.0,
    "right_arm_2": -15.7,
    "right_arm_3": -65.3,
    "right_arm_4": 8.1,
    "right_arm_5": 79.1,
    "right_arm_6": -93.7,
    "head_1": 30.0,
}
POSTURES: dict[str, dict[str, float]] = {"ready": READY_POSE_DEG, "reach": REACH_POSE_DEG}


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid")


class CameraConfig(_Section):
    """One simulated camera: resolution, optics, rate, delivery delay and the streams it publishes."""

    enabled: bool = Field(default=True, description="render and publish this camera")
    rate_hz: float = Field(default=20.0, gt=0, le=100, description="capture rate (frames per second of sim time)")
    width: int = Field(default=224, gt=0, le=2048, description="image width in pixels")
    height: int = Field(default=224, gt=0, le=2048, description="image height in pixels")
    fovy_deg: float = Field(default=90.0, gt=1, lt=170, description="vertical field of view (pinhole, degrees)")
    latency_ms: float = Field(default=40.0, ge=0, description="delivery delay: capture -> publish (ms of sim time)")
    jitter_ms: float = Field(
        default=5.0, ge=0, description="uniform delivery jitter, +-jitter_ms around latency_ms (seeded)"
    )
    phase_ms: float = Field(default=0.0, ge=0, description="offset of the capture schedule from the sim start")
    streams: list[StreamKind] = Field(
        default_factory=lambda: list[StreamKind](["rgb"]),
        min_length=1,
        description="published streams: rgb, depth, pointmap",
    )
    depth_noise_std_m: float = Field(
        default=0.0, ge=0, description="gaussian noise added to valid depth (the paper tests 0.002, 0.01, 0.02)"
    )
    max_depth_m: float = Field(default=8.0, gt=0, description="depth beyond this is 'no measurement' (0)")

    @field_validator("streams")
    @classmethod
    def _unique(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError(f"duplicate stream in {v}")
        return v


def _head_default() -> CameraConfig:
    # no pointmap stream by default: the bridge and the viewer compute the points they need from the depth (a third
    # of the bytes), and in lockstep every configured stream is produced whether anyone subscribes or not
    return CameraConfig(width=512, height=512, fovy_deg=90.0, streams=["rgb", "depth"])


class CamerasConfig(_Section):
    """The three cameras of the HoMMI robot: the left image of the neck stereo pair and one per wrist."""

    head: CameraConfig = Field(default_factory=_head_default, description="left camera of the neck stereo pair")
    wrist_left: CameraConfig = Field(default_factory=lambda: CameraConfig(fovy_deg=100.0))
    wrist_right: CameraConfig = Field(default_factory=lambda: CameraConfig(fovy_deg=100.0))

    def items(self) -> list[tuple[str, CameraConfig]]:
        return [("head", self.head), ("wrist_left", self.wrist_left), ("wrist_right", self.wrist_right)]


class StereoConfig(_Section):
    """The neck stereo pair (two wide-angle cameras; 'head' is the left one) and its depth source."""

    baseline_m: float = Field(default=0.10, gt=0.005, lt=1.0, description="distance between the two optical centres")
    depth_source: Literal["render", "sgbm"] = Field(
        default="render", description="head depth: 'render' = ground-truth depth buffer, 'sgbm' = OpenCV SGBM"
    )
    publish_right: bool = Field(default=False, description="also publish the right image as camera 'head_right'")
    num_disparities: int = Field(default=96, ge=16, le=512, description="SGBM disparity search range (multiple of 16)")
    block_size: int = Field(default=5, ge=1, le=21, description="SGBM block size (odd)")

    @field_validator("num_disparities")
    @classmethod
    def _mult16(cls, v: int) -> int:
        if v % 16:
            raise ValueError(f"num_disparities must be a multiple of 16, got {v}")
        return v

    @field_validator("block_size")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError(f"block_size must be odd, got {v}")
        return v


class MountConfig(_Section):
    """Where the cameras sit on the robot (metres in the named link's frame)."""

    head_pos: tuple[float, float, float] = Field(
        default=HEAD_CAMERA_POS,
        description="left head camera in the neck-tilt link frame (x forward); default common.robot_model",
    )
    head_pitch_deg: float = Field(
        default=HEAD_CAMERA_PITCH_DEG, ge=-60, le=60, description="downward tilt of the pair on the neck"
    )
    wrist_pos: tuple[float, float, float] = Field(
        default=WRIST_CAMERA_POS,
        description="wrist camera in the last arm link's frame (fingers point along -z, open along x)",
    )
    wrist_pitch_deg: float = Field(
        default=WRIST_CAMERA_PITCH_DEG, ge=-60, le=60, description="tilt of the wrist camera toward the fingers"
    )


class BaseConfig(_Section):
    """Holonomic base limits (base frame; defaults: the robot's, ``common.robot_model``) and its velocity servo."""

    max_lin_vel: float = Field(
        default=BASE_MAX_LINEAR_VELOCITY, gt=0, description="max |(vx, vy)| in m/s (commands are clamped)"
    )
    max_ang_vel: float = Field(default=BASE_MAX_ANGULAR_VELOCITY, gt=0, description="max |wz| in rad/s")
    max_lin_acc: float = Field(
        default=BASE_MAX_LINEAR_ACC, gt=0, description="max linear acceleration of the base (m/s^2)"
    )
    max_ang_acc: float = Field(
        default=BASE_MAX_ANGULAR_ACC, gt=0, description="max angular acceleration of the base (rad/s^2)"
    )
    servo_hz: float = Field(default=10.0, gt=0, le=50, description="bandwidth of the base velocity servo")


class JointServoConfig(_Section):
    """Position servos of torso, arms and neck; gains follow from each joint's inertia (armature included)."""

    bandwidth_hz: float = Field(default=10.0, gt=0, le=40, description="closed-loop natural frequency")
    damping_ratio: float = Field(default=1.0, gt=0, le=3, description="closed-loop damping ratio")
    interpolate: bool = Field(
        default=True,
        description="move the servo reference linearly to each new target over the control step (RB-Y1 streaming "
        "with minimum_time = period); False = step the reference at once",
    )
    slew_limit: bool = Field(
        default=True,
        description="limit joint targets to v_max x dt (+ margin) from the measured position and the base to its "
        "acceleration limit (common.robot_interface); velocity feed-forward is clamped to the robot's per-joint "
        "limits (common.robot_model.JOINT_VELOCITY_LIMITS)",
    )
    gravity_compensation: bool = Field(default=True, description="compensate gravity on the robot's links")
    limits: dict[str, tuple[float, float]] = Field(
        default_factory=dict, description="tighter joint limits (rad) than the model's, by joint name"
    )
    initial_posture: Literal["ready", "reach"] = Field(
        default="ready", description="named start posture (READY_POSE_DEG, REACH_POSE_DEG); unnamed joints at 0"
    )
    initial_deg: dict[str, float] = Field(
        default_factory=dict, description="start posture overrides on top of initial_posture (deg, by joint)"
    )

    @field_validator("limits", "initial_deg")
    @classmethod
    def _known(cls, v: dict[str, object]) -> dict[str, object]:
        bad = sorted(set(v) - set(COMMAND_JOINTS))
        if bad:
            raise ValueError(f"unknown joints {bad}; valid: {options(COMMAND_JOINTS)}")
        return v


class GripperConfig(_Section):
    """Parallel grippers, commanded by opening width (both fingers coupled by the model's equality)."""

    width_min: float = Field(default=0.0, ge=0, description="smallest commandable width (m)")
    width_max: float = Field(default=GRIPPER_WIDTH_MAX, gt=0, le=GRIPPER_WIDTH_MAX, description="largest width (m)")
    initial_width: float = Field(default=GRIPPER_WIDTH_MAX, ge=0, le=GRIPPER_WIDTH_MAX, description="start width")
    bandwidth_hz: float = Field(default=8.0, gt=0, le=40, description="finger servo natural frequency")
    force_limit_n: float = Field(default=100.0, gt=0, description="max finger force (grasp force)")

    @model_validator(mode="after")
    def _range(self) -> GripperConfig:
        if self.width_min >= self.width_max:
            raise ValueError(f"width_min {self.width_min} must be < width_max {self.width_max}")
        return self


class SimConfig(ServiceConfig):
    """MuJoCo simulation of the RB-Y1M and its cameras, on the robot interface (same keys as the driver)."""

    mjcf: str | None = Field(
        default=None,
        description="RB-Y1M MJCF; None = $HOMMI_RBY1_MJCF, else the repository's copy (models/rby1m)",
    )
    scene: str = Field(default="empty", description=f"task scene, one of {', '.join(SCENES)}")
    seed: int = Field(default=0, ge=0, description="seeds the scene layout, camera jitter and depth noise")
    physics_dt: float = Field(default=0.002, gt=0, le=0.01, description="physics step (s); 0.002 = 500 Hz")
    control_dt: float = Field(default=0.01, gt=0, le=0.05, description="control step = one lockstep tick (s)")
    state_every: int = Field(default=1, ge=1, description="publish RobotState every N control steps (>= 100 Hz)")
    start_time_s: float = Field(
        default=1.0, ge=0, description="lockstep: robot time of step 0 (> 0 keeps latency-corrected times >= 0)"
    )
    render_profile: Literal["light", "full"] = Field(
        default="light", description="light: decimated visuals, no shadows/reflections/skybox/MSAA; full: as modelled"
    )
    floor: Literal["textured", "plain"] = Field(
        default="textured",
        description="light profile: 'textured' draws the floor with its checker texture (as modelled); 'plain' with "
        "its mean colour, no texture: 25-30 % less CPU per head frame than textured on llvmpipe, but the floor "
        "loses its checker (nothing for stereo matching or the policy to see motion by) and is brighter "
        "(untextured lighting is not clamped as the texture's is: ~10 % at the default neck pitch); numbers in "
        "services/sim/README.md",
    )
    calibration: str | None = Field(
        default=None,
        description="the robot's camera calibration file (python -m calibration): camera mounts, stereo baseline "
        "and letterboxed views come from it (the same as the camera driver's) instead of 'mounts', "
        "'stereo.baseline_m' and each camera's width/height/fovy_deg; None = those config fields",
    )
    cameras: CamerasConfig = Field(default_factory=CamerasConfig)
    stereo: StereoConfig = Field(default_factory=StereoConfig)
    mounts: MountConfig = Field(default_factory=MountConfig)
    base: BaseConfig = Field(default_factory=BaseConfig)
    joints: JointServoConfig = Field(default_factory=JointServoConfig)
    gripper: GripperConfig = Field(default_factory=GripperConfig)
    watchdog_s: float = Field(
        default=0.2, gt=0, description="no valid command for this long (sim time) -> hold joints, ramp base to 0"
    )
    lockstep_participants: list[str] = Field(
        default_factory=lambda: ["wbc"], description="services whose ClockAck the sim waits for at every tick"
    )
    lockstep_command_participants: list[str] = Field(
        default_factory=lambda: ["wbc"],
        description="participants that publish the RobotCommand: physics waits for their ack only; the other "
        "participants' acks are awaited after physics, before the next Clock (they work on the tick meanwhile)",
    )
    lockstep_republish_s: float = Field(
        default=0.5, gt=0, description="re-publish the pending tick (and its inputs) this often while waiting"
    )
    episode_align_s: float = Field(
        default=1.0, ge=0, description="a new episode (SimReset) starts at the next multiple of this (0 = at once)"
    )
    scene_status_hz: float = Field(default=2.0, gt=0, le=100, description="SceneStatus publish rate (sim time)")
    realtime_max_lag_s: float = Field(
        default=0.1, gt=0, description="wall mode: if the sim falls this far behind the wall clock, skip ahead"
    )
    realtime_drop_busy_captures: bool = Field(
        default=True,
        description="wall mode: a camera capture that comes due while the render thread is still rendering the "
        "previous one is dropped (counted captures_dropped_<camera>; its seq is skipped, as a camera's frame counter "
        "runs on) instead of queueing renders that hold physics back until sim time slips; lockstep never drops",
    )
    cache_dir: str | None = Field(
        default=None, description="decimated-mesh cache (None = <tmp>/hommi-sim-cache); never inside ../shared"
    )

    @field_validator("scene")
    @classmethod
    def _scene(cls, v: str) -> str:
        if v not in SCENES:
            raise ValueError(f"unknown scene {v!r}; valid: {options(SCENES)}")
        return v

    @model_validator(mode="after")
    def _timing(self) -> SimConfig:
        ratio = self.control_dt / self.physics_dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ValueError(f"control_dt {self.control_dt} must be a whole multiple of physics_dt {self.physics_dt}")
        if self.state_every * self.control_dt > 0.01 + 1e-12:
            raise ValueError(
                f"state rate {1 / (self.state_every * self.control_dt):.1f} Hz is below 100 Hz "
                f"(state_every={self.state_every}, control_dt={self.control_dt})"
            )
        if self.floor != "textured" and self.render_profile != "light":
            raise ValueError(f"floor {self.floor!r} needs render_profile 'light' (full renders the model as is)")
        for p in self.lockstep_participants:
            if not p or not all(c.islower() or c.isdigit() or c == "_" for c in p):
                raise ValueError(f"lockstep participant {p!r} must match [a-z0-9_]+")
        return self

    @property
    def substeps(self) -> int:
        return round(self.control_dt / self.physics_dt)

    @property
    def control_dt_ns(self) -> int:
        return round(self.control_dt * 1e9)
