"""Exponential moving average of a model's weights (Diffusion Policy / UMI ``EMAModel`` schedule).

``decay = clamp(1 - (1 + step / inv_gamma)^-power, 0, max_decay)``; buffers are copied. The averaged copy is
what gets evaluated and deployed (saved as ``ema.safetensors`` in the checkpoint).
"""

from __future__ import annotations

import copy

import torch
from torch import nn

from hommi.config import TrainConfig


class Ema:
    def __init__(self, model: nn.Module, cfg: TrainConfig | None = None) -> None:
        cfg = cfg or TrainConfig()
        self.power = cfg.ema_power
        self.inv_gamma = cfg.ema_inv_gamma
        self.max_decay = cfg.ema_max_decay
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.step = 0

    def decay(self) -> float:
        value = 1 - (1 + self.step / self.inv_gamma) ** -self.power
        return float(min(max(value, 0.0), self.max_decay))

    @torch.no_grad()
    def update(self, model: nn.Module) -> None:
        d = self.decay()
        for ema_p, p in zip(self.model.parameters(), model.parameters(), strict=True):
            if p.requires_grad:
                ema_p.lerp_(p.detach().to(ema_p.dtype), 1 - d)
            else:
                ema_p.copy_(p.detach())
        for ema_b, b in zip(self.model.buffers(), model.buffers(), strict=True):
            ema_b.copy_(b)
        self.step += 1


__all__ = ["Ema"]
