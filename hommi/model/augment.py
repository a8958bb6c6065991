"""Image augmentation inside the policy (so training, validation and serving share one code path).

The authors' recipe (``ego3d_lookat_policy.yaml`` ``train_image_transforms`` / ``eval_image_transforms``):

- wrists, training: CenterCrop 0.8 -> Resize -> RandomCrop 0.95 -> Resize -> ColorJitter(0.3, 0.4, 0.5, 0.08);
- head, training: ColorJitter only (the pointmap indexes the head's patches, so the head is never cropped);
- wrists, evaluation and serving: CenterCrop 0.95 -> Resize. The head: nothing.

Implementation: the two crop-and-resize steps are one affine resampling (``grid_sample``, bilinear) of a
window of ``center_crop * random_crop`` of the image side, placed uniformly inside the centre crop; eval is
the centred ``eval_crop`` window. Deviation: parameters are drawn **per sample** (shared by the T_o steps of
that sample), where torchvision, applied to the whole batch tensor as the authors do, draws one crop and one
jitter for the entire batch; same distribution, more diversity. Note the authors train on a 0.76 window and
serve a 0.95 window (a zoom mismatch); kept as theirs, both numbers are config.
Images stay in [0, 255] float (``ImageEncoder.preprocess`` normalises).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
import torch.nn.functional as F
from torch import nn

from hommi.config import ModelConfig
from hommi.training.config import AugmentConfig


def _crop_resample(x: torch.Tensor, frac: torch.Tensor, cx: torch.Tensor, cy: torch.Tensor) -> torch.Tensor:
    """x (N, C, H, W) float; window half-size ``frac`` and centre (cx, cy) in normalised [-1, 1] units, (N,)."""
    n = x.shape[0]
    theta = torch.zeros(n, 2, 3, dtype=x.dtype, device=x.device)
    theta[:, 0, 0], theta[:, 1, 1] = frac, frac
    theta[:, 0, 2], theta[:, 1, 2] = cx, cy
    grid = F.affine_grid(theta, list(x.shape), align_corners=False)
    return F.grid_sample(x, grid, mode="bilinear", padding_mode="border", align_corners=False)


def _gray(x: torch.Tensor) -> torch.Tensor:
    return (0.299 * x[:, 0:1] + 0.587 * x[:, 1:2] + 0.114 * x[:, 2:3]).expand_as(x)


def _hue_shift(x: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:
    """RGB [0, 1] (N, 3, H, W), hue shift in turns (N,)."""
    r, g, b = x[:, 0], x[:, 1], x[:, 2]
    maxc, _ = x.max(dim=1)
    minc, _ = x.min(dim=1)
    v = maxc
    delta = maxc - minc
    s = torch.where(maxc > 0, delta / maxc.clamp_min(1e-8), torch.zeros_like(maxc))
    dsafe = delta.clamp_min(1e-8)
    rc, gc, bc = (maxc - r) / dsafe, (maxc - g) / dsafe, (maxc - b) / dsafe
    h = torch.where(maxc == r, bc - gc, torch.where(maxc == g, 2.0 + rc - bc, 4.0 + gc - rc))
    h = torch.where(delta > 0, (h / 6.0) % 1.0, torch.zeros_like(h))
    h = (h + shift.view(-1, 1, 1)) % 1.0
    i = torch.floor(h * 6.0)
    f = h * 6.0 - i
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    i = i.long() % 6
    sel = [(v, t, p), (q, v, p), (p, v, t), (p, q, v), (t, p, v), (v, p, q)]
    out_r = torch.zeros_like(v)
    out_g, out_b = torch.zeros_like(v), torch.zeros_like(v)
    for k, (cr, cg, cb) in enumerate(sel):
        m = i == k
        out_r, out_g, out_b = torch.where(m, cr, out_r), torch.where(m, cg, out_g), torch.where(m, cb, out_b)
    return torch.stack([out_r, out_g, out_b], dim=1)


def color_jitter(
    x: torch.Tensor,
    strength: tuple[float, float, float, float],
    generator: torch.Generator | None = None,
    *,
    group: int = 1,
) -> torch.Tensor:
    """torchvision ``ColorJitter(brightness, contrast, saturation, hue)`` semantics with factors drawn per
    group of ``group`` consecutive images (one sample's T_o steps); x (N, 3, H, W) in [0, 1]."""
    brightness, contrast, saturation, hue = strength
    n, dev = x.shape[0] // group, x.device

    def expand(v: torch.Tensor) -> torch.Tensor:
        return v.to(dev, x.dtype).repeat_interleave(group)

    def factor(amount: float) -> torch.Tensor:
        lo = max(0.0, 1 - amount)
        u = torch.rand(n, generator=generator, device="cpu")
        return expand(lo + u * (1 + amount - lo)).view(-1, 1, 1, 1)

    b, c, s = factor(brightness), factor(contrast), factor(saturation)
    h = expand((torch.rand(n, generator=generator, device="cpu") * 2 - 1) * hue)
    order = torch.randperm(4, generator=generator, device="cpu").tolist()
    for op in order:
        if op == 0 and brightness > 0:
            x = (x * b).clamp(0, 1)
        elif op == 1 and contrast > 0:
            mean = _gray(x)[:, :1].mean(dim=(2, 3), keepdim=True)
            x = (c * x + (1 - c) * mean).clamp(0, 1)
        elif op == 2 and saturation > 0:
            x = (s * x + (1 - s) * _gray(x)).clamp(0, 1)
        elif op == 3 and hue > 0:
            x = _hue_shift(x, h)
    return x


class ImageAugment(nn.Module):
    """``rgb/<camera>`` (B, T, H, W, 3) uint8 -> float [0, 255]: train-time augmentation in ``train()`` mode,
    the deterministic eval crop in ``eval()`` mode. Other keys pass through."""

    def __init__(self, cfg: ModelConfig, aug: AugmentConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.aug = aug
        self.generator: torch.Generator | None = None  # None: the global RNG (seeded and saved by training)

    def _one(self, cam: str, img: torch.Tensor) -> torch.Tensor:
        b, t, h, w, _ = img.shape
        wrist = self.cfg.wrist.enabled and cam in self.cfg.wrist.cameras
        train = self.training and self.aug.enabled
        x = img.permute(0, 1, 4, 2, 3).reshape(b * t, 3, h, w).float() / 255.0
        if wrist:
            if train:
                frac = self.aug.wrist_center_crop * self.aug.wrist_random_crop
                room = self.aug.wrist_center_crop - frac
                u = torch.rand(b, 2, generator=self.generator, device="cpu") * 2 - 1
                cx, cy = (u[:, 0] * room).to(x.device), (u[:, 1] * room).to(x.device)
            else:
                frac = self.cfg.wrist.eval_crop
                cx = cy = torch.zeros(b, device=x.device)
            if frac != 1.0:
                fr = torch.full((b * t,), frac, device=x.device)
                x = _crop_resample(x, fr, cx.repeat_interleave(t), cy.repeat_interleave(t))
        if train and any(self.aug.color_jitter):
            x = color_jitter(x, self.aug.color_jitter, self.generator, group=t)
        return (x * 255.0).view(b, t, 3, h, w).permute(0, 1, 3, 4, 2)

    def forward(self, obs: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        out = dict(obs)
        for cam in self.cfg.cameras:
            key = f"rgb/{cam}"
            if key in out:
                out[key] = self._one(cam, out[key])
        return out


__all__ = ["ImageAugment", "color_jitter"]
