"""DDPM noising for training and deterministic DDIM (eta = 0) sampling, epsilon prediction.

Matches diffusers' ``DDIMScheduler(num_train_timesteps=100, beta_schedule='squaredcos_cap_v2',
clip_sample=True, set_alpha_to_one=True, steps_offset=0, prediction_type='epsilon')`` with its default
'leading' spacing: betas and cumulative alphas in float32 exactly as diffusers builds them, timesteps ``[90,
84, ..., 6, 0]`` for 16 steps (t = 99 is never visited), x0 clipped to [-1, 1] and the un-clipped epsilon
reused (diffusers' ``use_clipped_model_output=False``). ``tests/policy/test_ddim.py`` checks parity against
diffusers.

The per-step coefficients are Python floats fixed at construction, so a sampling loop is a static sequence of
tensor ops (CUDA-graph capturable); all scheduler math runs in float32.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import torch

from hommi.config import DiffusionConfig


def cosine_betas(num_steps: int, max_beta: float = 0.999) -> torch.Tensor:
    """``squaredcos_cap_v2`` (Nichol & Dhariwal), float32, as diffusers' ``betas_for_alpha_bar``."""

    def alpha_bar(t: float) -> float:
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2

    betas = [min(1 - alpha_bar((i + 1) / num_steps) / alpha_bar(i / num_steps), max_beta) for i in range(num_steps)]
    return torch.tensor(betas, dtype=torch.float32, device="cpu")


@dataclass(frozen=True)
class DDIMStep:
    """One deterministic DDIM update from timestep ``t`` to ``prev_t``."""

    t: int
    prev_t: int
    sqrt_alpha: float  # sqrt(alpha_bar_t)
    sqrt_one_minus_alpha: float  # sqrt(1 - alpha_bar_t)
    sqrt_alpha_prev: float
    sqrt_one_minus_alpha_prev: float


class DDIMSchedule:
    def __init__(self, cfg: DiffusionConfig) -> None:
        self.cfg = cfg
        self.betas = cosine_betas(cfg.num_train_timesteps)  # always on the CPU; add_noise moves a copy
        self.alphas_cumprod = torch.cumprod(1.0 - self.betas, dim=0)
        self.final_alpha_cumprod = 1.0 if cfg.set_alpha_to_one else float(self.alphas_cumprod[0])

    @property
    def num_train_timesteps(self) -> int:
        return self.cfg.num_train_timesteps

    def timesteps(self, num_inference_steps: int | None = None) -> list[int]:
        """'leading' spacing, descending."""
        n = num_inference_steps or self.cfg.num_inference_steps
        if not 1 <= n <= self.cfg.num_train_timesteps:
            raise ValueError(f"num_inference_steps must be in [1, {self.cfg.num_train_timesteps}], got {n}")
        ratio = self.cfg.num_train_timesteps // n
        return [i * ratio + self.cfg.steps_offset for i in reversed(range(n))]

    def steps(self, num_inference_steps: int | None = None) -> list[DDIMStep]:
        n = num_inference_steps or self.cfg.num_inference_steps
        ratio = self.cfg.num_train_timesteps // n
        ac = self.alphas_cumprod
        out = []
        for t in self.timesteps(n):
            prev = t - ratio
            a = ac[t]
            a_prev = (
                ac[prev] if prev >= 0 else torch.tensor(self.final_alpha_cumprod, dtype=torch.float32, device="cpu")
            )
            out.append(
                DDIMStep(
                    t=t,
                    prev_t=prev,
                    sqrt_alpha=float(a.sqrt()),
                    sqrt_one_minus_alpha=float((1 - a).sqrt()),
                    sqrt_alpha_prev=float(a_prev.sqrt()),
                    sqrt_one_minus_alpha_prev=float((1 - a_prev).sqrt()),
                )
            )
        return out

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """``sqrt(a_t) x0 + sqrt(1 - a_t) noise`` for integer timesteps ``t`` (B,), broadcast over (B,
        ...)."""
        ac = self.alphas_cumprod.to(device=x0.device)[t.long()].to(torch.float32)
        shape = (-1,) + (1,) * (x0.dim() - 1)
        return ac.sqrt().view(shape) * x0.float() + (1 - ac).sqrt().view(shape) * noise.float()

    def step(self, eps: torch.Tensor, step: DDIMStep, x: torch.Tensor) -> torch.Tensor:
        eps = eps.float()
        x0 = (x - step.sqrt_one_minus_alpha * eps) / step.sqrt_alpha
        if self.cfg.clip_sample:
            r = self.cfg.clip_sample_range
            x0 = x0.clamp(-r, r)
        return step.sqrt_alpha_prev * x0 + step.sqrt_one_minus_alpha_prev * eps

    def sample(
        self,
        predict_noise: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
        noise: torch.Tensor,
        num_inference_steps: int | None = None,
    ) -> torch.Tensor:
        """Run DDIM from ``noise`` (B, ...) with ``predict_noise(x, t (B,)) -> eps``; returns x0 (float32)."""
        x = noise.float()
        for st in self.steps(num_inference_steps):
            t = torch.full((x.shape[0],), st.t, device=x.device, dtype=torch.float32)
            x = self.step(predict_noise(x, t), st, x)
        return x


__all__ = ["DDIMSchedule", "DDIMStep", "cosine_betas"]
