"""Local DINOv3 weight files for the timm encoder; nothing is ever fetched from a hub.

Accepted files:

- Meta's layout (``facebookresearch/dinov3`` ``.pth``, keys such as ``storage_tokens``,
  ``blocks.N.ls1.gamma``, ``blocks.N.attn.qkv.bias`` + ``bias_mask``, ``rope_embed.periods``, ``mask_token``):
  read with ``torch.load(weights_only=True)`` and converted by timm's ``eva.checkpoint_filter_fn``;
- timm's layout (the hub's ``model.safetensors``, or a ``.pth`` with timm keys): loaded as is;
- Hugging Face transformers' ``DINOv3ViTModel`` layout (``facebook/dinov3-vitb16-pretrain-lvd1689m``'s
  ``model.safetensors``: ``embeddings.cls_token``, ``embeddings.register_tokens``,
  ``layer.N.attention.{q,k,v,o}_proj``, ``layer.N.layer_scale1.lambda1``, ``layer.N.mlp.{up,down}_proj``,
  ``norm``; optionally under a ``model.`` prefix): mapped to Meta's layout (``hf_to_meta_layout``; the
  absent key bias is zero, as Meta's ``mask_k_bias``) and then through timm's filter.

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


_HF_PREFIXES = ("model.", "dinov3.", "backbone.")


def is_hf_layout(state_dict: Mapping[str, torch.Tensor]) -> bool:
    return any(k.endswith("embeddings.register_tokens") for k in state_dict)


def rope_periods(dim: int, heads: int, base: float = 100.0) -> torch.Tensor:
    """Meta's ``rope_embed.periods`` buffer (derived from the architecture; HF files do not store it)."""
    head_dim = dim // heads
    return base ** (2 * torch.arange(head_dim // 4, dtype=torch.float32) / (head_dim // 2))


def hf_to_meta_layout(state_dict: Mapping[str, torch.Tensor], num_heads: int) -> dict[str, torch.Tensor]:
    """HF ``DINOv3ViTModel`` keys -> Meta ``dinov3_vit*`` keys (non-gated MLP: ViT-S/B/L); a missing key is a
    ``ConfigError`` naming it."""
    try:
        return _hf_to_meta(state_dict, num_heads)
    except KeyError as e:
        raise ConfigError(f"HF DINOv3 weights lack the key {e.args[0]!r}") from None


def _hf_to_meta(state_dict: Mapping[str, torch.Tensor], num_heads: int) -> dict[str, torch.Tensor]:
    sd = dict(state_dict)
    for pre in _HF_PREFIXES:
        if all(k.startswith(pre) for k in sd):
            sd = {k[len(pre) :]: v for k, v in sd.items()}
    if any(".mlp.gate_proj." in k for k in sd):
        raise ConfigError("HF DINOv3 weights with a gated MLP (ViT-S+/H+/7B) are not supported; use dinov3-vitb16")
    cls = sd.pop("embeddings.cls_token")
    dim = int(cls.shape[-1])
    like = {"dtype": cls.dtype, "device": cls.device}
    out: dict[str, torch.Tensor] = {
        "cls_token": cls.reshape(1, 1, dim),
        "storage_tokens": sd.pop("embeddings.register_tokens"),
        "mask_token": sd.pop("embeddings.mask_token", torch.zeros(1, 1, dim, **like)).reshape(1, dim),
        "patch_embed.proj.weight": sd.pop("embeddings.patch_embeddings.weight"),
        "patch_embed.proj.bias": sd.pop("embeddings.patch_embeddings.bias"),
        "norm.weight": sd.pop("norm.weight"),
        "norm.bias": sd.pop("norm.bias"),
        "rope_embed.periods": rope_periods(dim, num_heads).to(cls.device),
    }
    depth = 1 + max(int(k.split(".")[1]) for k in sd if k.startswith("layer."))
    for i in range(depth):
        s, b = f"layer.{i}.", f"blocks.{i}."
        q, k, v = (sd.pop(f"{s}attention.{x}_proj.weight") for x in "qkv")
        out[b + "attn.qkv.weight"] = torch.cat([q, k, v])
        qb = sd.pop(f"{s}attention.q_proj.bias", torch.zeros(dim, **like))
        kb = sd.pop(f"{s}attention.k_proj.bias", torch.zeros(dim, **like))
        vb = sd.pop(f"{s}attention.v_proj.bias", torch.zeros(dim, **like))
        out[b + "attn.qkv.bias"] = torch.cat([qb, kb, vb])
        out[b + "attn.qkv.bias_mask"] = torch.cat(
            [torch.ones(dim, **like), torch.zeros(dim, **like), torch.ones(dim, **like)]
        )
        for src, dst in (
            ("attention.o_proj", "attn.proj"),
            ("norm1", "norm1"),
            ("norm2", "norm2"),
            ("mlp.up_proj", "mlp.fc1"),
            ("mlp.down_proj", "mlp.fc2"),
        ):
            out[f"{b}{dst}.weight"] = sd.pop(f"{s}{src}.weight")
            out[f"{b}{dst}.bias"] = sd.pop(f"{s}{src}.bias")
        out[b + "ls1.gamma"] = sd.pop(f"{s}layer_scale1.lambda1")
        out[b + "ls2.gamma"] = sd.pop(f"{s}layer_scale2.lambda1")
    leftover = sorted(k for k in sd if not k.startswith("rope_embeddings."))
    if leftover:
        raise ConfigError(f"unexpected keys in HF DINOv3 weights: {', '.join(leftover[:6])}")
    return out


def meta_to_hf_layout(meta: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Meta layout -> HF ``DINOv3ViTModel`` key names and shapes (builds synthetic HF files for tests; the key
    bias is dropped, as HF's ViT-B config has ``key_bias=False``)."""
    dim = int(meta["cls_token"].shape[-1])
    out = {
        "embeddings.cls_token": meta["cls_token"].reshape(1, 1, dim),
        "embeddings.mask_token": meta["mask_token"].reshape(1, 1, dim),
        "embeddings.register_tokens": meta["storage_tokens"],
        "embeddings.patch_embeddings.weight": meta["patch_embed.proj.weight"],
        "embeddings.patch_embeddings.bias": meta["patch_embed.proj.bias"],
        "norm.weight": meta["norm.weight"],
        "norm.bias": meta["norm.bias"],
    }
    depth = 1 + max(int(k.split(".")[1]) for k in meta if k.startswith("blocks."))
    for i in range(depth):
        s, b = f"layer.{i}.", f"blocks.{i}."
        q, k, v = meta[b + "attn.qkv.weight"].chunk(3)
        qb, _, vb = meta[b + "attn.qkv.bias"].chunk(3)
        out.update(
            {
                s + "attention.q_proj.weight": q,
                s + "attention.k_proj.weight": k,
                s + "attention.v_proj.weight": v,
                s + "attention.q_proj.bias": qb,
                s + "attention.v_proj.bias": vb,
                s + "attention.o_proj.weight": meta[b + "attn.proj.weight"],
                s + "attention.o_proj.bias": meta[b + "attn.proj.bias"],
                s + "layer_scale1.lambda1": meta[b + "ls1.gamma"],
                s + "layer_scale2.lambda1": meta[b + "ls2.gamma"],
            }
        )
        for src, dst in (
            ("norm1", "norm1"),
            ("norm2", "norm2"),
            ("mlp.fc1", "mlp.up_proj"),
            ("mlp.fc2", "mlp.down_proj"),
        ):
            out[f"{s}{dst}.weight"] = meta[f"{b}{src}.weight"]
            out[f"{s}{dst}.bias"] = meta[f"{b}{src}.bias"]
    return out


def to_timm_layout(state_dict: Mapping[str, torch.Tensor], vit: nn.Module) -> dict[str, torch.Tensor]:
    """Meta-layout keys converted by timm's own filter (HF-layout keys first mapped to Meta's); timm-layout
    dicts pass through (a classifier head is dropped when the encoder has none)."""
    if is_hf_layout(state_dict):
        state_dict = hf_to_meta_layout(state_dict, int(vit.blocks[0].attn.num_heads))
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
    out["rope_embed.periods"] = rope_periods(dim, heads)
    return out


__all__ = [
    "hf_to_meta_layout",
    "is_hf_layout",
    "is_meta_layout",
    "load_dinov3_weights",
    "meta_state_dict_from_timm",
    "meta_to_hf_layout",
    "read_state_dict",
    "to_timm_layout",
]
