"""The DiT noise-prediction network: the authors' ``ActionDiT`` (HoMMI fork, ``train_network/model/diffusion/
dit.py``; Peebles & Xie's adaLN-Zero blocks, Dasari et al. 2024's action tokens).

- Tokens: each of the T_p noisy action steps through an MLP (Linear D_a -> h, Mish, Linear h -> dim, with
  h = mlp_ratio * max(D_a, dim)), plus a learned position embedding (std 0.02).
- Condition: ``c = [global observation embedding, MLP(sinusoidal timestep features)]``, concatenated and fed
  *as is* into every block's adaLN (``SiLU -> Linear(c -> 6 dim)``, zero-initialised, so each block starts as
  identity). The observation features reach the modulation through one linear layer: with the earlier
  ``c = t_mlp(t) + cond_mlp(obs)`` (two std-0.02 layers in front of a zero-initialised modulation) the gradient
  into the observation path vanished at the start and a trained tiny policy ignored its observations (the
  swapped-condition loss was equal to the own-condition loss to 1e-4; tests/hommi/test_training.py).
- Blocks: RMSNorm (affine, eps 1e-6) -> adaLN shift/scale -> non-causal SDPA self-attention (qkv bias) -> gate;
  the same for the MLP (ratio 4, GELU tanh).
- Head: RMSNorm, adaLN shift / scale, a zero-initialised Linear(dim -> dim), then the action decoder MLP
  (Linear dim -> h, Mish, Linear h -> D_a), so the predicted noise starts at exactly zero.

Deviation (documented): the timestep features are ``hommi.model.encoding.timestep_encoding`` ([cos, sin], DiT's
frequencies) rather than the authors' [sin, cos]; both are fixed bijective features ahead of a learned MLP.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from hommi.config import DiTConfig
from hommi.model.encoding import timestep_encoding


def _modulate(x: torch.Tensor, shift: torch.Tensor, scale: torch.Tensor) -> torch.Tensor:
    return x * (1 + scale.unsqueeze(1)) + shift.unsqueeze(1)


def _mlp(d_in: int, hidden: int, d_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(d_in, hidden), nn.Mish(), nn.Linear(hidden, d_out))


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
    def __init__(self, cfg: DiTConfig, cond_dim: int) -> None:
        super().__init__()
        d = cfg.dim
        hidden = int(d * cfg.mlp_ratio)
        self.norm1 = nn.RMSNorm(d, eps=cfg.norm_eps)
        self.attn = SelfAttention(d, cfg.num_heads)
        self.norm2 = nn.RMSNorm(d, eps=cfg.norm_eps)
        self.mlp = nn.Sequential(nn.Linear(d, hidden), nn.GELU(approximate="tanh"), nn.Linear(hidden, d))
        self.ada = nn.Sequential(nn.SiLU(), nn.Linear(cond_dim, 6 * d))

    def forward(self, x: torch.Tensor, c: torch.Tensor) -> torch.Tensor:
        s1, sc1, g1, s2, sc2, g2 = self.ada(c).chunk(6, dim=-1)
        x = x + g1.unsqueeze(1) * self.attn(_modulate(self.norm1(x), s1, sc1))
        return x + g2.unsqueeze(1) * self.mlp(_modulate(self.norm2(x), s2, sc2))


class DiT(nn.Module):
    """``forward(x (B, T_p, D_a), t (B,), cond (B, C)) -> predicted noise (B, T_p, D_a)``."""

    def __init__(self, action_dim: int, horizon: int, cond_dim: int, cfg: DiTConfig) -> None:
        super().__init__()
        d = cfg.dim
        te = cfg.timestep_embed_dim
        hidden = int(max(action_dim, d) * cfg.mlp_ratio)
        self.cfg = cfg
        self.action_encoder = _mlp(action_dim, hidden, d)
        self.pos_embed = nn.Parameter(torch.zeros(1, horizon, d))
        self.t_mlp = _mlp(te, 4 * te, te)
        self.cond_dim = cond_dim + te
        self.blocks = nn.ModuleList(DiTBlock(cfg, self.cond_dim) for _ in range(cfg.depth))
        self.final_norm = nn.RMSNorm(d, eps=cfg.norm_eps)
        self.final_ada = nn.Sequential(nn.SiLU(), nn.Linear(self.cond_dim, 2 * d))
        self.final_linear = nn.Linear(d, d)
        self.action_decoder = _mlp(d, hidden, action_dim)
        self.reset_parameters()

    def reset_parameters(self) -> None:
        """The authors' ``initialize_weights``: xavier-uniform Linear weights and zero biases, std 0.02 for the
        timestep MLP and the position embedding, zeros for every adaLN modulation and the head's linear."""
        for m in self.modules():
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                nn.init.zeros_(m.bias)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        for m in self.t_mlp:
            if isinstance(m, nn.Linear):
                nn.init.normal_(m.weight, std=0.02)
        for lin in [blk.ada[-1] for blk in self.blocks] + [self.final_ada[-1], self.final_linear]:
            nn.init.zeros_(lin.weight)
            nn.init.zeros_(lin.bias)

    def zero_initialised(self) -> list[nn.Linear]:
        """The layers that start at zero (adaLN modulations and the head's linear)."""
        return [blk.ada[-1] for blk in self.blocks] + [self.final_ada[-1], self.final_linear]

    def condition(self, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        t_emb = self.t_mlp(timestep_encoding(t, self.cfg.timestep_embed_dim))
        return torch.cat([cond, t_emb.to(cond.dtype)], dim=-1)

    def forward(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        c = self.condition(t, cond)
        h = self.action_encoder(x) + self.pos_embed
        for blk in self.blocks:
            h = blk(h, c)
        shift, scale = self.final_ada(c).chunk(2, dim=-1)
        return self.action_decoder(self.final_linear(_modulate(self.final_norm(h), shift, scale)))


__all__ = ["DiT", "DiTBlock", "SelfAttention"]
