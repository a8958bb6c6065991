"""Validation metrics: held-out diffusion loss and DDIM-sampled action errors (model frame = metric units).

Action errors compare the sampled actions (DDIM from seeded noise, un-normalised) with the targets, averaged
over the T_p steps and the samples: position (mm, mean of both grippers' Euclidean errors), rotation (deg,
mean geodesic angle of both grippers, 6D decoded by Gram-Schmidt), look-at (mm), width (mm, mean absolute of
both), and ``action_mse`` (MSE of the normalised action vectors, the authors' ``val_action_mse_error``). The
model frame is a rigid transform of odometry, so these distances equal odometry-frame distances.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

import torch

from hommi.model.policy import HommiPolicy
from hommi.representation.model_layout import action_layout


def rot6d_to_matrix(d6: torch.Tensor) -> torch.Tensor:
    """(..., 6) first two columns -> (..., 3, 3) (Gram-Schmidt)."""
    a1, a2 = d6[..., :3], d6[..., 3:6]
    b1 = torch.nn.functional.normalize(a1, dim=-1)
    b2 = torch.nn.functional.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1)
    return torch.stack([b1, b2, torch.cross(b1, b2, dim=-1)], dim=-1)


def geodesic_deg(Ra: torch.Tensor, Rb: torch.Tensor) -> torch.Tensor:
    cos = ((Ra.transpose(-1, -2) @ Rb).diagonal(dim1=-2, dim2=-1).sum(-1) - 1) / 2
    return torch.rad2deg(torch.arccos(cos.clamp(-1.0, 1.0)))


def action_errors(policy: HommiPolicy, pred: torch.Tensor, target: torch.Tensor) -> dict[str, float]:
    """Sums (not means) of per-sample errors, plus ``n``: callers add them up across batches and divide."""
    lay = action_layout(policy.cfg.action_space)
    pred, target = pred.float(), target.float()
    out: dict[str, float] = {"n": float(pred.shape[0])}
    pos = [
        (pred[..., lay.slice(f"{s}_pos")] - target[..., lay.slice(f"{s}_pos")]).norm(dim=-1) for s in ("left", "right")
    ]
    out["position_mm"] = float((torch.stack(pos).mean(dim=(0, 2)) * 1e3).sum())
    rot = [
        geodesic_deg(
            rot6d_to_matrix(pred[..., lay.slice(f"{s}_rot6d")]), rot6d_to_matrix(target[..., lay.slice(f"{s}_rot6d")])
        )
        for s in ("left", "right")
    ]
    out["rotation_deg"] = float(torch.stack(rot).mean(dim=(0, 2)).sum())
    if lay.has("look_at"):
        la = (pred[..., lay.slice("look_at")] - target[..., lay.slice("look_at")]).norm(dim=-1)
        out["look_at_mm"] = float((la.mean(dim=1) * 1e3).sum())
    w = (pred[..., lay.slice("widths")] - target[..., lay.slice("widths")]).abs()
    out["width_mm"] = float((w.mean(dim=(1, 2)) * 1e3).sum())
    pn = policy.normalizer.normalize(pred, "action")
    tn = policy.normalizer.normalize(target, "action")
    out["action_mse"] = float(((pn - tn) ** 2).mean(dim=(1, 2)).sum())
    return out


@torch.no_grad()
def evaluate(
    policy: HommiPolicy,
    batches: Iterable[Mapping[str, torch.Tensor]],
    *,
    seed: int = 0,
    sample_batches: int | None = None,
    autocast: torch.dtype | None = None,
) -> dict[str, float]:
    """Mean held-out loss over ``batches`` and action errors over the first ``sample_batches`` of them
    (``None``: all). Deterministic: noise comes from a generator seeded with ``seed``. ``policy`` should be in
    ``eval()`` mode (the EMA model)."""
    dev = next(policy.parameters()).device
    gen = torch.Generator(device="cpu").manual_seed(seed)
    loss_sum, n_loss = 0.0, 0
    sums: dict[str, float] = {}
    for i, batch in enumerate(batches):
        b = batch["action"].shape[0]
        ctx = (
            torch.autocast(dev.type, dtype=autocast)
            if autocast is not None
            else torch.autocast(dev.type, enabled=False)
        )
        with ctx:
            loss = policy.compute_loss(batch, generator=_device_generator(gen, dev))
        loss_sum += float(loss) * b
        n_loss += b
        if sample_batches is None or i < sample_batches:
            noise = torch.randn(policy.noise_shape(b), generator=gen).to(dev)
            with ctx:
                pred = policy.sample(batch, noise)
            for k, v in action_errors(policy, pred, batch["action"]).items():
                sums[k] = sums.get(k, 0.0) + v
    out = {"loss": loss_sum / max(1, n_loss)}
    n = sums.pop("n", 0.0)
    out.update({k: v / n for k, v in sums.items()} if n else {})
    return out


def _device_generator(cpu_gen: torch.Generator, dev: torch.device) -> torch.Generator:
    if dev.type == "cpu":
        return cpu_gen
    g = torch.Generator(device=dev)
    g.manual_seed(int(torch.randint(0, 2**62, (1,), generator=cpu_gen)))
    return g


__all__ = ["action_errors", "evaluate", "geodesic_deg", "rot6d_to_matrix"]
