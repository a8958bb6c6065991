"""Checkpoints: safetensors + JSON round trip, EMA choice, refusal of mismatched configs and files."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file, save_file

from hommi.checkpoint import (
    CONFIG_FILE,
    EMA_FILE,
    MODEL_FILE,
    NORMALIZER_FILE,
    CheckpointError,
    CheckpointMismatch,
    load_checkpoint,
    save_checkpoint,
)
from hommi.config import PolicyConfig, get_config
from hommi.make_checkpoint import main as make_checkpoint_main
from hommi.make_checkpoint import random_policy
from hommi.model.policy import HommiPolicy, batch_to_tensors
from hommi.representation.model_inputs import collate
from hommi.synthetic import synthetic_training_samples


def sample_outputs(policy: HommiPolicy, cfg: PolicyConfig) -> torch.Tensor:
    batch = batch_to_tensors(collate(synthetic_training_samples(cfg.model, 1, seed=7)))
    batch.pop("action")
    noise = torch.randn(policy.noise_shape(1), generator=torch.Generator().manual_seed(0))
    with torch.no_grad():
        return policy.eval().sample(batch, noise)


def test_round_trip_restores_weights_normalizer_and_config(tmp_path: Path, tiny: PolicyConfig) -> None:
    policy = random_policy(tiny, seed=1)
    with torch.no_grad():  # make the zero-initialised output layers non-trivial
        for p in policy.denoiser.parameters():
            p.add_(0.01 * torch.randn_like(p))
    save_checkpoint(tmp_path / "c", tiny, policy, info={"step": 12})
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == [CONFIG_FILE, MODEL_FILE, NORMALIZER_FILE]
    loaded = load_checkpoint(tmp_path / "c")
    assert loaded.config == tiny and loaded.weights == "model" and loaded.info == {"step": 12}
    assert loaded.policy.normalizer.stats.to_json() == policy.normalizer.stats.to_json()
    for k, v in policy.state_dict().items():
        torch.testing.assert_close(loaded.policy.state_dict()[k], v, rtol=0, atol=0)
    torch.testing.assert_close(sample_outputs(loaded.policy, tiny), sample_outputs(policy, tiny), rtol=0, atol=0)


def test_ema_weights_are_preferred_when_present(tmp_path: Path, tiny: PolicyConfig) -> None:
    policy = random_policy(tiny, seed=2)
    ema = random_policy(tiny, seed=3)
    save_checkpoint(tmp_path / "c", tiny, policy, ema=ema)
    auto = load_checkpoint(tmp_path / "c")
    assert auto.weights == "ema"
    w = "denoiser.action_encoder.0.weight"
    torch.testing.assert_close(auto.policy.state_dict()[w], ema.state_dict()[w])
    model = load_checkpoint(tmp_path / "c", weights="model")
    torch.testing.assert_close(model.policy.state_dict()[w], policy.state_dict()[w])
    (tmp_path / "c" / EMA_FILE).unlink()
    with pytest.raises(CheckpointError, match="weights='ema'"):
        load_checkpoint(tmp_path / "c", weights="ema")


def test_checkpoint_files_are_json_and_safetensors_only(tiny_checkpoint: Path) -> None:
    for p in tiny_checkpoint.iterdir():
        assert p.suffix in (".json", ".safetensors"), p
        if p.suffix == ".json":
            json.loads(p.read_text())
        else:
            assert load_file(str(p))  # safetensors: no pickle involved


def test_a_mismatched_config_is_refused_with_the_differences(tiny_checkpoint: Path) -> None:
    with pytest.raises(CheckpointMismatch, match=r"action_space: 'look_at' vs 'grippers'.*head\.mode"):
        load_checkpoint(tiny_checkpoint, expected=get_config("tiny_wrist_only"))
    with pytest.raises(CheckpointMismatch, match=r"dit\.dim: 32 vs 768"):
        load_checkpoint(tiny_checkpoint, expected=get_config("hommi"))
    ok = load_checkpoint(tiny_checkpoint, expected=get_config("tiny_no_active_neck"))
    assert ok.config.name == "tiny_no_active_neck" and ok.config.inference.neck == "hold"


def test_inference_step_count_may_differ(tiny_checkpoint: Path, tiny: PolicyConfig) -> None:
    m = tiny.model
    fewer = tiny.model_copy(
        update={"model": m.model_copy(update={"diffusion": m.diffusion.model_copy(update={"num_inference_steps": 4})})}
    )
    assert load_checkpoint(tiny_checkpoint, expected=fewer).config.model.diffusion.num_inference_steps == 4


def test_weights_from_another_config_are_refused(tmp_path: Path, tiny_checkpoint: Path) -> None:
    ckpt = tmp_path / "c"
    shutil.copytree(tiny_checkpoint, ckpt)
    other = tmp_path / "other"
    from hommi.make_checkpoint import make_random_checkpoint

    make_random_checkpoint("tiny_head_only", other)
    shutil.copy(other / MODEL_FILE, ckpt / MODEL_FILE)
    with pytest.raises(CheckpointMismatch, match="different model config"):
        load_checkpoint(ckpt, weights="model")


def test_tampered_weights_name_the_bad_tensors(tmp_path: Path, tiny_checkpoint: Path) -> None:
    ckpt = tmp_path / "c"
    shutil.copytree(tiny_checkpoint, ckpt)
    from safetensors import safe_open

    with safe_open(str(ckpt / MODEL_FILE), framework="pt") as f:
        meta = f.metadata()
    state = load_file(str(ckpt / MODEL_FILE))
    state.pop("denoiser.action_decoder.2.bias")
    state["extra.weight"] = torch.zeros(1)
    save_file(state, str(ckpt / MODEL_FILE), metadata=meta)
    with pytest.raises(CheckpointError, match=r"missing: denoiser\.action_decoder\.2\.bias.*unexpected: extra\.weight"):
        load_checkpoint(ckpt, weights="model")


def test_broken_or_missing_files_are_clear_errors(tmp_path: Path, tiny_checkpoint: Path) -> None:
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "nowhere")
    ckpt = tmp_path / "c"
    shutil.copytree(tiny_checkpoint, ckpt)
    (ckpt / NORMALIZER_FILE).write_text(
        '{"format_version": 1, "action": {"min": [0], "max": [1], "kinds": ["range"]},'
        ' "proprio": {"min": [0], "max": [1], "kinds": ["range"]}}'
    )
    with pytest.raises(CheckpointError, match=r"normalizer\.json.*columns"):
        load_checkpoint(ckpt)
    data = json.loads((ckpt / CONFIG_FILE).read_text())
    data["format_version"] = 99
    (ckpt / CONFIG_FILE).write_text(json.dumps(data))
    with pytest.raises(CheckpointError, match="format"):
        load_checkpoint(ckpt)


def test_make_checkpoint_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert make_checkpoint_main(["--config", "tiny_wrist_only", "--out", str(tmp_path / "w"), "--seed", "3"]) == 0
    assert json.loads(capsys.readouterr().out)["config"] == "tiny_wrist_only"
    loaded = load_checkpoint(tmp_path / "w", expected=get_config("tiny_wrist_only"))
    assert loaded.weights == "ema" and loaded.info["kind"] == "random-init"
