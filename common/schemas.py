"""Wire messages (pydantic v2), each with an explicit schema name and version.

Conventions:
- Times are integer nanoseconds on the one robot clock (``common.clock``): ``*_ns`` fields.
- Poses are 7-vectors ``(x, y, z, qw, qx, qy, qz)`` (``common.geometry``). Frames are named in the field:
  ``base_pose`` is the base in odometry, ``T_base_camera`` the camera in the base frame, end-effector
  poses are tool-centre points (TCP) in odometry.
- Cameras use the OpenCV convention: x right, y down, z forward (optical axis).
- Left comes before right everywhere (arrays of two are ``[left, right]``).
- Depth is float32 metres with 0.0 meaning "no measurement"; a pointmap is float32 (H, W, 3) in the camera
  frame with (0, 0, 0) meaning "no point". NaN and inf are rejected on the wire.
"""

from __future__ import annotations

import itertools
import re
from typing import ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from common.action_layout import ACTION_DIM
from common.arrays import Arr, Pose7, Pose7Seq, Vec2, Vec3, VecN

Name = str  # lowercase identifiers used in keys; validated where they enter keys
_ID = re.compile(r"^[a-z0-9_]+$")


class WireModel(BaseModel):
    """A nested, unversioned part of a message."""

    model_config = ConfigDict(frozen=True, extra="forbid", arbitrary_types_allowed=True)


class Message(WireModel):
    """A top-level wire message. ``SCHEMA``/``VERSION`` go into the envelope (``common.codec``)."""

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1


# --------------------------------------------------------------------------------------------- sensors


class Intrinsics(WireModel):
    """Pinhole intrinsics in pixels, at the image's own resolution."""

    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float
    model: Literal["pinhole"] = "pinhole"

    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


CameraEncoding = Literal["rgb8", "depth32f", "xyz32f"]
_ENCODING_LAYOUT: dict[str, tuple[str, int]] = {
    "rgb8": ("uint8", 3),
    "depth32f": ("float32", 2),
    "xyz32f": ("float32", 3),
}


class CameraFrame(Message):
    """One image of one camera stream.

    ``encoding`` fixes the payload: ``rgb8`` = uint8 (H, W, 3); ``depth32f`` = float32 (H, W) metres;
    ``xyz32f`` = float32 (H, W, 3) pointmap in the camera frame. H, W equal the intrinsics' height, width.
    """

    SCHEMA: ClassVar[str] = "CameraFrame"

    camera_id: Name = Field(pattern=r"^[a-z0-9_]+$")
    seq: int = Field(ge=0)
    capture_ns: int = Field(ge=0, description="exposure time on the robot clock")
    receive_ns: int = Field(ge=0, description="time the frame reached the host, robot clock")
    encoding: CameraEncoding
    intrinsics: Intrinsics
    T_base_camera: Pose7 = Field(description="camera pose in the robot base frame at capture time")
    data: Arr("uint8|float32")  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _check_payload(self) -> CameraFrame:
        dtype, ndim = _ENCODING_LAYOUT[self.encoding]
        a = self.data
        if a.dtype != np.dtype(dtype) or a.ndim != ndim:
            raise ValueError(
                f"data: encoding {self.encoding!r} needs {dtype} with {ndim} dims, got {a.dtype} {a.shape}"
            )
        if a.shape[:2] != (self.intrinsics.height, self.intrinsics.width):
            raise ValueError(
                f"data: shape {a.shape} does not match intrinsics {self.intrinsics.height}x{self.intrinsics.width}"
            )
        if ndim == 3 and a.shape[2] != 3:
            raise ValueError(f"data: expected 3 channels, got shape {a.shape}")
        if self.encoding == "depth32f" and a.size and float(a.min()) < 0.0:
            raise ValueError("data: depth must be >= 0 metres (0 = no measurement)")
        return self

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(self.data.shape)

    @property
    def dtype(self) -> str:
        return str(self.data.dtype)


