"""Training configs (pydantic, no torch): the paper's recipe where it gives numbers, the authors' code elsewhere.

==========================  ===============  ================================================================
field                       default          source
==========================  ===============  ================================================================
lr / encoder_lr             7.5e-5 / 7.5e-6  paper (diffusion model / vision backbone)
weight_decay, betas         1e-6, .95/.999   paper
epochs                      500              paper (the authors' yaml says 1000)
lr schedule                 cosine           paper; warm-up 50 optimizer steps: the authors (UMI: 2000)
input_perturbation          0.1              paper (DDPM-IP: the target stays the clean noise, as UMI)
n_noise_samples             8                paper
EMA                         0.75 / 1 / .9999 the authors / UMI ``EMAModel``
batch_size                  16 per GPU       the authors (README: 8 GPUs x grad-accum 4)
grad_clip_norm              5.0              the authors (``umi_policy_dit.yaml``)
lr x world size             off              the authors scale lr by #GPUs; the paper states the lr: kept
query stride, val split     8 steps, 5 %     the authors (``SamplerConfig``)
augmentation                see AugmentConfig the authors
==========================  ===============  ================================================================
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from hommi.data.sampler import SamplerConfig


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class AugmentConfig(_Frozen):
    """Train-time image augmentation (the eval crop is ``WristConfig.eval_crop``: it shapes served inputs)."""

    enabled: bool = True
    wrist_center_crop: float = Field(default=0.8, gt=0, le=1, description="wrists: CenterCrop ratio")
    wrist_random_crop: float = Field(default=0.95, gt=0, le=1, description="wrists: then RandomCrop ratio")
    color_jitter: tuple[float, float, float, float] = Field(
        default=(0.3, 0.4, 0.5, 0.08), description="ColorJitter (brightness, contrast, saturation, hue), all cameras"
    )


class TrainConfig(_Frozen):
    """Options of the training loop (see the module docstring for where each default comes from)."""

    input_perturbation: float = Field(
        default=0.1,
        ge=0,
        description="DDPM-IP: the network input is noised with noise + p * randn, the target stays the "
        "un-perturbed noise",
    )
    n_noise_samples: int = Field(
        default=8, gt=0, description="diffusion noise samples per observation (the encoder runs once)"
    )
    lr: float = Field(default=7.5e-5, gt=0, description="AdamW lr of everything except the vision backbone")
    encoder_lr: float = Field(default=7.5e-6, gt=0, description="AdamW lr of the DINOv3 backbone")
    weight_decay: float = Field(default=1e-6, ge=0)
    betas: tuple[float, float] = (0.95, 0.999)
    epochs: int = Field(default=500, gt=0)
    lr_warmup_steps: int = Field(default=50, ge=0, description="linear warm-up (optimizer steps) before the cosine")
    lr_schedule: Literal["cosine", "constant"] = "cosine"
    scale_lr_with_world_size: bool = Field(default=False, description="multiply both lrs by the number of ranks")
    ema_power: float = Field(default=0.75, gt=0, description="EMA decay = 1 - (1 + step / inv_gamma)^-power")
    ema_inv_gamma: float = Field(default=1.0, gt=0)
    ema_max_decay: float = Field(default=0.9999, gt=0, le=1)
    batch_size: int = Field(default=16, gt=0, description="samples per rank per micro-batch")
    grad_accum_steps: int = Field(default=1, gt=0, description="micro-batches per optimizer step")
    grad_clip_norm: float | None = Field(default=5.0, gt=0, description="global gradient-norm clip (None: off)")
    precision: Literal["auto", "bf16", "fp32"] = Field(default="auto", description="auto: bf16 autocast on CUDA")
    num_workers: int = Field(default=4, ge=0, description="loader worker processes per rank")
    seed: int = Field(default=0, description="model init, noise and augmentation RNG (rank r uses seed + r)")
    val_every_epochs: int = Field(default=10, gt=0)
    val_sample_batches: int = Field(default=4, ge=0, description="validation batches DDIM-sampled (action error)")
    checkpoint_every_epochs: int = Field(default=10, gt=0, description="'latest' checkpoint cadence")
    log_every_steps: int = Field(default=10, gt=0)
    max_steps: int | None = Field(default=None, gt=0, description="stop after this many optimizer steps")
    augment: AugmentConfig = Field(default_factory=AugmentConfig)
    sampler: SamplerConfig = Field(default_factory=SamplerConfig)


__all__ = ["AugmentConfig", "TrainConfig"]
