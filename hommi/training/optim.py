"""AdamW with the policy's parameter groups, and the warm-up + cosine learning-rate schedule."""

from __future__ import annotations

import math

import torch

from hommi.model.policy import HommiPolicy
from hommi.training.config import TrainConfig


def make_optimizer(policy: HommiPolicy, cfg: TrainConfig, *, world_size: int = 1) -> torch.optim.AdamW:
    """AdamW over ``policy.optimizer_groups()`` (backbone at ``encoder_lr``, the rest at ``lr``)."""
    groups = policy.optimizer_groups()
    if cfg.scale_lr_with_world_size and world_size > 1:
        for g in groups:
            g["lr"] *= world_size
    return torch.optim.AdamW(groups, betas=cfg.betas, weight_decay=cfg.weight_decay)


def lr_factor(step: int, total_steps: int, cfg: TrainConfig) -> float:
    """Multiplier of every group's base lr at optimizer step ``step`` (diffusers' cosine-with-warm-up)."""
    warm = cfg.lr_warmup_steps
    if step < warm:
        return (step + 1) / warm
    if cfg.lr_schedule == "constant":
        return 1.0
    progress = (step - warm) / max(1, total_steps - warm)
    return max(0.0, 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress))))


def make_scheduler(opt: torch.optim.Optimizer, total_steps: int, cfg: TrainConfig) -> torch.optim.lr_scheduler.LambdaLR:
    return torch.optim.lr_scheduler.LambdaLR(opt, lambda step: lr_factor(step, total_steps, cfg))


__all__ = ["lr_factor", "make_optimizer", "make_scheduler"]
