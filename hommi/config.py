"""Policy configs (pydantic v2, frozen) and the named presets.

A ``PolicyConfig`` has four parts:

- ``model``: everything that shapes the network and its inputs / outputs. A checkpoint is refused when its
  ``model`` part differs from the one the backend was configured with (``architecture_dict`` lists what
  counts).
- ``train``: options the training loop reads (input perturbation, noise samples per observation, optimiser).
- ``inference``: options that only change how a trained model is served (neck mode, gaze-hold geometry).
- ``name``: the preset it came from.

Presets (``PRESETS``; ``get_config(name)``):

=================  ==========================================================================================
``hommi``          the paper's policy: wrists (CLS at 224) + 3D head tokens (512, FPS to 512, arm mask),
                   proprioception; 23-D actions with a look-at point; DiT 768 / 10 / 12, DDIM 100 / 16
``tiny``           ``hommi`` with a tiny encoder, pooling and DiT: same code paths, CPU tests in seconds
``wrist_only``     UMI baseline: wrist RGB + proprioception in, gripper poses and widths out (20-D); the
                   backend holds the current gaze for the wire's look-at point
``rgb_only``       UMI+Ego baseline: head RGB as a plain 2D input (CLS at 224), a 6-DoF head pose action
                   instead of the look-at point (29-D); the backend turns the head pose into a look-at point
``head_only``      ``hommi`` without wrist images
``no_active_neck`` ``hommi``'s model (loads ``hommi`` checkpoints) with ``inference.neck = "hold"``: the
                   look-at output is ignored and the backend emits a look-at point that keeps the current gaze
``tiny_<name>``    ``tiny`` versions of the four others, for tests and the end-to-end pipeline
=================  ==========================================================================================
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from common.errors import ConfigError, options
from hommi.training.config import TrainConfig  # moved to the training package; re-exported here

Vec3 = tuple[float, float, float]
PATCH_SIZE = 16  # DINOv3 ViT-*/16


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


# --------------------------------------------------------------------------------------------- model parts


class EncoderConfig(_Frozen):
    """The shared DINOv3 image encoder (timm ``Eva``), fine-tuned and used for every camera."""

    timm_name: str = Field(
        default="vit_base_patch16_dinov3_qkvb",
        description="timm model name; built with pretrained=False (no hub access, ever)",
    )
    overrides: dict[str, int | float] = Field(
        default_factory=dict,
        description="extra timm constructor kwargs that change the architecture (tiny: embed_dim, depth, num_heads)",
    )
    weights: str | None = Field(
        default=None,
        description="local DINOv3 file loaded when a policy is first built (training start): "
        "Meta's .pth layout "
        "or timm's .safetensors. Policy checkpoints carry the fine-tuned encoder, so serving never reads it.",
    )
    rope_rescale_coords: float | None = Field(
        default=None,
        description="timm's train-time RoPE coordinate rescale augmentation (Meta fine-tunes with 2); off: "
        "deterministic training forward passes",
    )
    grad_checkpointing: bool = Field(default=False, description="activation checkpointing of the ViT (training)")
    mean: Vec3 = Field(default=(0.485, 0.456, 0.406), description="RGB mean of the LVD-1689M weights")
    std: Vec3 = Field(default=(0.229, 0.224, 0.225), description="RGB std of the LVD-1689M weights")


class WristConfig(_Frozen):
    """Wrist cameras: each image is one CLS token of the shared encoder."""

    enabled: bool = True
    cameras: tuple[str, str] = ("wrist_left", "wrist_right")
    image_size: int = Field(default=224, gt=0, description="square input size (pixels)")
    eval_crop: float = Field(
        default=0.95,
        gt=0,
        le=1,
        description="evaluation / serving: centre crop of this fraction of the side, resized back (the authors' "
        "eval_image_transforms CenterCrop 0.95); 1 = none",
    )


class HeadConfig(_Frozen):
    """The egocentric head camera.

    ``points3d`` (the paper): the 32x32 patch tokens of the 512x512 image, each concatenated with a sinusoidal
    encoding of its 3D point (pointmap nearest-downsampled to one point per patch, in the latest left-gripper
    frame); invalid points and arm points (behind either gripper) are masked; farthest point sampling keeps
    ``num_tokens``; masked attention pooling gives F_ego. ``rgb2d``: the CLS token of the image, like a wrist.
    ``none``: no head input.
    """

    mode: Literal["points3d", "rgb2d", "none"] = "points3d"
    camera: str = "head"
    image_size: int = Field(default=512, gt=0, description="square input size (pixels)")
    num_tokens: int = Field(default=512, gt=0, description="tokens kept by farthest point sampling (points3d)")
    pe_octaves: int = Field(default=10, gt=0, description="3D encoding: frequencies base * 2^k, k < octaves")
    pe_base_frequency: float = Field(default=1.0, gt=0, description="lowest frequency (rad per metre)")
    pool_queries: int = Field(default=4, gt=0, description="learned queries of the attention pooling")
    pool_dim: int = Field(default=256, gt=0, description="key / value / query width of each pooling query")
    embed_dim: int = Field(default=768, gt=0, description="width of F_ego")
    arm_mask: bool = Field(default=True, description="mask points behind either gripper")
    arm_mask_margin_m: float = Field(
        default=0.13,
        ge=0,
        description="a point is an arm point when it lies more than this far behind either gripper (m). "
        "The paper says z < 0 (margin 0); the authors' code keeps z > -0.13 m (gripper_length, the fingers), "
        "so fingertips and held objects are not masked. Default: the authors' (their code made the results).",
    )
    depth_range_m: tuple[float, float] | None = Field(
        default=(0.1, 4.0),
        description="keep head points whose camera depth is strictly inside (min, max) m; None = no crop. The "
        "paper is silent; the authors crop to (0.1, 4.0) m (depth_range in ego3d_lookat_policy.yaml).",
    )
    gripper_forward_axis: Vec3 = Field(
        default=(0.0, 0.0, -1.0),
        description="the grippers' approach direction in their TCP frame. A point p (in a gripper's frame) "
        "is behind that gripper when p . axis < 0. The paper's gripper frame has +z forward; this robot's "
        "TCP site "
        "(common.robot_model) keeps the arm on +z, so forward is -z.",
    )

    @model_validator(mode="after")
    def _ranges(self) -> HeadConfig:
        if self.depth_range_m is not None and not 0 <= self.depth_range_m[0] < self.depth_range_m[1]:
            raise ValueError(f"head.depth_range_m {self.depth_range_m} must be (min, max) with 0 <= min < max")
        return self

    @property
    def grid(self) -> int:
        """Patches per image side."""
        return self.image_size // PATCH_SIZE

    @property
    def pe_dim(self) -> int:
        return 6 * self.pe_octaves


class ProprioConfig(_Frozen):
    """Proprioception MLP (per observation step)."""

    hidden_dim: int = Field(default=256, gt=0)
    embed_dim: int = Field(default=128, gt=0)


class DiTConfig(_Frozen):
    """The diffusion transformer over the T_p action tokens (adaLN-Zero, RMSNorm, non-causal attention)."""

    dim: int = Field(default=768, gt=0)
    depth: int = Field(default=10, gt=0)
    num_heads: int = Field(default=12, gt=0)
    mlp_ratio: float = Field(default=4.0, gt=0)
    timestep_embed_dim: int = Field(default=256, gt=0, description="sinusoidal timestep features before the MLP")
    norm_eps: float = Field(default=1e-6, gt=0)

    @model_validator(mode="after")
    def _heads(self) -> DiTConfig:
        if self.dim % self.num_heads:
            raise ValueError(f"dit.dim {self.dim} is not divisible by dit.num_heads {self.num_heads}")
        return self


class DiffusionConfig(_Frozen):
    """DDPM training / DDIM sampling; the defaults equal diffusers' ``DDIMScheduler(num_train_timesteps=100,
    beta_schedule='squaredcos_cap_v2', clip_sample=True, set_alpha_to_one=True, steps_offset=0)``, whose
    'leading' spacing gives the timesteps [90, 84, ..., 6, 0] for 16 steps."""

    num_train_timesteps: int = Field(default=100, gt=0)
    num_inference_steps: int = Field(default=16, gt=0, description="DDIM steps (inference only)")
    beta_schedule: Literal["squaredcos_cap_v2"] = "squaredcos_cap_v2"
    timestep_spacing: Literal["leading"] = "leading"
    clip_sample: bool = True
    clip_sample_range: float = Field(default=1.0, gt=0)
    set_alpha_to_one: bool = True
    steps_offset: int = Field(default=0, ge=0)
    prediction_type: Literal["epsilon"] = "epsilon"

    @model_validator(mode="after")
    def _steps(self) -> DiffusionConfig:
        if self.num_inference_steps > self.num_train_timesteps:
            raise ValueError(
                f"diffusion.num_inference_steps {self.num_inference_steps} exceeds num_train_timesteps "
                f"{self.num_train_timesteps}"
            )
        if self.steps_offset + (self.num_inference_steps - 1) * self.step_ratio >= self.num_train_timesteps:
            raise ValueError("diffusion.steps_offset pushes the first DDIM timestep past num_train_timesteps")
        return self

    @property
    def step_ratio(self) -> int:
        return self.num_train_timesteps // self.num_inference_steps


ActionSpace = Literal["look_at", "head_pose", "grippers"]


class ModelConfig(_Frozen):
    """Everything that fixes the network, its inputs and its outputs (compared when a checkpoint loads).

    ``action_space``: ``look_at`` = the paper's 23-D (``common.action_layout``); ``head_pose`` = both gripper
    poses, a 6-DoF head pose (pos + 6D) and widths (29-D), and the head pose also enters proprioception;
    ``grippers`` = both gripper poses and widths (20-D). All in the latest left-gripper frame.
    """

    obs_steps: int = Field(default=2, gt=0, description="T_o")
    action_horizon: int = Field(default=32, gt=0, description="T_p")
    dt_ns: int = Field(default=50_000_000, gt=0, description="action spacing (20 Hz)")
    obs_dt_ns: int = Field(default=50_000_000, gt=0, description="observation step spacing (20 Hz)")
    action_space: ActionSpace = "look_at"
    encoder: EncoderConfig = Field(default_factory=EncoderConfig)
    wrist: WristConfig = Field(default_factory=WristConfig)
    head: HeadConfig = Field(default_factory=HeadConfig)
    proprio: ProprioConfig = Field(default_factory=ProprioConfig)
    dit: DiTConfig = Field(default_factory=DiTConfig)
    diffusion: DiffusionConfig = Field(default_factory=DiffusionConfig)

    @model_validator(mode="after")
    def _consistent(self) -> ModelConfig:
        if not self.wrist.enabled and self.head.mode == "none":
            raise ValueError("the model needs at least one camera: wrist.enabled is false and head.mode is 'none'")
        for name, size in (
            ("wrist.image_size", self.wrist.image_size),
            ("head.image_size", self.head.image_size),
        ):
            if size % PATCH_SIZE:
                raise ValueError(f"{name} {size} is not a multiple of the patch size {PATCH_SIZE}")
        if self.head.mode == "points3d" and self.head.num_tokens > self.head.grid**2:
            raise ValueError(
                f"head.num_tokens {self.head.num_tokens} exceeds the {self.head.grid}x{self.head.grid} patch grid"
            )
        if self.head.mode == "points3d" and self.head.arm_mask:
            ax = self.head.gripper_forward_axis
            if sum(a * a for a in ax) < 1e-12:
                raise ValueError("head.gripper_forward_axis must be a non-zero vector")
        if self.wrist.enabled and self.head.mode != "none" and self.head.camera in self.wrist.cameras:
            raise ValueError(f"head.camera {self.head.camera!r} is also a wrist camera")
        return self

    @property
    def proprio_has_head_pose(self) -> bool:
        return self.action_space == "head_pose"

    @property
    def cameras(self) -> tuple[str, ...]:
        """Camera ids the model reads RGB from (wrists first)."""
        cams = list(self.wrist.cameras) if self.wrist.enabled else []
        if self.head.mode != "none":
            cams.append(self.head.camera)
        return tuple(cams)

    def image_size(self, camera: str) -> int:
        return self.head.image_size if camera == self.head.camera else self.wrist.image_size

    def architecture_dict(self) -> dict[str, Any]:
        """The fields a checkpoint must match: everything except init-, training- and inference-only options
        (``encoder.weights``, ``encoder.grad_checkpointing``, ``encoder.rope_rescale_coords``,
        ``diffusion.num_inference_steps``)."""
        d = self.model_dump(mode="json")
        for k in ("weights", "grad_checkpointing", "rope_rescale_coords"):
            d["encoder"].pop(k)
        d["diffusion"].pop("num_inference_steps")
        return d


# --------------------------------------------------------------------------------------------- inference


class GazeConfig(_Frozen):
    """How the backend produces the wire's look-at point when the model does not predict one.

    Held gaze (``wrist_only``, ``no_active_neck``): the point ``hold_distance_m`` along ``head_forward_axis``
    of the latest ``head_pose``. The WBC's neck controller (``services/wbc/neck.py``) turns the neck-tilt
    link so that its +x axis points from the link origin (= ``head_pose``) at the look-at point, so this point
    holds the neck exactly. ``prefer_head_camera`` uses the head camera's optical axis (+z of
    ``T_odom_camera[head]``) instead when the window has it (off by default: the camera sits off the link
    origin, which adds parallax). A 6-DoF head pose action (``rgb_only``) becomes the point
    ``hold_distance_m`` along ``head_forward_axis`` of each predicted pose.
    """

    hold_distance_m: float = Field(default=1.0, gt=0)
    head_forward_axis: Vec3 = Field(
        default=(1.0, 0.0, 0.0),
        description="viewing direction in the head_pose frame (the neck-tilt link: x forward, z up on the RB-Y1M)",
    )
    prefer_head_camera: bool = False

    @model_validator(mode="after")
    def _axis(self) -> GazeConfig:
        if sum(a * a for a in self.head_forward_axis) < 1e-12:
            raise ValueError("gaze.head_forward_axis must be a non-zero vector")
        return self


class InferenceConfig(_Frozen):
    """Serving-only options (do not affect checkpoint compatibility)."""

    neck: Literal["policy", "hold"] = Field(
        default="policy",
        description="'policy': the predicted look-at point goes to the wire; 'hold': it is ignored and the "
        "wire "
        "gets a look-at point that keeps the current gaze (the w/o Active Neck ablation)",
    )
    gaze: GazeConfig = Field(default_factory=GazeConfig)


class PolicyConfig(_Frozen):
    name: str = "hommi"
    model: ModelConfig = Field(default_factory=ModelConfig)
    train: TrainConfig = Field(default_factory=TrainConfig)
    inference: InferenceConfig = Field(default_factory=InferenceConfig)


# --------------------------------------------------------------------------------------------- presets


def _update(cfg: BaseModel, **changes: Any) -> Any:
    """A copy of ``cfg`` with nested changes (``dict`` values update sub-models), re-validated."""
    data = cfg.model_dump()
    for k, v in changes.items():
        data[k] = _merge(data[k], v) if isinstance(v, dict) and isinstance(data.get(k), dict) else v
    return type(cfg).model_validate(data)


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


TINY_NETWORK: dict[str, Any] = {
    "encoder": {"overrides": {"embed_dim": 32, "depth": 1, "num_heads": 2}},
    "head": {"pe_octaves": 2, "pool_queries": 2, "pool_dim": 16, "embed_dim": 32},
    "proprio": {"hidden_dim": 32, "embed_dim": 16},
    "dit": {"dim": 32, "depth": 2, "num_heads": 2, "timestep_embed_dim": 32},
}


def shrink(cfg: PolicyConfig, name: str | None = None) -> PolicyConfig:
    """``cfg`` with the tiny network sizes (same representation and code paths)."""
    return _update(cfg, name=name or f"tiny_{cfg.name}", model=TINY_NETWORK)


def _presets() -> dict[str, PolicyConfig]:
    hommi = PolicyConfig(name="hommi")
    wrist_only = _update(hommi, name="wrist_only", model={"head": {"mode": "none"}, "action_space": "grippers"})
    rgb_only = _update(
        hommi,
        name="rgb_only",
        model={"head": {"mode": "rgb2d", "image_size": 224}, "action_space": "head_pose"},
    )
    head_only = _update(hommi, name="head_only", model={"wrist": {"enabled": False}})
    no_active_neck = _update(hommi, name="no_active_neck", inference={"neck": "hold"})
    out = {c.name: c for c in (hommi, wrist_only, rgb_only, head_only, no_active_neck)}
    out["tiny"] = shrink(hommi, "tiny")
    for base in (wrist_only, rgb_only, head_only, no_active_neck):
        tiny = shrink(base)
        out[tiny.name] = tiny
    return out


PRESETS: dict[str, PolicyConfig] = _presets()


def get_config(name: str) -> PolicyConfig:
    """A preset by name; ``ConfigError`` lists the valid names."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown HoMMI policy config {name!r}; valid: {options(PRESETS)}") from None


def config_from_json(data: dict[str, Any]) -> PolicyConfig:
    """Validate a config dict (e.g. from a checkpoint's JSON); ``ConfigError`` on any invalid field."""
    try:
        return PolicyConfig.model_validate(data)
    except ValidationError as e:
        raise ConfigError(f"invalid HoMMI policy config: {e}") from e


__all__ = [
    "PATCH_SIZE",
    "PRESETS",
    "ActionSpace",
    "DiTConfig",
    "DiffusionConfig",
    "EncoderConfig",
    "GazeConfig",
    "HeadConfig",
    "InferenceConfig",
    "ModelConfig",
    "PolicyConfig",
    "ProprioConfig",
    "TrainConfig",
    "WristConfig",
    "config_from_json",
    "get_config",
    "shrink",
]
