"""DDIM: the paper's schedule, parity with diffusers' DDIMScheduler, deterministic sampling."""

from __future__ import annotations

import pytest
import torch

from hommi.config import DiffusionConfig
from hommi.model.ddim import DDIMSchedule


@pytest.fixture(scope="module")
def reference():  # type: ignore[no-untyped-def]
    diffusers = pytest.importorskip("diffusers")
    sched = diffusers.DDIMScheduler(
        num_train_timesteps=100,
        beta_schedule="squaredcos_cap_v2",
        clip_sample=True,
        set_alpha_to_one=True,
        steps_offset=0,
        prediction_type="epsilon",
    )
    sched.set_timesteps(16)
    return sched


def test_leading_spacing_starts_at_90() -> None:
    s = DDIMSchedule(DiffusionConfig())
    assert s.timesteps() == [90, 84, 78, 72, 66, 60, 54, 48, 42, 36, 30, 24, 18, 12, 6, 0]
    assert s.timesteps(4)[0] == 75


def test_schedule_matches_diffusers(reference) -> None:  # type: ignore[no-untyped-def]
    s = DDIMSchedule(DiffusionConfig())
    assert s.timesteps() == reference.timesteps.tolist()
    torch.testing.assert_close(s.betas, reference.betas, rtol=0, atol=0)
    torch.testing.assert_close(s.alphas_cumprod, reference.alphas_cumprod, rtol=0, atol=0)
    x0, noise = torch.randn(5, 32, 23), torch.randn(5, 32, 23)
    t = torch.tensor([0, 17, 50, 90, 99])
    torch.testing.assert_close(s.add_noise(x0, noise, t), reference.add_noise(x0, noise, t), rtol=1e-6, atol=1e-6)


def test_sampling_loop_matches_diffusers(reference) -> None:  # type: ignore[no-untyped-def]
    """The same noise-prediction function gives the same trajectory (with clipping active)."""
    s = DDIMSchedule(DiffusionConfig())
    w = torch.randn(23, 23) * 0.3

    def eps_fn(x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        return torch.tanh(x @ w) * (1 + t.view(-1, 1, 1) / 100)

    noise = torch.randn(3, 32, 23, generator=torch.Generator().manual_seed(0))
    ours = s.sample(eps_fn, noise)
    x = noise.clone()
    for t in reference.timesteps:
        x = reference.step(eps_fn(x, torch.full((3,), float(t))), int(t), x).prev_sample
    torch.testing.assert_close(ours, x, rtol=1e-5, atol=1e-5)
    assert ours.abs().max() <= 1.0 + 1e-6  # clip_sample keeps x0 inside [-1, 1]


def test_sampling_is_deterministic_with_a_fixed_generator() -> None:
    s = DDIMSchedule(DiffusionConfig())

    def run(seed: int) -> torch.Tensor:
        noise = torch.randn(2, 32, 23, generator=torch.Generator().manual_seed(seed))
        return s.sample(lambda x, t: 0.5 * x, noise)

    torch.testing.assert_close(run(3), run(3), rtol=0, atol=0)
    assert not torch.allclose(run(3), run(4))
