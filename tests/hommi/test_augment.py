"""Image augmentation inside the policy: the authors' recipe in train mode, the deterministic eval crop."""

from __future__ import annotations

import numpy as np
import torch
import torchvision.transforms.functional as TF

from hommi.config import _update, get_config
from hommi.model.augment import ImageAugment, _hue_shift, color_jitter
from hommi.training.config import AugmentConfig

CFG = _update(get_config("tiny"), model={"wrist": {"image_size": 64}, "head": {"image_size": 64, "num_tokens": 8}})


def _obs(b: int = 3, t: int = 2, size: int = 64) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    yy, xx = torch.meshgrid(torch.arange(size), torch.arange(size), indexing="ij")
    base = torch.stack([xx * 4, yy * 4, (xx + yy) * 2], dim=-1).clamp(0, 255)
    out = {}
    for cam in ("wrist_left", "wrist_right", "head"):
        noise = torch.randint(0, 20, (b, t, size, size, 3), generator=g)
        out[f"rgb/{cam}"] = (base + noise).clamp(0, 255).to(torch.uint8)
    return out


def test_eval_is_a_deterministic_centre_crop_of_the_wrists_only() -> None:
    aug = ImageAugment(CFG.model, AugmentConfig()).eval()
    obs = _obs()
    a, b = aug(obs), aug(obs)
    for k in obs:
        assert torch.equal(a[k], b[k])
    assert torch.equal(a["rgb/head"], obs["rgb/head"].float())
    w = a["rgb/wrist_left"]
    assert w.shape == (3, 2, 64, 64, 3) and not torch.equal(w, obs["rgb/wrist_left"].float())
    # the x gradient of the test image (4 per pixel) becomes 4 * 0.95 after zooming in by 1 / 0.95
    grad = (w[..., 1:, 0] - w[..., :-1, 0]).mean()
    assert abs(float(grad) - 4 * 0.95) < 0.15


def test_eval_crop_matches_torchvision_centre_crop_and_resize() -> None:
    cfg = _update(CFG, model={"wrist": {"eval_crop": 0.75}})  # 48 of 64 pixels: integer crop for torchvision
    aug = ImageAugment(cfg.model, AugmentConfig()).eval()
    obs = _obs(b=1, t=1)
    ours = aug(obs)["rgb/wrist_left"][0, 0].permute(2, 0, 1)
    img = obs["rgb/wrist_left"][0, 0].permute(2, 0, 1).float()
    ref = TF.resize(TF.center_crop(img, [48, 48]), [64, 64], antialias=False)
    assert float((ours - ref).abs().mean()) < 2.0  # bilinear both; sampling grids differ by < 1 px


def test_train_mode_draws_per_sample_crops_and_jitter_shared_over_time() -> None:
    aug = ImageAugment(CFG.model, AugmentConfig()).train()
    obs = _obs(b=4, t=2)
    obs["rgb/wrist_left"][:, 1] = obs["rgb/wrist_left"][:, 0]  # same image at both steps
    torch.manual_seed(0)
    out = aug(obs)["rgb/wrist_left"]
    assert torch.allclose(out[:, 0], out[:, 1])  # one crop + jitter per sample, shared by its T_o steps
    assert not torch.allclose(out[0, 0], out[1, 0])
    assert out.min() >= 0 and out.max() <= 255
    torch.manual_seed(0)
    assert torch.equal(aug(obs)["rgb/wrist_left"], out)  # seeded by the global RNG


def test_hue_shift_matches_torchvision() -> None:
    g = torch.Generator().manual_seed(1)
    x = torch.rand(3, 3, 8, 8, generator=g)
    shifts = torch.tensor([0.05, -0.08, 0.3])
    ours = _hue_shift(x, shifts)
    for i in range(3):
        torch.testing.assert_close(ours[i], TF.adjust_hue(x[i], float(shifts[i])), atol=2e-3, rtol=0)


def test_jitter_strength_zero_is_identity_and_ranges_hold() -> None:
    x = torch.rand(6, 3, 8, 8, generator=torch.Generator().manual_seed(2))
    assert torch.equal(color_jitter(x, (0.0, 0.0, 0.0, 0.0)), x)
    y = color_jitter(x, (0.3, 0.4, 0.5, 0.08), torch.Generator().manual_seed(3))
    assert not torch.equal(x, y) and y.min() >= 0 and y.max() <= 1
    bright = color_jitter(x, (0.3, 0.0, 0.0, 0.0), torch.Generator().manual_seed(4))
    ratio = (bright / x.clamp_min(1e-3)).flatten(1)[:, :10]
    assert np.all((ratio.numpy() > 0.69) & (ratio.numpy() < 1.31))
