"""``HommiPolicy``: the observation encoder, the DiT denoiser, the normalizer and the DDIM schedule.

Training (the later issue calls exactly this)::

    policy = HommiPolicy(cfg.model, NormalizerStats.fit_samples(train_batch_np, cfg.model), train=cfg.train)
    batch = batch_to_tensors(collate(samples), device)    # representation.make_training_sample per sample
    loss = policy.compute_loss(batch)                     # DDPM loss, input perturbation, k noise samples
    optimizer = torch.optim.AdamW(policy.optimizer_groups(), betas=cfg.train.betas)

Inference: ``policy.sample(obs_tensors, noise)`` -> model-frame actions (B, T_p, D_a), not normalised.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from hommi.config import ModelConfig, TrainConfig
from hommi.model.augment import ImageAugment
from hommi.model.ddim import DDIMSchedule
from hommi.model.dit import DiT
from hommi.model.normalizer import Normalizer, NormalizerStats
from hommi.model.obs_encoder import ObservationEncoder
from hommi.representation.model_layout import action_layout, proprio_layout


def batch_to_tensors(batch: Mapping[str, np.ndarray], device: torch.device | str = "cpu") -> dict[str, torch.Tensor]:
    """numpy batch -> tensors on ``device`` (uint8 images stay uint8; float64 becomes float32)."""
    out = {}
    for k, v in batch.items():
        a = np.ascontiguousarray(v)
        if not a.flags.writeable:  # e.g. arrays decoded from the wire
            a = a.copy()
        t = torch.from_numpy(a)
        if t.dtype == torch.float64:
            t = t.float()
        out[k] = t.to(device, non_blocking=True)
    return out


class HommiPolicy(nn.Module):
    def __init__(
        self,
        cfg: ModelConfig,
        stats: NormalizerStats,
        *,
        train: TrainConfig | None = None,
        load_encoder_weights: bool = True,
    ) -> None:
        super().__init__()
        stats.check(cfg)
        self.cfg = cfg
        self.train_cfg = train or TrainConfig()
        self.action_dim = action_layout(cfg.action_space).dim
        self.proprio_dim = proprio_layout(cfg.proprio_has_head_pose).dim
        self.normalizer = Normalizer(stats)
        self.obs_encoder = ObservationEncoder(cfg, load_encoder_weights=load_encoder_weights)
        self.denoiser = DiT(self.action_dim, cfg.action_horizon, self.obs_encoder.output_dim, cfg.dit)
        self.schedule = DDIMSchedule(cfg.diffusion)
        self.augment = ImageAugment(cfg, self.train_cfg.augment)

    # ------------------------------------------------------------------------------------------ shared

    def encode(self, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """Global condition (B, C) from batched model inputs (``representation`` keys). Images go through
        ``augment`` first: random crops and colour jitter in ``train()`` mode, the wrist eval crop in
        ``eval()`` mode (serving)."""
        proprio = self.normalizer.normalize(obs["proprio"], "proprio")
        return self.obs_encoder(self.augment(obs), proprio)

    # ------------------------------------------------------------------------------------------ training

    def compute_loss(
        self,
        batch: Mapping[str, torch.Tensor],
        *,
        generator: torch.Generator | None = None,
        input_perturbation: float | None = None,
        n_noise_samples: int | None = None,
    ) -> torch.Tensor:
        """DDPM epsilon-prediction MSE of a batch (model inputs + ``action`` (B, T_p, D_a), not normalised).

        The encoder runs once; condition and targets are repeated ``n_noise_samples`` times (UMI's
        ``train_diffusion_n_samples``). With ``input_perturbation`` p > 0 the network sees x_t built from
        ``noise + p * randn`` while the target stays ``noise`` (DDPM-IP). Defaults come from ``train``.
        """
        p = self.train_cfg.input_perturbation if input_perturbation is None else input_perturbation
        k = self.train_cfg.n_noise_samples if n_noise_samples is None else n_noise_samples
        x0 = self.normalizer.normalize(batch["action"], "action")
        cond = self.encode(batch)
        if k > 1:
            x0 = x0.repeat_interleave(k, dim=0)
            cond = cond.repeat_interleave(k, dim=0)
        dev = x0.device
        noise = torch.randn(x0.shape, generator=generator, device=dev)
        t = torch.randint(0, self.schedule.num_train_timesteps, (x0.shape[0],), generator=generator, device=dev)
        noise_in = noise + p * torch.randn(x0.shape, generator=generator, device=dev) if p > 0 else noise
        x_t = self.schedule.add_noise(x0, noise_in, t)
        pred = self.denoiser(x_t, t.float(), cond)
        return F.mse_loss(pred.float(), noise)

    def optimizer_groups(self) -> list[dict[str, Any]]:
        """AdamW parameter groups: the vision backbone at ``encoder_lr``, the rest at ``lr``; no weight decay
        on biases, norms, embeddings and learned tokens (1-D parameters and position / register tokens)."""
        tc = self.train_cfg
        groups: dict[tuple[bool, bool], list[nn.Parameter]] = {}
        for name, prm in self.named_parameters():
            if not prm.requires_grad:
                continue
            backbone = name.startswith("obs_encoder.image_encoder.")
            no_decay = prm.ndim <= 1 or name.endswith(("pos_embed", "cls_token", "reg_token", "queries"))
            groups.setdefault((backbone, no_decay), []).append(prm)
        return [
            {
                "params": ps,
                "lr": tc.encoder_lr if bb else tc.lr,
                "weight_decay": 0.0 if nd else tc.weight_decay,
            }
            for (bb, nd), ps in sorted(groups.items())
        ]

    # ------------------------------------------------------------------------------------------ inference

    def denoise(self, cond: torch.Tensor, noise: torch.Tensor, num_inference_steps: int | None = None) -> torch.Tensor:
        """Normalised actions (B, T_p, D_a) by DDIM from ``noise`` given the condition."""
        return self.schedule.sample(lambda x, t: self.denoiser(x, t, cond), noise, num_inference_steps)

    def sample(
        self, obs: Mapping[str, torch.Tensor], noise: torch.Tensor, num_inference_steps: int | None = None
    ) -> torch.Tensor:
        """Model-frame actions (B, T_p, D_a), float32, not normalised."""
        x = self.denoise(self.encode(obs), noise, num_inference_steps)
        return self.normalizer.unnormalize(x, "action")

    def noise_shape(self, batch_size: int = 1) -> tuple[int, int, int]:
        return (batch_size, self.cfg.action_horizon, self.action_dim)


__all__ = ["HommiPolicy", "batch_to_tensors"]
