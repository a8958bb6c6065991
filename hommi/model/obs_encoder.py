"""Observation encoder: one embedding per observation step, the T_o steps concatenated (the global condition).

Per step, in this order: ``F_wrist`` of the left and right wrist (CLS tokens at 224x224), the head feature
(``points3d``: ``F_ego`` from masked attention pooling of the FPS-selected 3D tokens; ``rgb2d``: the head
image's CLS token), and the proprioception embedding (MLP of the normalised proprio vector). One encoder call
per image resolution covers every camera and step of the batch (the encoder is shared).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import nn

from hommi.config import ModelConfig
from hommi.model.attention_pool import MaskedAttentionPool
from hommi.model.encoding import point_encoding
from hommi.model.vision import ImageEncoder
from hommi.representation.model_layout import proprio_layout


class ObservationEncoder(nn.Module):
    def __init__(self, cfg: ModelConfig, *, load_encoder_weights: bool = True) -> None:
        super().__init__()
        self.cfg = cfg
        self.image_encoder = ImageEncoder(cfg.encoder, load_weights=load_encoder_weights)
        d = self.image_encoder.dim
        head = cfg.head
        self.head_pool: MaskedAttentionPool | None = None
        if head.mode == "points3d":
            self.head_pool = MaskedAttentionPool(d + head.pe_dim, head.pool_dim, head.pool_queries, head.embed_dim)
        p = proprio_layout(cfg.proprio_has_head_pose).dim
        self.proprio_mlp = nn.Sequential(
            nn.Linear(p, cfg.proprio.hidden_dim),
            nn.GELU(),
            nn.Linear(cfg.proprio.hidden_dim, cfg.proprio.embed_dim),
        )
        head_dim = {"points3d": head.embed_dim, "rgb2d": d, "none": 0}[head.mode]
        self.step_dim = (2 * d if cfg.wrist.enabled else 0) + head_dim + cfg.proprio.embed_dim
        self.output_dim = cfg.obs_steps * self.step_dim

    @property
    def cls_cameras(self) -> tuple[str, ...]:
        cams = list(self.cfg.wrist.cameras) if self.cfg.wrist.enabled else []
        if self.cfg.head.mode == "rgb2d":
            cams.append(self.cfg.head.camera)
        return tuple(cams)

    def encode_images(self, obs: Mapping[str, torch.Tensor], cameras: tuple[str, ...]) -> dict[str, torch.Tensor]:
        """Encoder tokens per camera, (B * T, 5 + N, D), batching cameras of equal resolution."""
        by_size: dict[tuple[int, ...], list[str]] = {}
        for cam in cameras:
            by_size.setdefault(tuple(obs[f"rgb/{cam}"].shape[2:4]), []).append(cam)
        out: dict[str, torch.Tensor] = {}
        for cams in by_size.values():
            images = [obs[f"rgb/{cam}"].flatten(0, 1) for cam in cams]
            tokens = self.image_encoder(torch.cat(images) if len(images) > 1 else images[0])
            for cam, chunk in zip(cams, tokens.split([im.shape[0] for im in images]), strict=True):
                out[cam] = chunk
        return out

    def head_feature(self, tokens: torch.Tensor, obs: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """F_ego (B * T, head.embed_dim) from the head's encoder tokens (B * T, 5 + g*g, D)."""
        assert self.head_pool is not None
        patches = tokens[:, self.image_encoder.num_prefix_tokens :]
        idx = obs["head_patch_index"].flatten(0, 1).long()  # (BT, k)
        picked = patches.gather(1, idx.unsqueeze(-1).expand(-1, -1, patches.shape[-1]))
        pe = point_encoding(obs["head_points"].flatten(0, 1), self.cfg.head.pe_octaves, self.cfg.head.pe_base_frequency)
        return self.head_pool(torch.cat([picked, pe.to(picked.dtype)], dim=-1), obs["head_keep"].flatten(0, 1))

    def forward(self, obs: Mapping[str, torch.Tensor], proprio_normalized: torch.Tensor) -> torch.Tensor:
        """Global condition (B, T_o * step_dim); ``proprio_normalized`` is (B, T_o, P)."""
        b, t = proprio_normalized.shape[:2]
        head = self.cfg.head
        cameras = self.cls_cameras + ((head.camera,) if head.mode == "points3d" else ())
        tokens = self.encode_images(obs, cameras)
        feats = [tokens[cam][:, 0].reshape(b, t, -1) for cam in self.cls_cameras]
        if head.mode == "points3d":
            feats.append(self.head_feature(tokens[head.camera], obs).reshape(b, t, -1))
        feats.append(self.proprio_mlp(proprio_normalized.to(self.proprio_mlp[0].weight.dtype)))
        dtype = feats[0].dtype
        return torch.cat([f.to(dtype) for f in feats], dim=-1).flatten(1)


__all__ = ["ObservationEncoder"]
