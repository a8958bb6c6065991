"""Training end to end on CPU: memorise and sample, resume bit-identically, the CLI and its outputs, torchrun
(DDP, gloo, 2 processes), offline evaluation, and the encoder-initialisation guard."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from common.errors import ConfigError
from hommi.checkpoint import load_checkpoint
from hommi.config import PolicyConfig, _update, get_config
from hommi.data.store import DatasetWriter
from hommi.data.synthetic import synthetic_episode
from hommi.evaluation.offline import evaluate_checkpoint
from hommi.model.policy import batch_to_tensors
from hommi.representation.model_inputs import collate
from hommi.training.loop import Trainer

REPO = Path(__file__).resolve().parents[2]

#: tiny, with 32 px cameras (2 x 2 head patches, 4 tokens) and a 64-wide DiT: the same code paths.
NET = {"wrist": {"image_size": 32}, "head": {"image_size": 32, "num_tokens": 4}, "dit": {"dim": 64, "num_heads": 2}}


def cfg_for(**train: object) -> PolicyConfig:
    base = {"num_workers": 0, "log_every_steps": 5, "sampler": {"val_ratio": 0.0, "query_period_s": 0.3}}
    base.update(train)
    return _update(get_config("tiny"), model=NET, train=base)


@pytest.fixture(scope="module")
def data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two episodes with different goals; 3 samples each at the 0.3 s query period."""
    path = tmp_path_factory.mktemp("train") / "d.zarr"
    with DatasetWriter(path, step_rate_hz=60.0) as w:
        for s in range(2):
            w.add_episode(synthetic_episode(150, seed=s, wrist_size=32, head_size=32))
    return path


def test_training_refuses_a_random_init_dinov3(tmp_path: Path, data: Path) -> None:
    with pytest.raises(ConfigError, match=r"random initialisation.*--allow-random-encoder"):
        Trainer(get_config("hommi"), [str(data)], tmp_path / "run")


@pytest.mark.integration
@pytest.mark.timeout(900)  # ~1 min on an idle 2-core machine; 4-5.5 min measured under load 20
def test_tiny_trains_then_samples_the_training_trajectories(tmp_path: Path) -> None:
    """Memorisation through the real pipeline (dataset -> Trainer -> checkpoint -> DDIM + un-normalise): one
    sample from each of two episodes with different goals (targets ~65 mm apart on average over the horizon).
    Stated tolerance, measured on the tiny network after 1000 CPU steps: each sampled left-gripper trajectory
    is within 60 mm (mean over the horizon) of its own target and nearer to it than to the other sample's
    target, for several noise seeds (the conditioning is used; an unconditional model would pick either mode).
    The tiny DiT (64 wide) memorises slowly: its ε-MSE at mid noise levels reaches ~0.003 after 1000 steps."""
    path = tmp_path / "two.zarr"
    with DatasetWriter(path, step_rate_hz=60.0) as w:
        for s in range(2):
            w.add_episode(synthetic_episode(100, seed=s, wrist_size=32, head_size=32))
    cfg = _update(
        cfg_for(
            epochs=1000, batch_size=2, lr=3e-3, encoder_lr=3e-3, lr_warmup_steps=10, val_every_epochs=10_000,
            checkpoint_every_epochs=10_000, log_every_steps=100, augment={"enabled": False},
            sampler={"val_ratio": 0.0, "query_period_s": 1.0},
        ),
        model={"wrist": {"eval_crop": 1.0}},  # no train-time crops, so no eval crop either
    )  # fmt: skip
    trainer = Trainer(cfg, [str(path)], tmp_path / "run", progress_bar=False)
    assert len(trainer.data.split.train) == 2
    assert trainer.fit()["step"] == 1000
    policy = load_checkpoint(tmp_path / "run" / "latest", weights="model").policy
    batch = batch_to_tensors(collate([trainer.data.sample(trainer.data.split.train, i) for i in range(2)]))
    target = batch["action"]
    apart = float((target[0, :, 0:3] - target[1, :, 0:3]).norm(dim=-1).mean()) * 1e3
    assert apart > 50.0
    for seed in range(3):
        with torch.no_grad():
            noise = torch.randn(policy.noise_shape(2), generator=torch.Generator().manual_seed(seed))
            pred = policy.sample(batch, noise)
        dist_mm = (pred[:, None, :, 0:3] - target[None, :, :, 0:3]).norm(dim=-1).mean(-1) * 1e3  # (pred, target)
        own = dist_mm.diagonal()
        assert float(own.max()) < 60.0, dist_mm
        assert torch.equal(dist_mm.argmin(dim=1), torch.arange(2)), dist_mm
    ev = evaluate_checkpoint(tmp_path / "run" / "latest", [str(path)], episodes="all", weights="model")
    assert ev["samples"] == 2 and ev["position_mm"] < 60.0


def _train(out: Path, data: Path, max_steps: int, *, resume: bool = False) -> None:
    cfg = cfg_for(epochs=4, batch_size=2, max_steps=max_steps, val_every_epochs=2, checkpoint_every_epochs=2)
    t = Trainer(cfg, [str(data)], out, progress_bar=False, resume=resume)
    t.fit()


