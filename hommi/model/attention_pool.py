"""Masked attention pooling of a token set into one embedding (the head's F_ego).

Adapt3R-style: keys and values come from two small MLPs of the tokens; ``num_queries`` learned queries each
attend (single head of width ``pool_dim``) over the kept tokens; their outputs are concatenated and projected.
A sample whose tokens are all masked would give NaN in softmax attention; such rows attend over every token
instead (to stay finite) and their output is replaced by a learned ``empty`` embedding (zero at init).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class MaskedAttentionPool(nn.Module):
    def __init__(self, in_dim: int, pool_dim: int, num_queries: int, out_dim: int) -> None:
        super().__init__()
        self.key = nn.Sequential(nn.Linear(in_dim, pool_dim), nn.GELU(), nn.Linear(pool_dim, pool_dim))
        self.value = nn.Sequential(nn.Linear(in_dim, pool_dim), nn.GELU(), nn.Linear(pool_dim, pool_dim))
        self.queries = nn.Parameter(torch.randn(num_queries, pool_dim) * pool_dim**-0.5)
        self.proj = nn.Linear(num_queries * pool_dim, out_dim)
        self.empty = nn.Parameter(torch.zeros(out_dim))

    def forward(self, tokens: torch.Tensor, keep: torch.Tensor) -> torch.Tensor:
        """``tokens`` (B, N, C), ``keep`` (B, N) bool (True = attend) -> (B, out_dim)."""
        b = tokens.shape[0]
        k = self.key(tokens).unsqueeze(1)  # (B, 1, N, d)
        v = self.value(tokens).unsqueeze(1)
        q = self.queries.to(k.dtype).unsqueeze(0).unsqueeze(0).expand(b, 1, -1, -1)  # (B, 1, Q, d)
        any_kept = keep.any(dim=-1)  # (B,)
        safe = keep | ~any_kept.unsqueeze(-1)
        out = F.scaled_dot_product_attention(q, k, v, attn_mask=safe[:, None, None, :])  # (B, 1, Q, d)
        pooled = self.proj(out.flatten(1))
        return torch.where(any_kept.unsqueeze(-1), pooled, self.empty.to(pooled.dtype))


__all__ = ["MaskedAttentionPool"]
