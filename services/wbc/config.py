"""Configuration of the whole-body controller: the paper's IK weights as named presets, limits, safety.

The weights of the paper's Table "Whole-body IK parameters" live in ``services/wbc/presets/<preset>.yaml``.
``WbcConfig(preset="delivery")`` starts from that file; any field given explicitly (file, ``--set``,
environment) wins over the preset, e.g. ``--set weights.w_p=5000``.

Units: metres, radians, seconds. Weights are mink task costs (the per-row multiplier of each task residual,
as in the authors' implementation), not squared weights.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from common.config import ServiceConfig, deep_merge, read_yaml
from common.errors import ConfigError, options
from common.robot_model import (
    BASE_MAX_ANGULAR_ACC,
    BASE_MAX_ANGULAR_VELOCITY,
    BASE_MAX_LINEAR_ACC,
    BASE_MAX_LINEAR_VELOCITY,
    BODY_JOINTS,
    JOINT_VELOCITY_LIMITS,
    NECK_LIMITS,
)

PRESET_DIR = Path(__file__).resolve().parent / "presets"
PRESETS = ("laundry", "delivery", "tablescape")
Preset = Literal["laundry", "delivery", "tablescape"]

#: The torso and arm entries of ``common.robot_model.JOINT_VELOCITY_LIMITS`` (rad/s, vendor URDF); the IK uses
#: ``velocity_scale`` times these.
RBY1_JOINT_VELOCITY_LIMITS: dict[str, float] = {j: JOINT_VELOCITY_LIMITS[j] for j in BODY_JOINTS}


class IkWeights(BaseModel):
    """The QP's task weights and the CoM-over-base bound (paper Table "Whole-body IK parameters")."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    w_p: float = Field(ge=0, description="end-effector position tracking cost (both TCPs)")
    w_o: float = Field(ge=0, description="end-effector orientation tracking cost (both TCPs)")
    w_nom_torso: float = Field(ge=0, description="nominal-posture cost on the torso joints")
    w_nom_arm: float = Field(ge=0, description="nominal-posture cost on the arm joints")
    w_curr: float = Field(ge=0, description="current-posture (velocity damping) cost on torso and arm joints")
    w_base_pos: float = Field(ge=0, description="current-posture cost on the base translation (x, y)")
    w_base_ori: float = Field(ge=0, description="current-posture cost on the base rotation (yaw)")
    w_com: float = Field(ge=0, description="CoM-over-base cost: torso xy minus base xy tracks r*")
    b_xy: tuple[float, float] = Field(description="CoM-over-base bound (b_x, b_y) in metres, base frame")

    @field_validator("b_xy")
    @classmethod
    def _positive_bound(cls, v: tuple[float, float]) -> tuple[float, float]:
        if min(v) <= 0:
            raise ValueError(f"b_xy must be > 0 on both axes, got {v}")
        return v