class RobotState(Message):
    """Measured robot state; published by the sim and by the driver with the same content."""

    SCHEMA: ClassVar[str] = "RobotState"

    seq: int = Field(ge=0)
    capture_ns: int = Field(ge=0)
    joint_names: tuple[str, ...]
    q: VecN
    dq: VecN
    base_pose: Pose7 = Field(description="base in odometry")
    base_velocity: Vec3 = Field(description="(vx, vy, wz) in the base frame")
    ee_left: Pose7 = Field(description="left TCP in odometry")
    ee_right: Pose7 = Field(description="right TCP in odometry")
    head_pose: Pose7 = Field(description="head frame (neck tilt link) in odometry")
    gripper_widths: Vec2 = Field(description="[left, right] finger opening in metres")
    mode: Literal["ok", "hold", "fault"] = "ok"

    @model_validator(mode="after")
    def _check_lengths(self) -> RobotState:
        n = len(self.joint_names)
        for f in ("q", "dq"):
            if getattr(self, f).shape != (n,):
                raise ValueError(f"{f}: expected {n} values for {n} joint names, got {getattr(self, f).shape}")
        return self


# --------------------------------------------------------------------------------------------- policy


#: ``PolicyMeta.obs_spec`` entry of a backend that needs ``ObservationWindow.privileged`` (the sim's ground truth).
PRIVILEGED_INPUT = "privileged"


class ObservationWindow(Message):
    """A synchronised observation window (bridge -> policy server), ``T_o`` steps oldest first.

    Images are keyed by camera id. Pointmaps are in their camera's frame; ``T_odom_camera`` gives the camera
    pose in odometry at each step so the backend can move points into any frame.
    """

    SCHEMA: ClassVar[str] = "ObservationWindow"

    client_id: Name = Field(pattern=r"^[a-z0-9_]+$")
    request_id: int = Field(ge=0)
    episode: int = Field(default=0, ge=0, description="the sim's episode (lockstep evaluation); a change resets")
    anchor_ns: int = Field(ge=0, description="latest latency-corrected camera time = timestamps_ns[-1]")
    deadline_ns: int = Field(
        ge=0,
        description="after this robot time every action of the reply would be stale; the server only uses "
        "deadline_ns - anchor_ns as a budget (it never compares clocks)",
    )
    dt_ns: int = Field(gt=0)
    timestamps_ns: Arr("int64", (None,))  # type: ignore[valid-type]
    rgb: dict[Name, Arr("uint8", (None, None, None, 3))]  # type: ignore[valid-type]
    pointmaps: dict[Name, Arr("float32", (None, None, None, 3))] = Field(default_factory=dict)  # type: ignore[valid-type]
    T_odom_camera: dict[Name, Pose7Seq] = Field(default_factory=dict)
    capture_ns: dict[Name, Arr("int64", (None,))] = Field(default_factory=dict)  # type: ignore[valid-type]
    ee_left: Pose7Seq
    ee_right: Pose7Seq
    gripper_widths: Arr("float64", (None, 2))  # type: ignore[valid-type]
    base_pose: Pose7Seq
    head_pose: Pose7Seq
    frame_refs: dict[str, Arr("int64", (None,))] = Field(  # type: ignore[valid-type]
        default_factory=dict,
        description="streamed inputs: input name ('rgb/<cam>', 'pointmap/<cam>') -> the seq of the PolicyFrame at "
        "each step (streamed on policy/frames/<client>/...); such an input is not in rgb/pointmaps, the server "
        "fills it in before the backend sees the window",
    )
    privileged: list[SceneObjects] = Field(
        default_factory=list,
        description="sim only, when the bridge is configured for it: the SceneObjects nearest each step",
    )

    @model_validator(mode="after")
    def _check_steps(self) -> ObservationWindow:
        ts = self.timestamps_ns.tolist()  # a few steps: plain Python beats numpy calls here (every request)
        t = len(ts)
        if t < 1:
            raise ValueError("timestamps_ns: at least one step is required")
        if any(b <= a for a, b in itertools.pairwise(ts)):
            raise ValueError("timestamps_ns: must be strictly increasing")
        if ts[-1] != self.anchor_ns:
            raise ValueError("anchor_ns: must equal timestamps_ns[-1]")
        for name in ("ee_left", "ee_right", "gripper_widths", "base_pose", "head_pose"):
            if getattr(self, name).shape[0] != t:
                raise ValueError(f"{name}: expected {t} steps, got {getattr(self, name).shape[0]}")
        for group in ("rgb", "pointmaps", "T_odom_camera", "capture_ns"):
            for cam, a in getattr(self, group).items():
                if a.shape[0] != t:
                    raise ValueError(f"{group}.{cam}: expected {t} steps, got {a.shape[0]}")
        for name, seqs in self.frame_refs.items():
            kind, _, cam = name.partition("/")
            if kind not in ("rgb", "pointmap") or not _ID.match(cam):
                raise ValueError(f"frame_refs: {name!r} is not 'rgb/<camera>' or 'pointmap/<camera>'")
            if seqs.shape[0] != t or min(seqs.tolist()) < 0:
                raise ValueError(f"frame_refs.{name}: expected {t} seqs >= 0, got {seqs.tolist()}")
            if cam in (self.rgb if kind == "rgb" else self.pointmaps):
                raise ValueError(f"frame_refs.{name}: the input is also inline")
            if kind == "pointmap" and cam not in self.T_odom_camera:
                raise ValueError(f"T_odom_camera: missing pose for pointmap camera {cam!r}")
        for cam in self.pointmaps:
            if cam not in self.T_odom_camera:
                raise ValueError(f"T_odom_camera: missing pose for pointmap camera {cam!r}")
        if self.privileged and len(self.privileged) != t:
            raise ValueError(f"privileged: expected {t} steps (or none), got {len(self.privileged)}")
        return self

    @property
    def steps(self) -> int:
        return int(self.timestamps_ns.shape[0])


