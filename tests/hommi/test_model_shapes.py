"""Shapes and dtypes of every config: the full-size ones on the meta device, the tiny ones on the CPU."""

from __future__ import annotations

import pytest
import torch

from hommi.config import PRESETS, get_config
from hommi.model.normalizer import NormalizerStats
from hommi.model.policy import HommiPolicy, batch_to_tensors
from hommi.representation.model_inputs import collate
from hommi.representation.model_layout import action_layout, proprio_layout
from hommi.representation.validation import obs_spec
from hommi.synthetic import synthetic_training_samples

FULL = ["hommi", "wrist_only", "rgb_only", "head_only", "no_active_neck"]
TINY = [n for n in PRESETS if n.startswith("tiny")]


def meta_batch(name: str, b: int) -> dict[str, torch.Tensor]:
    m = get_config(name).model
    t, dev = m.obs_steps, "meta"
    out = {}
    for cam in m.cameras:
        s = m.image_size(cam)
        out[f"rgb/{cam}"] = torch.empty(b, t, s, s, 3, dtype=torch.uint8, device=dev)
    if m.head.mode == "points3d":
        k = m.head.num_tokens
        out["head_patch_index"] = torch.empty(b, t, k, dtype=torch.int64, device=dev)
        out["head_points"] = torch.empty(b, t, k, 3, device=dev)
        out["head_keep"] = torch.empty(b, t, k, dtype=torch.bool, device=dev)
    out["proprio"] = torch.empty(b, t, proprio_layout(m.proprio_has_head_pose).dim, device=dev)
    out["action"] = torch.empty(b, m.action_horizon, action_layout(m.action_space).dim, device=dev)
    return out


@pytest.mark.parametrize("name", FULL)
def test_full_size_configs_on_the_meta_device(name: str) -> None:
    cfg = get_config(name)
    m = cfg.model
    with torch.device("meta"):
        policy = HommiPolicy(m, NormalizerStats.unit(m), train=cfg.train, load_encoder_weights=False)
    batch = meta_batch(name, b=2)
    cond = policy.encode(batch)
    enc = policy.obs_encoder
    wrist = 2 * 768 if m.wrist.enabled else 0
    head = {"points3d": m.head.embed_dim, "rgb2d": 768, "none": 0}[m.head.mode]
    assert enc.step_dim == wrist + head + m.proprio.embed_dim
    assert cond.shape == (2, m.obs_steps * enc.step_dim)
    d = action_layout(m.action_space).dim
    eps = policy.denoiser(torch.empty(2, 32, d, device="meta"), torch.empty(2, device="meta"), cond)
    assert eps.shape == (2, 32, d) and eps.dtype == torch.float32
    loss = policy.compute_loss(batch)
    assert loss.shape == () and loss.dtype == torch.float32
    n_vit = sum(p.numel() for p in enc.image_encoder.parameters())
    n_dit = sum(p.numel() for p in policy.denoiser.parameters())
    assert 85.5e6 < n_vit < 85.8e6  # DINOv3 ViT-B/16 with q/v biases
    # 10 blocks of width 768 (~7.1 M each) plus, as in the authors' ActionDiT, every block's adaLN reading the whole
    # condition (2 obs steps x step_dim + 256 timestep features) -> 6 x 768: 10 x 4.9k x 4.6k ~ 230 M.
    cond_dim = m.obs_steps * enc.step_dim + m.dit.timestep_embed_dim
    n_ada = 10 * (cond_dim * 6 * 768 + 6 * 768) + (cond_dim * 2 * 768 + 2 * 768)
    assert 75e6 < n_dit - n_ada < 80e6, (n_dit, n_ada)  # blocks 10 x 12 x 768^2, action and timestep MLPs
    assert len(policy.denoiser.blocks) == 10


@pytest.mark.parametrize("name", TINY)
def test_tiny_configs_train_and_sample_on_the_cpu(name: str) -> None:
    cfg = get_config(name)
    m = cfg.model
    np_batch = collate(synthetic_training_samples(m, 2, seed=1))
    spec = obs_spec(m)
    for key, shape in spec.items():
        if key.startswith("rgb/"):
            assert np_batch[key].shape == (2, m.obs_steps, *shape) and np_batch[key].dtype.name == "uint8"
    torch.manual_seed(0)
    policy = HommiPolicy(m, NormalizerStats.fit_samples(np_batch, m), train=cfg.train)
    batch = batch_to_tensors(np_batch)
    loss = policy.compute_loss(batch, n_noise_samples=2)
    assert loss.dtype == torch.float32 and torch.isfinite(loss)
    loss.backward()
    with torch.no_grad():
        out = policy.sample({k: v for k, v in batch.items() if k != "action"}, torch.randn(policy.noise_shape(2)))
    assert out.shape == (2, 32, action_layout(m.action_space).dim) and out.dtype == torch.float32
    assert torch.isfinite(out).all()


def test_obs_spec_of_the_paper_config() -> None:
    assert obs_spec(get_config("hommi").model) == {
        "rgb/wrist_left": (224, 224, 3),
        "rgb/wrist_right": (224, 224, 3),
        "rgb/head": (512, 512, 3),
        "pointmap/head": (32, 32, 3),
    }
    assert obs_spec(get_config("wrist_only").model) == {
        "rgb/wrist_left": (224, 224, 3),
        "rgb/wrist_right": (224, 224, 3),
    }
    assert obs_spec(get_config("rgb_only").model)["rgb/head"] == (224, 224, 3)
    assert "rgb/wrist_left" not in obs_spec(get_config("head_only").model)
