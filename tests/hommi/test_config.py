"""Presets, validation and the architecture fields a checkpoint must match."""

from __future__ import annotations

import pytest

from common.errors import ConfigError
from hommi.config import (
    PRESETS,
    ModelConfig,
    PolicyConfig,
    config_from_json,
    get_config,
)
from hommi.representation.model_layout import action_layout, proprio_layout


def test_paper_preset_matches_the_appendix() -> None:
    m = get_config("hommi").model
    assert (m.obs_steps, m.action_horizon, m.dt_ns) == (2, 32, 50_000_000)
    assert (m.dit.dim, m.dit.depth, m.dit.num_heads, m.dit.mlp_ratio) == (768, 10, 12, 4.0)
    assert (m.diffusion.num_train_timesteps, m.diffusion.num_inference_steps) == (100, 16)
    assert m.encoder.timm_name == "vit_base_patch16_dinov3_qkvb"
    assert (m.wrist.image_size, m.head.image_size, m.head.grid, m.head.num_tokens) == (224, 512, 32, 512)
    t = get_config("hommi").train
    assert (t.input_perturbation, t.n_noise_samples, t.lr, t.encoder_lr) == (0.1, 8, 7.5e-5, 7.5e-6)
    assert action_layout(m.action_space).dim == 23


@pytest.mark.parametrize(
    ("name", "cameras", "action_dim", "proprio_dim"),
    [
        ("hommi", ("wrist_left", "wrist_right", "head"), 23, 20),
        ("wrist_only", ("wrist_left", "wrist_right"), 20, 20),
        ("rgb_only", ("wrist_left", "wrist_right", "head"), 29, 29),
        ("head_only", ("head",), 23, 20),
        ("no_active_neck", ("wrist_left", "wrist_right", "head"), 23, 20),
    ],
)
def test_baselines_inputs_and_outputs(name: str, cameras: tuple[str, ...], action_dim: int, proprio_dim: int) -> None:
    for cfg in (get_config(name), get_config("tiny" if name == "hommi" else f"tiny_{name}")):
        assert cfg.model.cameras == cameras
        assert action_layout(cfg.model.action_space).dim == action_dim
        assert proprio_layout(cfg.model.proprio_has_head_pose).dim == proprio_dim


def test_no_active_neck_serves_hommi_checkpoints() -> None:
    assert get_config("no_active_neck").model == get_config("hommi").model
    assert get_config("no_active_neck").inference.neck == "hold"
    assert get_config("tiny_no_active_neck").model == get_config("tiny").model


def test_json_round_trip_of_every_preset() -> None:
    for cfg in PRESETS.values():
        assert config_from_json(cfg.model_dump(mode="json")) == cfg


def test_architecture_ignores_init_and_inference_only_fields() -> None:
    m = get_config("hommi").model
    other = m.model_copy(
        update={
            "encoder": m.encoder.model_copy(update={"weights": "/x.pth", "grad_checkpointing": True}),
            "diffusion": m.diffusion.model_copy(update={"num_inference_steps": 8}),
        }
    )
    assert other.architecture_dict() == m.architecture_dict()
    assert get_config("tiny").model.architecture_dict() != m.architecture_dict()


def test_unknown_preset_lists_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match=r"unknown HoMMI policy config 'hommy'; valid: .*'hommi'.*'tiny'"):
        get_config("hommy")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"head": {"num_tokens": 2000}}, "num_tokens"),
        ({"wrist": {"image_size": 200}}, "multiple of the patch size"),
        ({"wrist": {"enabled": False}, "head": {"mode": "none"}}, "at least one camera"),
        ({"dit": {"dim": 100, "num_heads": 12}}, "divisible"),
        ({"diffusion": {"num_inference_steps": 200}}, "exceeds"),
        ({"head": {"gripper_forward_axis": (0.0, 0.0, 0.0)}}, "non-zero"),
        ({"bogus": 1}, "bogus"),
    ],
)
def test_invalid_model_configs_are_rejected(change: dict, message: str) -> None:
    data = get_config("hommi").model_dump()
    for k, v in change.items():
        data["model"][k] = {**data["model"][k], **v} if isinstance(v, dict) and k in data["model"] else v
    with pytest.raises(ConfigError, match=message):
        config_from_json(data)


def test_configs_are_frozen() -> None:
    cfg = PolicyConfig()
    with pytest.raises(ValueError, match="frozen"):
        cfg.name = "x"  # type: ignore[misc]
    assert isinstance(cfg.model, ModelConfig)