PolicyFrameEncoding = Literal["rgb8", "jpeg", "xyz32f"]


class PolicyFrame(Message):
    """One policy input at one capture (bridge -> policy server, ``policy/frames/<client>/<kind>/<cam>``), already
    resized to the policy's ``obs_spec``, streamed as it arrives so that a request only names it
    (``ObservationWindow.frame_refs``). ``seq`` is the camera frame's seq, ``t_ns`` its latency-corrected time
    (the bridge's window time for that frame).

    ``encoding``: ``rgb8`` = uint8 (H, W, 3); ``jpeg`` = uint8 (N,) the JPEG file bytes of an (H, W, 3) RGB image
    (slow links; lossy); ``xyz32f`` = float32 (h, w, 3) camera-frame points.
    """

    SCHEMA: ClassVar[str] = "PolicyFrame"

    client_id: Name = Field(pattern=r"^[a-z0-9_]+$")
    input: str = Field(pattern=r"^(rgb|pointmap)/[a-z0-9_]+$")
    seq: int = Field(ge=0)
    t_ns: int = Field(ge=0)
    encoding: PolicyFrameEncoding
    data: Arr("uint8|float32")  # type: ignore[valid-type]

    @model_validator(mode="after")
    def _check_payload(self) -> PolicyFrame:
        a = self.data
        kind = self.input.partition("/")[0]
        want = {"rgb8": ("rgb", "uint8", 3), "jpeg": ("rgb", "uint8", 1), "xyz32f": ("pointmap", "float32", 3)}
        k, dtype, ndim = want[self.encoding]
        if kind != k:
            raise ValueError(f"encoding: {self.encoding!r} does not carry a {kind!r} input")
        if a.dtype != np.dtype(dtype) or a.ndim != ndim or (ndim == 3 and a.shape[2] != 3) or a.size == 0:
            raise ValueError(
                f"data: encoding {self.encoding!r} needs {dtype} with {ndim} dims, got {a.dtype} {a.shape}"
            )
        return self

    @property
    def camera_id(self) -> str:
        return self.input.partition("/")[2]


class ActionChunk(Message):
    """Timestamped actions (policy server -> bridge), in the robot's odometry frame.

    ``actions[i]`` is due at ``anchor_ns + (i + 1) * dt_ns`` (``times_ns``); the layout of the last axis is
    ``common.action_layout``. ``timings_ms`` holds server-side stage timings (queue, decode, infer, encode).
    """

    SCHEMA: ClassVar[str] = "ActionChunk"

    client_id: Name = Field(pattern=r"^[a-z0-9_]+$")
    request_id: int = Field(ge=0)
    model_id: str
    anchor_ns: int = Field(ge=0)
    dt_ns: int = Field(gt=0)
    actions: Arr("float64", (None, ACTION_DIM))  # type: ignore[valid-type]
    head_pose: Pose7Seq | None = Field(
        default=None,
        description="6-DoF head poses (odometry frame) due with the actions, from a policy whose metadata says "
        "head_pose (the rgb_only baseline): a WBC in head-pose mode tracks them instead of the look-at point",
    )
    timings_ms: dict[str, float] = Field(default_factory=dict)
    status: Literal["ok", "error", "expired", "missing_frames"] = Field(
        default="ok",
        description="missing_frames: a frame the request named never reached the server (the bridge "
        "then sends its frames inline for a while)",
    )
    error: str = ""

    @model_validator(mode="after")
    def _check_actions(self) -> ActionChunk:
        if self.status == "ok" and self.actions.shape[0] < 1:
            raise ValueError("actions: at least one action is required when status is 'ok'")
        if self.head_pose is not None and self.head_pose.shape[0] != self.actions.shape[0]:
            raise ValueError(f"head_pose: expected {self.actions.shape[0]} poses, got {self.head_pose.shape[0]}")
        return self

    def times_ns(self) -> np.ndarray:
        return self.anchor_ns + (np.arange(1, self.actions.shape[0] + 1, dtype=np.int64) * self.dt_ns)


