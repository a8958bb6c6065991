"""Local DINOv3 weight files for the timm encoder; nothing is ever fetched from a hub.

Accepted files:

- Meta's layout (``facebookresearch/dinov3`` ``.pth``, keys such as ``storage_tokens``,
  ``blocks.N.ls1.gamma``, ``blocks.N.attn.qkv.bias`` + ``bias_mask``, ``rope_embed.periods``, ``mask_token``):
  read with ``torch.load(weights_only=True)`` and converted by timm's ``eva.checkpoint_filter_fn``;
- timm's layout (the hub's ``model.safetensors``, or a ``.pth`` with timm keys): loaded as is.

Either format may be ``.safetensors`` or ``.pth``; the layout is detected from the keys. Loading is strict: a
missing or unexpected key is a ``ConfigError`` that names them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import torch
from safetensors.torch import load_file
from timm.models import eva
from torch import nn

from common.errors import ConfigError

_WRAPPERS = ("model_ema", "model", "module", "state_dict", "teacher")


def read_state_dict(path: Path) -> dict[str, torch.Tensor]:
    """A flat ``name -> tensor`` dict from a .safetensors or (weights-only) torch file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"DINOv3 weights file {str(path)!r} does not exist")
    if path.suffix == ".safetensors":
        return dict(load_file(str(path), device="cpu"))
    try:
        obj = torch.load(str(path), map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises UnpicklingError / RuntimeError / EOFError for bad files
        raise ConfigError(f"cannot read DINOv3 weights {str(path)!r} with weights_only=True: {e}") from e
    for _ in range(2):
        if isinstance(obj, Mapping):
            inner = next((obj[k] for k in _WRAPPERS if k in obj and isinstance(obj[k], Mapping)), None)
            if inner is not None:
                obj = inner
    if not isinstance(obj, Mapping) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise ConfigError(f"DINOv3 weights {str(path)!r} are not a flat dict of tensors")
    return dict(obj)


def is_meta_layout(state_dict: Mapping[str, torch.Tensor]) -> bool:
    return "storage_tokens" in state_dict


def to_timm_layout(state_dict: Mapping[str, torch.Tensor], vit: nn.Module) -> dict[str, torch.Tensor]:
    """Meta-layout keys converted by timm's own filter; timm-layout dicts pass through (a classifier head is
    dropped when the encoder has none)."""
    if is_meta_layout(state_dict):
        return eva.checkpoint_filter_fn(dict(state_dict), vit)
    own = set(vit.state_dict())
    return {k: v for k, v in state_dict.items() if not (k.startswith("head.") and k not in own)}


def load_dinov3_weights(vit: nn.Module, path: Path) -> None:
    """Load a local DINOv3 file into the timm encoder, strictly."""
    sd = to_timm_layout(read_state_dict(path), vit)
    own = vit.state_dict()
    missing = sorted(set(own) - set(sd))
    unexpected = sorted(set(sd) - set(own))
    shape_bad = sorted(k for k in set(sd) & set(own) if tuple(sd[k].shape) != tuple(own[k].shape))
    if missing or unexpected or shape_bad:

        def few(keys: list[str]) -> str:
            return ", ".join(keys[:6]) + (f" (+{len(keys) - 6} more)" if len(keys) > 6 else "")

        parts = [
            f"{name}: {few(keys)}"
            for name, keys in (("missing", missing), ("unexpected", unexpected), ("wrong shape", shape_bad))
            if keys
        ]
        raise ConfigError(f"DINOv3 weights {str(path)!r} do not fit the encoder: " + "; ".join(parts))
    vit.load_state_dict(sd, strict=True)


def meta_state_dict_from_timm(vit: nn.Module) -> dict[str, torch.Tensor]:
    """The encoder's weights in Meta's ``dinov3_vit*`` layout (the inverse of timm's filter; used to test the
    Meta path with random weights, since no DINOv3 weights ship with any package)."""
    sd = {k: v.detach().clone() for k, v in vit.state_dict().items()}
    out: dict[str, torch.Tensor] = {}
    dim = int(vit.embed_dim)
    heads = int(vit.blocks[0].attn.num_heads)
    for k, v in sd.items():
        if k.endswith(".attn.q_bias"):
            prefix = k[: -len("q_bias")]
            vb = sd[prefix + "v_bias"]
            out[prefix + "qkv.bias"] = torch.cat([v, torch.zeros_like(v), vb])
            out[prefix + "qkv.bias_mask"] = torch.cat([torch.ones_like(v), torch.zeros_like(v), torch.ones_like(vb)])
            continue
        if k.endswith(".attn.v_bias"):
            continue
        k2 = (
            k.replace("reg_token", "storage_tokens").replace(".gamma_1", ".ls1.gamma").replace(".gamma_2", ".ls2.gamma")
        )
        out[k2] = v
    out["mask_token"] = torch.zeros(1, dim)
    head_dim = dim // heads
    out["rope_embed.periods"] = 100.0 ** (2 * torch.arange(head_dim // 4, dtype=torch.float32) / (head_dim // 2))
    return out


__all__ = [
    "is_meta_layout",
    "load_dinov3_weights",
    "meta_state_dict_from_timm",
    "read_state_dict",
    "to_timm_layout",
]
