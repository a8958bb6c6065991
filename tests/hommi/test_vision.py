"""The shared image encoder: token layout, preprocessing and the RoPE table cache."""

from __future__ import annotations

import copy

import torch

from hommi.config import EncoderConfig
from hommi.model.vision import ImageEncoder, RopeTableCache, create_vit

SMALL = EncoderConfig(overrides={"embed_dim": 32, "depth": 1, "num_heads": 2})


def test_token_layout_at_both_resolutions() -> None:
    enc = ImageEncoder(SMALL).eval()
    with torch.no_grad():
        for size, n in ((224, 196), (512, 1024)):
            out = enc(torch.zeros(2, size, size, 3, dtype=torch.uint8))
            assert out.shape == (2, 5 + n, 32)


def test_preprocessing_is_imagenet_normalisation() -> None:
    enc = ImageEncoder(SMALL)
    img = torch.full((1, 2, 2, 3), 255, dtype=torch.uint8)
    x = enc.preprocess(img)
    assert x.shape == (1, 3, 2, 2)
    torch.testing.assert_close(x[0, :, 0, 0], (1 - torch.tensor(SMALL.mean)) / torch.tensor(SMALL.std))


def test_rope_cache_is_exact_and_skips_augmented_tables() -> None:
    torch.manual_seed(0)
    vit = create_vit(SMALL).eval()
    assert isinstance(vit.rope.get_embed, RopeTableCache)
    plain = copy.deepcopy(vit)
    plain.rope.get_embed = type(plain.rope).get_embed.__get__(plain.rope)  # timm's own, uncached
    x = torch.randn(1, 3, 64, 96)
    with torch.no_grad():
        torch.testing.assert_close(vit.forward_features(x), plain.forward_features(x), rtol=0, atol=0)
        torch.testing.assert_close(vit.forward_features(x), plain.forward_features(x), rtol=0, atol=0)
    assert len(vit.rope.get_embed.tables) == 1
    aug = create_vit(SMALL.model_copy(update={"rope_rescale_coords": 2.0})).train()
    aug.forward_features(x)
    assert aug.rope.get_embed.tables == {}  # train-time coordinate augmentation is drawn every pass


def test_encoder_survives_deepcopy_for_ema() -> None:
    enc = ImageEncoder(SMALL).eval()
    twin = copy.deepcopy(enc)
    assert twin.vit.rope.get_embed.rope is twin.vit.rope
    img = torch.randint(0, 255, (1, 224, 224, 3), dtype=torch.uint8)
    with torch.no_grad():
        torch.testing.assert_close(twin(img), enc(img))
