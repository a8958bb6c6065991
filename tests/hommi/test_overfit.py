"""A tiny policy overfits a handful of synthetic samples, with gradients reaching every branch."""

from __future__ import annotations

import torch
from torch import nn

from hommi.config import PolicyConfig, get_config, shrink
from hommi.model.normalizer import NormalizerStats
from hommi.model.policy import HommiPolicy, batch_to_tensors
from hommi.representation.model_inputs import collate
from hommi.synthetic import synthetic_training_samples


def small_images(cfg: PolicyConfig) -> PolicyConfig:
    """``tiny`` with 32 px wrists and a 64 px head (4 x 4 patches, 8 tokens): same code paths, 6x faster."""
    m = cfg.model
    model = m.model_copy(
        update={
            "wrist": m.wrist.model_copy(update={"image_size": 32}),
            "head": m.head.model_copy(update={"image_size": 64, "num_tokens": 8}),
        }
    )
    return cfg.model_copy(update={"model": type(m).model_validate(model.model_dump())})


class BranchGrads:
    """Forward hooks that keep the outputs of each branch and report whether a gradient reached them."""

    def __init__(self, policy: HommiPolicy) -> None:
        enc = policy.obs_encoder
        assert enc.head_pool is not None
        self.outputs: dict[str, list[torch.Tensor]] = {}
        for name, module in (
            ("image_encoder", enc.image_encoder),
            ("head_pool", enc.head_pool),
            ("proprio_mlp", enc.proprio_mlp),
            ("dit_cond", policy.denoiser.blocks[0].ada),
        ):
            module.register_forward_hook(self._hook(name))

    def _hook(self, name: str):  # type: ignore[no-untyped-def]
        def hook(_m: nn.Module, _inp: object, out: torch.Tensor) -> None:
            out.retain_grad()
            self.outputs.setdefault(name, []).append(out)

        return hook


def test_tiny_policy_overfits_and_every_branch_gets_gradients() -> None:
    cfg = small_images(get_config("tiny"))
    m = cfg.model
    np_batch = collate(synthetic_training_samples(m, 4, seed=0))
    torch.manual_seed(0)
    policy = HommiPolicy(m, NormalizerStats.fit_samples(np_batch, m), train=cfg.train)
    batch = batch_to_tensors(np_batch)

    def eval_loss() -> float:
        with torch.no_grad():
            g = torch.Generator().manual_seed(123)
            return float(policy.compute_loss(batch, generator=g, input_perturbation=0.0, n_noise_samples=16))

    opt = torch.optim.AdamW(policy.parameters(), lr=3e-3, weight_decay=0.0)
    start = eval_loss()
    for _ in range(150):
        loss = policy.compute_loss(batch)  # the paper's options: perturbation 0.1, 8 noise samples
        opt.zero_grad()
        loss.backward()
        opt.step()
    end = eval_loss()
    assert start > 0.5
    assert end < start / 10, f"loss only went from {start:.3f} to {end:.3f}"

    hooks = BranchGrads(policy)
    opt.zero_grad()
    policy.compute_loss(batch).backward()
    # the shared encoder runs once per resolution: wrists (224 -> 32 here) and the head (512 -> 64 here)
    assert len(hooks.outputs["image_encoder"]) == 2
    for name, outs in hooks.outputs.items():
        for out in outs:
            assert out.grad is not None and out.grad.abs().sum() > 0, f"no gradient reached {name}"
    wrist_tokens, head_tokens = hooks.outputs["image_encoder"]
    assert wrist_tokens.grad is not None and wrist_tokens.grad[:, 0].abs().sum() > 0  # CLS of the wrists
    assert head_tokens.grad is not None and head_tokens.grad[:, 5:].abs().sum() > 0  # head patch tokens
    groups = {
        "vision backbone": policy.obs_encoder.image_encoder,
        "head attention pooling": policy.obs_encoder.head_pool,
        "proprioception MLP": policy.obs_encoder.proprio_mlp,
        "DiT": policy.denoiser,
    }
    for name, module in groups.items():
        assert module is not None
        total = sum(float(p.grad.abs().sum()) for p in module.parameters() if p.grad is not None)
        assert total > 0, f"{name} parameters got no gradient"
    patch = policy.obs_encoder.image_encoder.vit.patch_embed.proj.weight
    assert patch.grad is not None and patch.grad.abs().sum() > 0


def test_shrink_keeps_the_representation() -> None:
    a, b = get_config("hommi").model, shrink(get_config("hommi")).model
    assert (a.cameras, a.action_space, a.head.mode, a.head.num_tokens) == (
        b.cameras,
        b.action_space,
        b.head.mode,
        b.head.num_tokens,
    )