def test_resume_continues_bit_identically(tmp_path: Path, data: Path) -> None:
    """7 steps straight vs 4 steps (stopped mid-epoch: 3 batches per epoch), then resumed to 7."""
    _train(tmp_path / "a", data, 7)
    _train(tmp_path / "b", data, 4)
    _train(tmp_path / "b", data, 7, resume=True)
    for f in ("model.safetensors", "ema.safetensors"):
        a, b = load_file(str(tmp_path / "a/latest" / f)), load_file(str(tmp_path / "b/latest" / f))
        assert a.keys() == b.keys()
        for k in a:
            assert torch.equal(a[k], b[k]), (f, k)
    sa = json.loads((tmp_path / "a/latest/train_state.json").read_text())
    sb = json.loads((tmp_path / "b/latest/train_state.json").read_text())
    assert (sa["step"], sa["epoch"], sa["batch"]) == (sb["step"], sb["epoch"], sb["batch"]) == (7, 2, 1)
    with pytest.raises(ConfigError, match="already has a checkpoint"):
        _train(tmp_path / "a", data, 8)


def test_cli_writes_checkpoints_logs_and_curves(tmp_path: Path, data: Path) -> None:
    from hommi.training.train import main

    cfg_file = tmp_path / "cfg.yaml"
    cfg_file.write_text(
        "base: tiny\nmodel:\n  wrist: {image_size: 32}\n  head: {image_size: 32, num_tokens: 4}\n"
        "train:\n  num_workers: 1\n  batch_size: 2\n  epochs: 2\n  log_every_steps: 1\n"
        "  sampler: {val_ratio: 0.5, query_period_s: 0.3}\n"
    )
    out = tmp_path / "run"
    rc = main(
        [
            "--config",
            str(cfg_file),
            "--data",
            str(data),
            "--out",
            str(out),
            "--no-progress",
            "--set",
            "train.val_every_epochs=1",
        ]
    )
    assert rc == 0
    for f in ("config.json", "metrics.jsonl", "curves.png", "latest/model.safetensors", "best/ema.safetensors"):
        assert (out / f).is_file(), f
    assert any(p.name.startswith("events.out.tfevents") for p in (out / "tb").iterdir())
    recs = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    val = [r for r in recs if "val/position_mm" in r]
    assert len(val) == 2 and all(np.isfinite(r["val/rotation_deg"]) for r in val)
    assert [r["step"] for r in recs if "train/loss" in r] == [1, 2]  # 3 samples, batch 2: 1 step per epoch
    info = json.loads((out / "latest" / "config.json").read_text())["info"]
    assert len(info["val_episodes"][0]) == 1
    ev = evaluate_checkpoint(out / "best", [str(data)])  # the recorded validation episode
    assert ev["samples"] == 3 and np.isfinite(ev["position_mm"])
    assert main(["--config", "nope", "--data", str(data), "--out", str(tmp_path / "x")]) == 2


def test_torchrun_ddp_on_cpu_with_two_processes(tmp_path: Path, data: Path) -> None:
    out = tmp_path / "ddp"
    cfg_file = tmp_path / "cfg.yaml"
    cfg_file.write_text(f"base: tiny\nmodel: {json.dumps(NET)}\n")
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
        "-m", "hommi.training.train", "--config", str(cfg_file), "--data", str(data), "--out", str(out),
        "--no-progress", "--set", "train.batch_size=1", "--set", "train.num_workers=0", "--set", "train.max_steps=2",
        "--set", "train.sampler.val_ratio=0.5", "--set", "train.sampler.query_period_s=0.3",
    ]  # fmt: skip
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, cwd=REPO, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads(proc.stdout.strip().splitlines()[-1])
    assert summary["step"] == 2
    state = json.loads((out / "latest" / "train_state.json").read_text())
    assert state["step"] == 2 and (out / "latest" / "ema.safetensors").is_file()


@pytest.mark.integration
@pytest.mark.timeout(900)
def test_ddp_resume_continues_every_ranks_rng(tmp_path: Path, data: Path) -> None:
    """torchrun, gloo, 2 processes (``tests/hommi/ddp_resume.py``): 5 steps straight == 2 steps + resume to 5,
    bit for bit; the checkpoint holds one RNG state per rank, and they differ."""
    env = {**os.environ, "PYTHONPATH": str(REPO), "OMP_NUM_THREADS": "1"}
    cmd = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
        "-m", "tests.hommi.ddp_resume", str(data), str(tmp_path),
    ]  # fmt: skip
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=850, cwd=REPO, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    a, b = tmp_path / "straight" / "latest", tmp_path / "resumed" / "latest"
    for f in ("model.safetensors", "ema.safetensors"):
        ta, tb = load_file(str(a / f)), load_file(str(b / f))
        assert ta.keys() == tb.keys()
        assert all(torch.equal(ta[k], tb[k]) for k in ta), f
    sa, sb = (json.loads((p / "train_state.json").read_text()) for p in (a, b))
    assert (sa["step"], sa["epoch"], sa["batch"]) == (sb["step"], sb["epoch"], sb["batch"]) == (5, 1, 1)
    assert sb["rng_world_size"] == 2
    rng = load_file(str(b / "train_state.safetensors"))
    assert not torch.equal(rng["rng.0.cpu"], rng["rng.1.cpu"])
    assert "not exact" not in proc.stderr
