"""DINOv3 weights from local files only: Meta's .pth layout (via timm's filter), timm's and HF's safetensors."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from safetensors.torch import save_file

from common.errors import ConfigError
from hommi.config import EncoderConfig
from hommi.model.dinov3_weights import (
    is_hf_layout,
    is_meta_layout,
    load_dinov3_weights,
    meta_state_dict_from_timm,
    meta_to_hf_layout,
    read_state_dict,
    to_timm_layout,
)
from hommi.model.vision import ImageEncoder, create_vit

SMALL = EncoderConfig(overrides={"embed_dim": 64, "depth": 2, "num_heads": 2})


def _randomise(vit: torch.nn.Module, seed: int) -> None:
    """Random values everywhere, including the (normally zero / 1e-5) biases and layer scales."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in vit.named_parameters():
            base = 1.0 if "norm" in name and name.endswith("weight") else 0.0
            p.copy_(base + 0.05 * torch.randn(p.shape, generator=g))


def _tokens(vit: torch.nn.Module, size: int) -> torch.Tensor:
    x = torch.randn(1, 3, size, size, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        return vit.eval().forward_features(x)


def test_meta_layout_keys() -> None:
    vit = create_vit(SMALL)
    meta = meta_state_dict_from_timm(vit)
    assert is_meta_layout(meta)
    for key in (
        "storage_tokens",
        "mask_token",
        "rope_embed.periods",
        "blocks.0.ls1.gamma",
        "blocks.1.ls2.gamma",
        "blocks.0.attn.qkv.bias",
        "blocks.0.attn.qkv.bias_mask",
    ):
        assert key in meta
    assert not any("q_bias" in k or "reg_token" in k or "gamma_1" in k for k in meta)
    # the K third of the fused bias is zero, as DINOv3's mask_k_bias
    assert meta["blocks.0.attn.qkv.bias"][64:128].abs().sum() == 0


def test_full_size_meta_state_dict_round_trip_gives_identical_outputs() -> None:
    """A random ViT-B/16 (85.6 M params) -> Meta layout -> timm's checkpoint filter -> identical tokens."""
    src = create_vit(EncoderConfig())
    _randomise(src, 0)
    dst = create_vit(EncoderConfig())
    sd = to_timm_layout(meta_state_dict_from_timm(src), dst)
    dst.load_state_dict(sd, strict=True)
    torch.testing.assert_close(_tokens(dst, 224), _tokens(src, 224), rtol=0, atol=0)


@pytest.mark.parametrize("suffix", [".pth", ".safetensors"])
def test_meta_file_loads_through_the_encoder_config(tmp_path: Path, suffix: str) -> None:
    src = create_vit(SMALL)
    _randomise(src, 2)
    meta = meta_state_dict_from_timm(src)
    path = tmp_path / f"dinov3_vits_meta{suffix}"
    if suffix == ".pth":
        torch.save(meta, path)  # Meta ships torch.save files; we read them with weights_only=True
    else:
        save_file(meta, str(path))
    enc = ImageEncoder(SMALL.model_copy(update={"weights": str(path)}))
    for size in (224, 512):
        torch.testing.assert_close(_tokens(enc.vit, size), _tokens(src, size), rtol=0, atol=0)


def test_timm_safetensors_file_loads(tmp_path: Path) -> None:
    src = create_vit(SMALL)
    _randomise(src, 3)
    path = tmp_path / "model.safetensors"
    save_file({k: v.contiguous() for k, v in src.state_dict().items()}, str(path))
    assert not is_meta_layout(read_state_dict(path))
    dst = create_vit(SMALL)
    load_dinov3_weights(dst, path)
    torch.testing.assert_close(_tokens(dst, 224), _tokens(src, 224), rtol=0, atol=0)


def test_wrong_or_missing_files_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        ImageEncoder(SMALL.model_copy(update={"weights": str(tmp_path / "nope.pth")}))
    other = create_vit(EncoderConfig(overrides={"embed_dim": 32, "depth": 1, "num_heads": 2}))
    path = tmp_path / "other.safetensors"
    save_file({k: v.contiguous() for k, v in other.state_dict().items()}, str(path))
    with pytest.raises(ConfigError, match=r"do not fit the encoder.*(missing|wrong shape)"):
        load_dinov3_weights(create_vit(SMALL), path)
    bad = tmp_path / "not_tensors.pth"
    torch.save({"model": {"a": 1}}, bad)
    with pytest.raises(ConfigError, match="flat dict of tensors"):
        read_state_dict(bad)


def test_non_dinov3_models_are_refused() -> None:
    with pytest.raises(ConfigError, match="not a DINOv3 model"):
        create_vit(EncoderConfig(timm_name="vit_base_patch16_224"))


# --------------------------------------------------------------------------------------------- HF layout

#: Key names and shapes of transformers' DINOv3ViTModel for dinov3-vitb16 (hidden 768, 12 layers, 12 heads,
#: MLP 3072, 4 register tokens, query/value bias, no key bias), as in its model.safetensors.
HF_VITB_KEYS = {
    "embeddings.cls_token": (1, 1, 768),
    "embeddings.mask_token": (1, 1, 768),
    "embeddings.register_tokens": (1, 4, 768),
    "embeddings.patch_embeddings.weight": (768, 3, 16, 16),
    "embeddings.patch_embeddings.bias": (768,),
    "norm.weight": (768,),
    "norm.bias": (768,),
    **{
        f"layer.{i}.{name}": shape
        for i in range(12)
        for name, shape in {
            "norm1.weight": (768,),
            "norm1.bias": (768,),
            "attention.q_proj.weight": (768, 768),
            "attention.q_proj.bias": (768,),
            "attention.k_proj.weight": (768, 768),
            "attention.v_proj.weight": (768, 768),
            "attention.v_proj.bias": (768,),
            "attention.o_proj.weight": (768, 768),
            "attention.o_proj.bias": (768,),
            "layer_scale1.lambda1": (768,),
            "norm2.weight": (768,),
            "norm2.bias": (768,),
            "mlp.up_proj.weight": (3072, 768),
            "mlp.up_proj.bias": (3072,),
            "mlp.down_proj.weight": (768, 3072),
            "mlp.down_proj.bias": (768,),
            "layer_scale2.lambda1": (768,),
        }.items()
    },
}


def test_hf_vitb16_key_names_and_shapes_map_onto_the_encoder() -> None:
    """A synthetic state dict with exactly the HF DINOv3ViTModel ViT-B/16 names and shapes loads strictly into
    the configured encoder (meta device: no 85 M-parameter allocation)."""
    with torch.device("meta"):
        vit = create_vit(EncoderConfig())
        hf = {k: torch.empty(s) for k, s in HF_VITB_KEYS.items()}
    assert is_hf_layout(hf) and not is_meta_layout(hf)
    sd = to_timm_layout(hf, vit)
    own = vit.state_dict()
    assert set(sd) == set(own)
    assert all(tuple(sd[k].shape) == tuple(own[k].shape) for k in own)


def test_meta_to_hf_produces_the_hf_names() -> None:
    with torch.device("meta"):
        hf = meta_to_hf_layout(meta_state_dict_from_timm(create_vit(EncoderConfig())))
    assert {k: tuple(v.shape) for k, v in hf.items()} == HF_VITB_KEYS


@pytest.mark.parametrize("prefix", ["", "model."])
def test_hf_safetensors_file_loads_with_identical_outputs(tmp_path: Path, prefix: str) -> None:
    src = create_vit(SMALL)
    _randomise(src, 4)
    meta = meta_state_dict_from_timm(src)
    hf = {prefix + k: v.contiguous() for k, v in meta_to_hf_layout(meta).items()}
    path = tmp_path / "model.safetensors"
    save_file(hf, str(path))
    enc = ImageEncoder(SMALL.model_copy(update={"weights": str(path)}))
    for size in (224, 512):
        torch.testing.assert_close(_tokens(enc.vit, size), _tokens(src, size), rtol=0, atol=0)
    # a wrong key is named
    del hf[prefix + "layer.1.layer_scale2.lambda1"]
    save_file(hf, str(path))
    with pytest.raises(ConfigError, match=r"lack the key 'layer\.1\.layer_scale2\.lambda1'"):
        ImageEncoder(SMALL.model_copy(update={"weights": str(path)}))