class PolicyMeta(Message):
    """What a policy server serves."""

    SCHEMA: ClassVar[str] = "PolicyMeta"

    model_id: str
    backend: str
    dt_ns: int = Field(gt=0)
    obs_steps: int = Field(gt=0)
    action_horizon: int = Field(gt=0)
    action_dim: int = ACTION_DIM
    obs_spec: dict[str, list[int]] = Field(default_factory=dict, description="input name -> per-step shape")
    head_pose: bool = Field(default=False, description="every chunk carries ActionChunk.head_pose")
    ready: bool = False


# --------------------------------------------------------------------------------------------- control


class WbcTarget(Message):
    """A hand-eye target (bridge -> WBC): reach these poses over ``duration_ns`` from ``start_ns``."""

    SCHEMA: ClassVar[str] = "WbcTarget"

    seq: int = Field(ge=0)
    start_ns: int = Field(ge=0)
    duration_ns: int = Field(gt=0)
    ee_left: Pose7 = Field(description="left TCP target in odometry")
    ee_right: Pose7 = Field(description="right TCP target in odometry")
    look_at: Vec3 = Field(description="gaze point in odometry")
    head_pose: Pose7 | None = Field(
        default=None,
        description="6-DoF head target in odometry (rgb_only baseline; a WBC in head-pose mode tracks it with the "
        "whole body instead of pointing the neck at look_at)",
    )
    gripper_widths: Vec2
    hold: bool = False
    hold_reason: str = ""
    head_pose: Pose7 | None = Field(
        default=None,
        description="optional 6-DoF head frame target (neck-tilt link, odometry): the WBC then tracks it as an "
        "SE(3) task with the neck in the IK instead of the look-at controller (the paper's rgb_only baseline)",
    )


class RobotCommand(Message):
    """A whole-body command (WBC -> sim or driver); the same schema for both."""

    SCHEMA: ClassVar[str] = "RobotCommand"

    seq: int = Field(ge=0)
    stamp_ns: int = Field(ge=0)
    joint_names: tuple[str, ...]
    q: VecN = Field(description="joint position targets (torso, arms, neck)")
    dq: VecN = Field(description="joint velocity feed-forward (rad/s)")
    base_velocity: Vec3 = Field(description="(vx, vy, wz) in the base frame")
    gripper_widths: Vec2
    mode: Literal["track", "hold"] = "track"

    @model_validator(mode="after")
    def _check_lengths(self) -> RobotCommand:
        n = len(self.joint_names)
        for f in ("q", "dq"):
            if getattr(self, f).shape != (n,):
                raise ValueError(f"{f}: expected {n} values for {n} joint names, got {getattr(self, f).shape}")
        return self


# --------------------------------------------------------------------------------------------- runtime


class Clock(Message):
    """Lockstep sim time. ``seqs`` maps each stream key published before this tick to its last seq. ``episode``
    counts the sim's resets (``SimReset``): a participant that sees it change starts its own episode afresh."""

    SCHEMA: ClassVar[str] = "Clock"

    t_ns: int = Field(ge=0)
    step: int = Field(ge=0)
    seqs: dict[str, int] = Field(default_factory=dict)
    episode: int = Field(default=0, ge=0)


class ClockAck(Message):
    """A lockstep participant finished its work for tick ``step``. ``seqs`` holds the last seq it has published
    on each of its keys; the sim passes them on in the next ``Clock``, so a participant that consumes another's
    output (the WBC the bridge's targets) waits for exactly what was published before that tick."""

    SCHEMA: ClassVar[str] = "ClockAck"

    service: Name
    t_ns: int = Field(ge=0)
    step: int = Field(ge=0)
    seqs: dict[str, int] = Field(default_factory=dict)


class StreamHealth(WireModel):
    key: str = ""
    schema_name: str = ""
    received: int = 0
    dropped: int = 0
    rejected: int = 0
    last_age_ms: float | None = None


