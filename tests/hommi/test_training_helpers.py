"""Training-side helpers the later training issue relies on: EMA, optimiser groups, normalizer fitting."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hommi.config import PolicyConfig
from hommi.make_checkpoint import random_policy
from hommi.model.ema import Ema
from hommi.model.normalizer import ColumnStats, Normalizer, NormalizerStats
from hommi.model.policy import batch_to_tensors
from hommi.representation.model_inputs import collate
from hommi.representation.model_layout import action_layout
from hommi.synthetic import synthetic_training_samples


def test_optimizer_groups_split_backbone_lr_and_decay(tiny: PolicyConfig) -> None:
    policy = random_policy(tiny)
    groups = policy.optimizer_groups()
    n = sum(len(g["params"]) for g in groups)
    assert n == sum(1 for p in policy.parameters() if p.requires_grad)
    backbone = {id(p) for p in policy.obs_encoder.image_encoder.parameters()}
    for g in groups:
        is_bb = {id(p) in backbone for p in g["params"]}
        assert len(is_bb) == 1
        assert g["lr"] == (tiny.train.encoder_lr if is_bb.pop() else tiny.train.lr)
        assert g["weight_decay"] in (0.0, tiny.train.weight_decay)
    decayed = [p for g in groups if g["weight_decay"] > 0 for p in g["params"]]
    assert decayed and all(p.ndim >= 2 for p in decayed)
    torch.optim.AdamW(groups, betas=tiny.train.betas)  # accepted as is


def test_ema_follows_the_umi_schedule(tiny: PolicyConfig) -> None:
    policy = random_policy(tiny)
    ema = Ema(policy, tiny.train)
    assert ema.decay() == 0.0  # step 0 copies
    w = "denoiser.action_encoder.0.weight"
    with torch.no_grad():
        policy.state_dict()[w].add_(1.0)
    ema.update(policy)
    torch.testing.assert_close(ema.model.state_dict()[w], policy.state_dict()[w])
    before = ema.model.state_dict()[w].clone()
    with torch.no_grad():
        policy.state_dict()[w].add_(1.0)
    d = ema.decay()
    assert 0.0 < d < 1.0
    ema.update(policy)
    torch.testing.assert_close(ema.model.state_dict()[w], d * before + (1 - d) * policy.state_dict()[w])
    ema.step = 10**9
    assert ema.decay() == pytest.approx(tiny.train.ema_max_decay)


def test_normalizer_maps_fitted_ranges_to_unit_and_keeps_rot6d(tiny: PolicyConfig) -> None:
    m = tiny.model
    batch = collate(synthetic_training_samples(m, 3))
    stats = NormalizerStats.fit_samples(batch, m)
    norm = Normalizer(stats)
    a = batch_to_tensors(batch)["action"]
    x = norm.normalize(a, "action")
    lay = action_layout(m.action_space)
    wide = torch.tensor((lay.kinds() == "range") & (stats.action.max - stats.action.min > 1e-3))
    assert wide.sum() >= 8  # positions, look-at, widths vary in the synthetic data
    torch.testing.assert_close(x[..., wide].amin(dim=(0, 1)), -torch.ones(int(wide.sum())), atol=1e-5, rtol=0)
    torch.testing.assert_close(x[..., wide].amax(dim=(0, 1)), torch.ones(int(wide.sum())), atol=1e-5, rtol=0)
    for name in ("left_rot6d", "right_rot6d"):
        torch.testing.assert_close(x[..., lay.slice(name)], a[..., lay.slice(name)])
    torch.testing.assert_close(norm.unnormalize(x, "action"), a, atol=1e-5, rtol=1e-5)
    assert NormalizerStats.from_json(stats.to_json()).to_json() == stats.to_json()


def test_constant_columns_are_centred_not_blown_up() -> None:
    s = ColumnStats(min=np.array([0.5, 0.0]), max=np.array([0.5, 2.0]), kinds=("range", "range"))
    scale, offset = s.scale_offset()
    np.testing.assert_allclose(scale, [1.0, 1.0])
    np.testing.assert_allclose(0.5 * scale + offset, [0.0, -0.5])
    with pytest.raises(ValueError, match="max < min"):
        ColumnStats(min=np.array([1.0]), max=np.array([0.0]), kinds=("range",))


class _RecoverInputNoise(torch.nn.Module):
    """A 'perfect' denoiser for the *network input*: returns the noise that built x_t (it is told x0)."""

    def __init__(self, policy, x0: torch.Tensor) -> None:  # type: ignore[no-untyped-def]
        super().__init__()
        self.ac = policy.schedule.alphas_cumprod
        self.x0 = x0

    def forward(self, x_t: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        a = self.ac[t.long()].view(-1, 1, 1)
        return (x_t - a.sqrt() * self.x0) / (1 - a).sqrt()


@pytest.mark.parametrize("p", [0.0, 0.1])
def test_input_perturbation_keeps_the_unperturbed_noise_as_target(tiny: PolicyConfig, p: float) -> None:
    """DDPM-IP: x_t is built from noise + p * randn, the target is noise; so the loss of a denoiser that
    recovers the input noise exactly is p^2 * E[randn^2] (0 without perturbation). k = 8 repeats."""
    policy = random_policy(tiny)
    batch = batch_to_tensors(collate(synthetic_training_samples(tiny.model, 2)))
    k = 8
    x0 = policy.normalizer.normalize(batch["action"], "action").repeat_interleave(k, dim=0)
    policy.denoiser = _RecoverInputNoise(policy, x0)  # type: ignore[assignment]
    loss = float(policy.compute_loss(batch, generator=torch.Generator().manual_seed(0), input_perturbation=p))
    assert loss == pytest.approx(p**2, rel=0.1, abs=1e-6)


def test_training_state_restores_each_ranks_rng(tiny: PolicyConfig, tmp_path, caplog: pytest.LogCaptureFixture) -> None:
    """Rank r restores the state rank r saved; another world size (or an old single-state checkpoint read by
    two ranks) re-seeds with a warning; an old checkpoint (``rng.cpu``) still resumes one process exactly."""
    import json

    from safetensors.torch import load_file, save_file

    from hommi.training.optim import make_optimizer, make_scheduler
    from hommi.training.state import Progress, load_training_state, save_training_state

    policy = random_policy(tiny)
    opt = make_optimizer(policy, tiny.train, world_size=1)
    sched = make_scheduler(opt, 10, tiny.train)
    states = []
    for r in range(2):
        torch.manual_seed(100 + r)
        states.append({"cpu": torch.get_rng_state()})
    path = save_training_state(tmp_path / "latest", tiny, policy, None, opt, sched, Progress(step=3), {}, states)

    def draw_after(**kw: int) -> torch.Tensor:
        torch.manual_seed(0)
        load_training_state(path, policy, None, opt, sched, **kw)
        return torch.rand(4)

    def expected(r: int) -> torch.Tensor:
        torch.set_rng_state(states[r]["cpu"])
        return torch.rand(4)

    for r in range(2):
        want = expected(r)
        assert torch.equal(draw_after(rank=r, world_size=2), want)
    with caplog.at_level("WARNING", logger="hommi.training"):
        a, b = draw_after(rank=0, world_size=1, seed=5), draw_after(rank=0, world_size=1, seed=5)
    assert torch.equal(a, b) and "not exact" in caplog.text  # deterministic re-seed, and said so
    t = load_file(str(path / "train_state.safetensors"))
    legacy = {k: v for k, v in t.items() if not k.startswith("rng.")} | {"rng.cpu": states[1]["cpu"]}
    save_file(legacy, str(path / "train_state.safetensors"))
    meta = json.loads((path / "train_state.json").read_text())
    del meta["rng_world_size"]
    (path / "train_state.json").write_text(json.dumps(meta))
    caplog.clear()
    with caplog.at_level("WARNING", logger="hommi.training"):
        want = expected(1)
        assert torch.equal(draw_after(rank=0, world_size=1), want) and "not exact" not in caplog.text
        draw_after(rank=1, world_size=2)
    assert "not exact" in caplog.text