class NeckConfig(BaseModel):
    """The separate look-at controller of the 2-DoF neck (head_0 yaw, head_1 pitch)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    head_0_range: tuple[float, float] = Field(
        default=NECK_LIMITS["head_0"],
        description="yaw limits (rad; default the SDK's, common.robot_model); intersected with the model's range",
    )
    head_1_range: tuple[float, float] = Field(
        default=NECK_LIMITS["head_1"],
        description="pitch limits (rad, positive looks down); intersected with the model's range",
    )
    max_velocity: tuple[float, float] = Field(
        default=(JOINT_VELOCITY_LIMITS["head_0"], JOINT_VELOCITY_LIMITS["head_1"]),
        description="(yaw, pitch) speed limits (rad/s) before velocity_scale",
    )

    aim_from_camera: bool = Field(
        default=True,
        description="aim the gaze from the head camera's optical centre (common.robot_model.HEAD_CAMERA_POS, "
        "HEAD_CAMERA_PITCH_DEG); False = from the neck pivot",
    )

    @field_validator("head_0_range", "head_1_range")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[0] >= v[1]:
            raise ValueError(f"range must be (low, high) with low < high, got {v}")
        return v

    @field_validator("max_velocity")
    @classmethod
    def _positive(cls, v: tuple[float, float]) -> tuple[float, float]:
        if min(v) <= 0:
            raise ValueError(f"max_velocity must be > 0, got {v}")
        return v


class CollisionConfig(BaseModel):
    """Self-collision avoidance on the capsule/box proxies (``services.wbc.collision_proxies``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = True
    d_safe: float = Field(default=0.01, ge=0, description="minimum separation kept between proxies (m)")
    d_inf: float = Field(default=0.02, gt=0, description="influence distance: pairs closer than this are active")
    gain: float = Field(default=0.85, gt=0, le=1, description="fraction of the gap to d_safe closable per tick")
    recovery: float = Field(
        default=0.2,
        ge=0,
        lt=1,
        description="a pair inside d_safe (start in collision, arms that overshot on a physical robot) must "
        "separate by this fraction of its intrusion per tick (at most this fraction of d_safe); 0 = only no "
        "further approach. Dropped for a tick when it makes the QP infeasible",
    )

    @model_validator(mode="after")
    def _order(self) -> CollisionConfig:
        if self.d_inf <= self.d_safe:
            raise ValueError(f"d_inf ({self.d_inf}) must be larger than d_safe ({self.d_safe})")
        return self


class HeadTaskConfig(BaseModel):
    """6-DoF head tracking inside the IK (the paper's rgb_only baseline and the authors' controller): with
    ``enabled`` the IK model keeps the neck joints; a WbcTarget that carries ``head_pose`` is then tracked as an
    SE(3) FrameTask on the head frame with the neck in the QP, instead of the look-at controller (targets without
    it keep the look-at neck). The paper keeps the head out of the IK because 6-DoF head poses are kinematically
    infeasible for a 2-DoF neck and pull the torso and the hands; this mode reproduces that failure."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = Field(default=False, description="keep the neck joints in the IK model and accept head_pose")
    position_cost: float = Field(default=1e4, ge=0, description="head frame position cost (the hands' w_p)")
    orientation_cost: float = Field(default=1e4, ge=0, description="head frame orientation cost (the hands' w_o)")


class TargetStepConfig(BaseModel):
    """Incremental target safety (the authors' 5 cm / 20 deg rule; ``services.wbc.target_step``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mode: Literal["clamp", "reject", "off"] = Field(
        default="clamp",
        description="a hand target farther than the bound from the measured hand pose: 'clamp' it onto the bound, "
        "'reject' the target (the authors), or 'off'",
    )
    max_translation_m: float = Field(default=0.05, gt=0, description="bound on the position step (m)")
    max_rotation_deg: float = Field(default=20.0, gt=0, le=180, description="bound on the rotation step (deg)")


class WbcConfig(ServiceConfig):
    """Whole-body controller: 10 Hz hand-eye targets -> 100 Hz whole-body commands (paper's mink QP)."""

    mjcf: str | None = Field(default=None, description="RB-Y1M MJCF; None = $HOMMI_RBY1_MJCF (common.robot_model)")
    preset: Preset = Field(default="laundry", description=f"IK weight preset, one of {options(PRESETS)}")
    weights: IkWeights = Field(
        default_factory=lambda: IkWeights(**load_preset("laundry")["weights"]),
        description="IK weights; filled from the preset, every field overridable",
    )
    upright: Literal["sum", "fixed"] = Field(
        default="sum",
        description="'sum': torso_1+torso_2+torso_3 velocities sum to zero; 'fixed': each is zero (delivery); "
        "filled from the preset",
    )
    rate_hz: float = Field(default=100.0, gt=0, le=2000, description="IK tick rate")
    solver: Literal["daqp", "proxqp"] = Field(default="daqp", description="QP solver (qpsolvers name)")
    damping: float = Field(default=1e-6, ge=0, description="lambda: global Levenberg-Marquardt damping of the QP")
    ee_gain: float = Field(default=1.0, gt=0, le=1, description="FrameTask gain (1 = dead-beat)")
    posture_gain: float = Field(default=1.0, gt=0, le=1, description="nominal-posture task gain")
    com_gain: float = Field(default=1.0, gt=0, le=1, description="CoM-over-base task gain")
    velocity_scale: float = Field(default=0.9, gt=0, le=1, description="safety factor on every velocity limit")
    joint_velocity_limits: dict[str, float] = Field(
        default_factory=lambda: dict(RBY1_JOINT_VELOCITY_LIMITS),
        description="rad/s per torso/arm joint before velocity_scale (RB-Y1M URDF values)",
    )
    frozen_torso_joints: tuple[str, ...] = Field(
        default=("torso_0", "torso_4", "torso_5"), description="torso joints held at zero velocity (exact)"
    )
    base_max_linear: float = Field(
        default=BASE_MAX_LINEAR_VELOCITY, gt=0, description="base translation speed limit (m/s, base frame)"
    )
    base_linear_shape: Literal["disc", "box"] = Field(
        default="disc",
        description="'disc': |(vx, vy)| <= limit (16-gon inside the disc; what the robot interface clamps); "
        "'box': |vx|, |vy| <= limit each",
    )
    base_max_angular: float = Field(default=BASE_MAX_ANGULAR_VELOCITY, gt=0, description="base |wz| limit (rad/s)")
    base_max_linear_acc: float = Field(
        default=BASE_MAX_LINEAR_ACC,
        gt=0,
        description="base acceleration limit |d(vx, vy)/dt| (m/s^2, base frame): the RB-Y1M base's "
        "(common.robot_model), as the robot interface applies it; every command's base velocity stays within "
        "this x dt of the previous command's (16-gon inside the disc), so it is realisable",
    )
    base_max_angular_acc: float = Field(
        default=BASE_MAX_ANGULAR_ACC,
        gt=0,
        description="base yaw acceleration limit |dwz/dt| (rad/s^2): the RB-Y1M base's (common.robot_model), "
        "applied like base_max_linear_acc",
    )
    config_limit_gain: float = Field(
        default=0.3,
        gt=0,
        le=1,
        description="fraction of the distance to a joint limit closable per tick (mink's and the authors' 0.95 "
        "lets a joint arrive at its limit at full speed, and position servos overshoot it: a target 3 m above the "
        "hand put 34 % of the sim's states past a limit, by up to 14 mrad; 0.3 = a 33 ms exponential approach "
        "the servos follow)",
    )
    joint_limit_margin: float = Field(
        default=0.001,
        ge=0,
        le=0.05,
        description="joint position commands stay this far inside the model's limits (rad): room for the servos' "
        "steady error under load",
    )
    com_limit_gain: float = Field(
        default=0.85, gt=0, le=1, description="fraction of the slack to the CoM bound usable per tick"
    )
    com_recovery_fraction: float = Field(
        default=0.5,
        ge=0,
        lt=1,
        description="outside the CoM bound: required return per tick as a fraction of the reachable step",
    )
    braking_nominal: bool = Field(
        default=True,
        description="compare the nominal posture with the arms' posture once the base has braked to rest at its "
        "acceleration limit (what they must absorb of the base's remaining travel); at rest this is the paper's "
        "C_nominal. False = the paper's cost at every speed (the acceleration-limited base then overshoots)",
    )
    com_offset: tuple[float, float] | None = Field(
        default=None, description="r* (m, base frame); None = the torso offset of the initial pose"
    )
    nominal_posture: dict[str, float] | None = Field(
        default=None, description="q_nom per torso/arm joint (rad); None = the initial pose (paper)"
    )
    target_step: TargetStepConfig = Field(default_factory=TargetStepConfig)
    head_task: HeadTaskConfig = Field(default_factory=HeadTaskConfig)
    collision: CollisionConfig = Field(default_factory=CollisionConfig)
    neck: NeckConfig = Field(default_factory=NeckConfig)
    target_timeout_s: float = Field(
        default=0.3, gt=0, description="watchdog: no fresh target for this long -> hold pose, ramp base to zero"
    )
    target_duration_s: float = Field(
        default=0.1, gt=0, description="duration of targets built by tools (bench, tests, rollouts)"
    )
    resume_ramp_s: float = Field(
        default=0.5,
        ge=0,
        description="after a hold the nominal-posture and CoM-over-base task gains ramp from 0 to posture_gain / "
        "com_gain over this time (s), so a posture or torso offset left by the hold returns gradually instead of "
        "dragging the hands in one tick (the base cannot jump to absorb it); 0 = full gains at once",
    )
    state_timeout_s: float = Field(
        default=0.1, gt=0, description="a state older than this (capture_ns vs tick) -> hold, base brakes to zero"
    )
    hold_base_decel_linear: float | None = Field(
        default=None,
        gt=0,
        description="base deceleration while holding after a watchdog / hold target (m/s^2); None = "
        "base_max_linear_acc, and never above it (other holds stop the base at base_max_linear_acc)",
    )
    hold_base_decel_angular: float | None = Field(
        default=None,
        gt=0,
        description="base yaw deceleration while holding (rad/s^2); None = base_max_angular_acc, never above it",
    )
    output_tolerance: float = Field(default=1e-6, gt=0, description="slack of the output limit check (rad, rad/s, m/s)")
    qp_tolerance: float | None = Field(
        default=None,
        gt=0,
        description="QP primal feasibility tolerance in the QP's per-tick displacement units (rad, m): daqp "
        "primal_tol, proxqp eps_abs; None = 0.1 x output_tolerance x dt, so that a solution the solver accepts "
        "also passes the output check (the solvers' defaults, 1e-6 and 1e-3 per tick, are 1e-4 and 0.1 rad/s "
        "at 100 Hz)",
    )
    stats_window: int = Field(default=2000, ge=10, description="ticks kept for p50/p99 metrics")
    health_every_ticks: int = Field(default=50, ge=1, description="metrics are refreshed every this many ticks")

    @model_validator(mode="before")
    @classmethod
    def _apply_preset(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        name = data.get("preset", "laundry")
        if name not in PRESETS:
            raise ValueError(f"preset {name!r} is unknown; valid: {options(PRESETS)}")
        return deep_merge(load_preset(name), data)

    @model_validator(mode="after")
    def _hold_decel(self) -> WbcConfig:
        for name, decel, acc in (
            ("hold_base_decel_linear", self.hold_base_decel_linear, self.base_max_linear_acc),
            ("hold_base_decel_angular", self.hold_base_decel_angular, self.base_max_angular_acc),
        ):
            if decel is not None and decel > acc:
                raise ValueError(
                    f"{name} ({decel}) exceeds the base's acceleration limit ({acc}): the base could not follow"
                )
        return self

    @field_validator("joint_velocity_limits")
    @classmethod
    def _joint_limits(cls, v: dict[str, float]) -> dict[str, float]:
        unknown = sorted(set(v) - set(BODY_JOINTS))
        if unknown:
            raise ValueError(f"unknown joints {unknown}; valid: {options(BODY_JOINTS)}")
        missing = sorted(set(BODY_JOINTS) - set(v))
        if missing:
            raise ValueError(f"missing velocity limits for {missing}")
        bad = {k: x for k, x in v.items() if not x > 0}
        if bad:
            raise ValueError(f"velocity limits must be > 0, got {bad}")
        return v

    @field_validator("frozen_torso_joints")
    @classmethod
    def _frozen(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        torso = [j for j in BODY_JOINTS if j.startswith("torso_")]
        unknown = [j for j in v if j not in torso]
        if unknown:
            raise ValueError(f"unknown torso joints {unknown}; valid: {options(torso)}")
        return v

    @field_validator("nominal_posture")
    @classmethod
    def _nominal(cls, v: dict[str, float] | None) -> dict[str, float] | None:
        if v is not None:
            unknown = sorted(set(v) - set(BODY_JOINTS))
            if unknown:
                raise ValueError(f"unknown joints {unknown}; valid: {options(BODY_JOINTS)}")
        return v

    @property
    def dt(self) -> float:
        """IK period in seconds."""
        return 1.0 / self.rate_hz

    @property
    def period_ns(self) -> int:
        return round(1e9 / self.rate_hz)

    @property
    def hold_decel(self) -> tuple[float, float]:
        """(linear m/s^2, angular rad/s^2) base deceleration of watchdog / hold-target holds."""
        lin = self.base_max_linear_acc if self.hold_base_decel_linear is None else self.hold_base_decel_linear
        ang = self.base_max_angular_acc if self.hold_base_decel_angular is None else self.hold_base_decel_angular
        return lin, ang

    @property
    def qp_primal_tolerance(self) -> float:
        """The QP's primal feasibility tolerance (per-tick displacement units, see ``qp_tolerance``)."""
        return 0.1 * self.output_tolerance * self.dt if self.qp_tolerance is None else self.qp_tolerance


def load_preset(name: str) -> dict[str, Any]:
    """The preset file's content (``weights`` and ``upright``)."""
    if name not in PRESETS:
        raise ConfigError(f"preset {name!r} is unknown; valid: {options(PRESETS)}")
    return read_yaml(PRESET_DIR / f"{name}.yaml")
