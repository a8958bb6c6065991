"""The DiT noise-prediction network (Peebles & Xie's adaLN-Zero blocks, RMSNorm, as in Dasari et al. 2024).

Tokens are the T_p noisy action steps (Linear D_a -> dim, plus a learned position embedding). The condition
``c = MLP(timestep features) + MLP(global observation embedding)`` modulates every block: ``SiLU -> Linear(c
-> 6 dim)`` gives shift / scale / gate for attention and MLP, zero-initialised so each block starts as
identity. Norms are ``torch.nn.RMSNorm`` without affine parameters; attention is non-causal SDPA. The final
layer is RMSNorm, adaLN shift / scale, and a zero-initialised Linear(dim -> D_a).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from hommi.config import DiTConfig
from hommi.model.encoding import timestep_encoding


def _modulate(x: torch.Tensor, shift: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    return x * (1 + scale.unsqueeze(1)) + shift.unsqueeze(1)


class SelfAttention(nn.Module):
    def __init__(self, dim: int, num_heads: int) -> None:
        super().__init__()
        self.num_heads = num_heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        q, k, v = self.qkv(x).view(b, n, 3, self.num_heads, d // self.num_heads).permute(2, 0, 3, 1, 4)
        y = F.scaled_dot_product_attention(q, k, v)
        return self.proj(y.transpose(1, 2).reshape(b, n, d))


class DiTBlock(nn.Module):
    def __init__(self, cfg: DiTConfig) -> None:
        super().__init__()
        d = cfg.dim
        hidden = int(d * cfg.mlp_ratio)
        self.norm1 = nn.RMSNorm(d, eps=cfg.norm_eps, elementwise_affine=False)
        self.attn = SelfAttention(d, cfg.num_heads)
        self.norm2 = nn.RMSNorm(d, eps=cfg.norm_eps, elementwise_affine=False)
        self.mlp = nn.Sequential(nn.Linear(d, hidden), nn.GELU(approximate="tanh"), nn.Linear(hidden, d))
        self.ada = nn.Sequential(nn.SiLU(), nn.Linear(d, 6 * d))

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        s1, sc1, g1, s2, sc2, g2 = self.ada(c).chunk(6, dim=-1)
        x = x + g1.unsqueeze(1) * self.attn(_modulate(self.norm1(x), s1, sc1))
        return x + g2.unsqueeze(1) * self.mlp(_modulate(self.norm2(x), s2, sc2))


class DiT(nn.Module):
    """``forward(x (B, T_p, D_a), t (B,), cond (B, C)) -> predicted noise (B, T_p, D_a)``."""

    def __init__(self, action_dim: int, horizon: int, cond_dim: int, cfg: DiTConfig) -> None:
        super().__init__()
        d = cfg.dim
        self.cfg = cfg
        self.in_proj = nn.Linear(action_dim, d)
        self.pos_embed = nn.Parameter(torch.zeros(1, horizon, d))
        self.t_mlp = nn.Sequential(nn.Linear(cfg.timestep_embed_dim, d), nn.SiLU(), nn.Linear(d, d))
        self.cond_mlp = nn.Sequential(nn.Linear(cond_dim, d), nn.SiLU(), nn.Linear(d, d))
        self.blocks = nn.ModuleList(DiTBlock(cfg) for _ in range(cfg.depth))
        self.final_norm = nn.RMSNorm(d, eps=cfg.norm_eps, elementwise_affine=False)
        self.final_ada = nn.Sequential(nn.SiLU(), nn.Linear(d, 2 * d))
        self.out_proj = nn.Linear(d, action_dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        for mlp in (self.t_mlp, self.cond_mlp):
            nn.init.normal_(mlp[0].weight, std=0.02)
            nn.init.normal_(mlp[2].weight, std=0.02)
        for blk in self.blocks:
            nn.init.zeros_(blk.ada[-1].weight)
            nn.init.zeros_(blk.ada[-1].bias)
        for lin in (self.final_ada[-1], self.out_proj):
            nn.init.zeros_(lin.weight)
            nn.init.zeros_(lin.bias)

    def condition(self, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        return self.t_mlp(timestep_encoding(t, self.cfg.timestep_embed_dim)) + self.cond_mlp(cond)

    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        c = self.condition(t, cond)
        h = self.in_proj(x) + self.pos_embed
        for blk in self.blocks:
            h = blk(h, c)
        shift, scale = self.final_ada(c).chunk(2, dim=-1)
        return self.out_proj(_modulate(self.final_norm(h), shift, scale))


__all__ = ["DiT", "DiTBlock", "SelfAttention"]
