"""The shared DINOv3 ViT image encoder (timm ``Eva``, built with ``pretrained=False``) and its preprocessing.

Token layout of ``forward`` (timm ``forward_features``, final norm applied): ``[CLS, 4 registers, patches]``;
patches start at index ``num_prefix_tokens`` (5), in raster order. One model serves 224x224 (196 patches) and
512x512 (1024 patches): DINOv3 uses RoPE and no absolute position embedding.
"""

from __future__ import annotations

from pathlib import Path

import timm
import torch
from torch import nn

from common.errors import ConfigError
from hommi.config import PATCH_SIZE, EncoderConfig

DINOV3_PREFIX_TOKENS = 5  # CLS + 4 registers


class RopeTableCache:
    """Memoises the encoder's RoPE table per grid shape, device, dtype and inference mode.

    A dynamic-size timm ``Eva`` rebuilds its DINOv3 RoPE table on the CPU and copies it to the device on
    every forward pass: host work and a pageable host-to-device copy inside every inference, which a CUDA
    graph cannot capture. Installed as the rope module's ``get_embed``; augmented tables (train mode with
    ``rope_rescale_coords``) are never cached, so training behaves exactly as timm's.
    """

    def __init__(self, rope: nn.Module) -> None:
        self.rope = rope
        self.tables: dict[tuple[object, ...], torch.Tensor] = {}

    @torch.compiler.disable  # a dict lookup with Python-side effects: keep it out of compiled graphs
    def __call__(
        self, shape: list[int] | tuple[int, ...] | None = None, dtype: torch.dtype | None = None
    ) -> torch.Tensor:
        compute = type(self.rope).get_embed
        if shape is None or (self.rope.training and getattr(self.rope, "aug_active", False)):
            return compute(self.rope, shape=shape, dtype=dtype)
        periods = self.rope.periods
        key = (tuple(shape), dtype, periods.device, periods.dtype, torch.is_inference_mode_enabled())
        table = self.tables.get(key)
        if table is None:
            table = self.tables[key] = compute(self.rope, shape=shape, dtype=dtype)
        return table


def create_vit(cfg: EncoderConfig) -> nn.Module:
    """The timm model with random weights; never touches a hub."""
    kwargs: dict[str, object] = {
        "pretrained": False,
        "global_pool": "token",
        "num_classes": 0,
        **cfg.overrides,
    }
    if cfg.rope_rescale_coords is not None:
        kwargs["rope_rescale_coords"] = cfg.rope_rescale_coords
    if "dinov3" not in cfg.timm_name:
        raise ConfigError(f"encoder.timm_name {cfg.timm_name!r} is not a DINOv3 model (timm '*dinov3*')")
    try:
        vit = timm.create_model(cfg.timm_name, **kwargs)
    except (RuntimeError, TypeError, ValueError) as e:
        raise ConfigError(f"cannot build timm model {cfg.timm_name!r} with {kwargs}: {e}") from e
    patch = getattr(vit.patch_embed, "patch_size", (PATCH_SIZE, PATCH_SIZE))
    if tuple(patch) != (PATCH_SIZE, PATCH_SIZE):
        raise ConfigError(f"encoder {cfg.timm_name!r} has patch size {patch}, the policy needs {PATCH_SIZE}")
    if getattr(vit, "num_prefix_tokens", None) != DINOV3_PREFIX_TOKENS:
        raise ConfigError(
            f"encoder {cfg.timm_name!r} has {getattr(vit, 'num_prefix_tokens', None)} prefix tokens, "
            f"expected {DINOV3_PREFIX_TOKENS} (CLS + 4 registers)"
        )
    rope = getattr(vit, "rope", None)
    if rope is not None and hasattr(rope, "get_embed"):
        rope.get_embed = RopeTableCache(rope)
    return vit


class ImageEncoder(nn.Module):
    """uint8 RGB images (B, H, W, 3) -> normalised DINOv3 tokens (B, 5 + H/16 * W/16, D)."""

    def __init__(self, cfg: EncoderConfig, *, load_weights: bool = True) -> None:
        super().__init__()
        self.vit = create_vit(cfg)
        if load_weights and cfg.weights is not None:
            from hommi.model.dinov3_weights import load_dinov3_weights

            load_dinov3_weights(self.vit, Path(cfg.weights))
        if cfg.grad_checkpointing:
            self.vit.set_grad_checkpointing(True)
        self.register_buffer("mean", torch.tensor(cfg.mean).view(1, 3, 1, 1) * 255.0, persistent=False)
        self.register_buffer("inv_std", 1.0 / (torch.tensor(cfg.std).view(1, 3, 1, 1) * 255.0), persistent=False)

    @property
    def dim(self) -> int:
        return int(self.vit.embed_dim)

    @property
    def num_prefix_tokens(self) -> int:
        return DINOV3_PREFIX_TOKENS

    def preprocess(self, images: torch.Tensor) -> torch.Tensor:
        """(B, H, W, 3) uint8 -> (B, 3, H, W) float32, ImageNet-normalised."""
        x = images.permute(0, 3, 1, 2).float()
        return (x - self.mean) * self.inv_std

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.vit.forward_features(self.preprocess(images))


__all__ = ["DINOV3_PREFIX_TOKENS", "ImageEncoder", "RopeTableCache", "create_vit"]