class Health(Message):
    """Answer of a service's health queryable."""

    SCHEMA: ClassVar[str] = "Health"

    service: Name
    state: Literal["starting", "ready", "holding", "fault", "stopping"]
    uptime_s: float
    t_ns: int = Field(ge=0)
    streams: dict[str, StreamHealth] = Field(default_factory=dict)
    counters: dict[str, int] = Field(default_factory=dict)
    metrics: dict[str, float] = Field(default_factory=dict)
    errors: list[str] = Field(default_factory=list)


class SceneGeom(WireModel):
    """One primitive shape of a scene body, in that body's frame (MuJoCo ``geom_size`` semantics)."""

    body: Name
    kind: Literal["box", "sphere", "capsule", "ellipsoid", "cylinder"]
    size: Vec3 = Field(
        description="box, ellipsoid: half sizes; sphere: (radius, 0, 0); capsule, cylinder: (radius, half length, 0) "
        "(m)"
    )
    pose: Pose7 = Field(description="the shape in its body's frame")
    rgba: Arr("float64", (4,)) = Field(description="colour, 0..1")  # type: ignore[valid-type]


class SceneStatus(Message):
    """The sim's task scene and its success predicate; ``geoms`` and ``bodies`` let a viewer draw the scene."""

    SCHEMA: ClassVar[str] = "SceneStatus"

    scene: str
    seed: int
    t_ns: int = Field(ge=0)
    success: bool
    detail: dict[str, float] = Field(default_factory=dict)
    geoms: list[SceneGeom] = Field(default_factory=list, description="the scene's shapes (static, in body frames)")
    bodies: dict[Name, Pose7] = Field(
        default_factory=dict, description="pose in odometry of every body in ``geoms`` at ``t_ns`` ('world' too)"
    )


class SceneSnapshot(WireModel):
    """Ground truth of a sim scene: poses (odometry frame) of furniture, objects and the robot's own frames
    (``tasks.scene_state.ROBOT_FRAMES``), object joints (rad or m) and object speeds (m/s), by name."""

    poses: dict[Name, Pose7] = Field(default_factory=dict)
    joints: dict[Name, float] = Field(default_factory=dict)
    speeds: dict[Name, float] = Field(default_factory=dict)


class SceneObjects(Message):
    """Privileged sim state, published with every robot state on the sim-only key ``sim/objects`` (a driver
    never publishes it): the scene's state now, as it was at the episode's start, the success predicate and the
    robot's contacts. For the expert backend (through ``ObservationWindow.privileged``) and evaluation."""

    SCHEMA: ClassVar[str] = "SceneObjects"

    seq: int = Field(ge=0)
    capture_ns: int = Field(ge=0)
    scene: str
    seed: int = Field(ge=0)
    episode: int = Field(ge=0)
    episode_start_ns: int = Field(ge=0, description="robot time of the episode's first step")
    state: SceneSnapshot
    initial: SceneSnapshot = Field(description="the scene at episode_start_ns")
    success: bool
    detail: dict[str, float] = Field(default_factory=dict)
    collisions: int = Field(ge=0, description="robot-furniture contacts begun this episode")
    collision_steps: int = Field(ge=0, description="control steps with a robot-furniture contact this episode")
    furniture_contact: bool = Field(description="the robot touched furniture during the last control step")
    object_contact: bool = Field(description="the robot touched a manipulated object during the last step")


class SimReset(Message):
    """Start a new episode (evaluation -> sim, key ``sim/reset``): fresh layout from ``seed``, robot at its start
    posture. The sim applies it between two steps; its next ``Clock`` carries ``episode``."""

    SCHEMA: ClassVar[str] = "SimReset"

    episode: int = Field(gt=0, description="must exceed the sim's current episode")
    seed: int = Field(ge=0)


ALL_MESSAGES: tuple[type[Message], ...] = (
    CameraFrame,
    RobotState,
    ObservationWindow,
    PolicyFrame,
    ActionChunk,
    PolicyMeta,
    WbcTarget,
    RobotCommand,
    Clock,
    ClockAck,
    Health,
    SceneStatus,
    SceneObjects,
    SimReset,
)
SCHEMAS: dict[str, type[Message]] = {m.SCHEMA: m for m in ALL_MESSAGES}
ObservationWindow.model_rebuild()  # ``privileged`` names SceneObjects, defined below it
