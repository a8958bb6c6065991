"""Sinusoidal encodings: 3D points (the head tokens' positional code) and diffusion timesteps."""

from __future__ import annotations

import math

import torch


def point_encoding(points: torch.Tensor, octaves: int, base_frequency: float = 1.0) -> torch.Tensor:
    """NeRF-style code of 3D points (..., 3) in metres -> (..., 6 * octaves), computed in float32.

    Frequencies ``f_k = base_frequency * 2^k`` (k < octaves, rad per metre, no pi factor, as Adapt3R's
    ``NeRFSinusoidalPosEmb``). Layout per point: for x, then y, then z: ``sin(f_0 p) .. sin(f_{n-1} p)``, then
    ``cos(f_0 p) .. cos(f_{n-1} p)``.
    """
    freqs = base_frequency * (2.0 ** torch.arange(octaves, device=points.device, dtype=torch.float32))
    ang = points.float().unsqueeze(-1) * freqs  # (..., 3, n)
    return torch.cat([ang.sin(), ang.cos()], dim=-1).flatten(-2)


def timestep_encoding(t: torch.Tensor, dim: int, max_period: float = 10_000.0) -> torch.Tensor:
    """DiT's sinusoidal timestep features (B,) -> (B, dim): ``[cos(t w_i), sin(t w_i)]``, float32."""
    half = dim // 2
    freqs = torch.exp(-math.log(max_period) * torch.arange(half, device=t.device, dtype=torch.float32) / half)
    args = t.float().unsqueeze(-1) * freqs
    emb = torch.cat([args.cos(), args.sin()], dim=-1)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[:, :1])], dim=-1)
    return emb


__all__ = ["point_encoding", "timestep_encoding"]
