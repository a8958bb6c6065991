"""``make bench-train``: loader throughput vs training-step throughput, one JSON object per line.

Rows: ``tiny`` on the CPU always; ``hommi`` in bf16 on CUDA when a GPU is present (random-init encoder:
speed does not depend on the weights). Each row::

    {"bench": "train", "config", "device", "precision", "batch_size", "num_workers",
     "loader_samples_per_s", "loader_samples_per_s_1proc", "step_samples_per_s", "loader_over_step",
     "step_ms_p50", "step_ms_p99", "sample_ms_p50", "sample_ms_p99", "goal_loader_over_step": 1.5, "meets_goal"}

The dataset is synthetic at the paper's sizes (224^2 wrists, 512^2 head RGB, 512^2 float16 head pointmap,
60 Hz, JPEG q95), written to a temporary directory; the loader path is the training one (``TrainingSet``:
frame decode, image fit, pointmap downsampling, the representation with FPS). ``step_samples_per_s`` times
full optimizer steps (forward, backward, AdamW, EMA) on a pre-loaded batch, so the two numbers are
independent. Noisy on a shared machine: compare ratios within a run.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hommi.config import PolicyConfig, _update, get_config
from hommi.data.samples import TrainingSet
from hommi.data.store import DatasetWriter
from hommi.data.synthetic import synthetic_episode
from hommi.model.ema import Ema
from hommi.model.normalizer import NormalizerStats
from hommi.model.policy import HommiPolicy, batch_to_tensors
from hommi.representation.model_inputs import collate
from hommi.training.data import SampleDataset, make_loader
from hommi.training.optim import make_optimizer

GOAL = 1.5


def _pct(xs: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(xs), q)) if xs else float("nan")


def make_dataset(root: Path, episodes: int = 1, steps: int = 130) -> Path:
    path = root / "bench.zarr"
    with DatasetWriter(path, step_rate_hz=60.0) as w:
        for s in range(episodes):
            w.add_episode(synthetic_episode(steps, seed=s, wrist_size=224, head_size=512, pointmap_size=512))
    return path


def loader_rate(data: TrainingSet, batch_size: int, workers: int, n_batches: int) -> tuple[float, list[float]]:
    ds = SampleDataset(data, data.split.train)
    rng = np.random.default_rng(0)
    batches = [rng.integers(0, len(ds), batch_size) for _ in range(n_batches)]
    per_sample: list[float] = []
    if workers == 0:
        for b in batches[: max(1, n_batches // 2)]:
            for i in b:
                t = time.perf_counter()
                ds[int(i)]
                per_sample.append((time.perf_counter() - t) * 1e3)
        return 1e3 / float(np.mean(per_sample)), per_sample
    loader = make_loader(ds, batches, num_workers=workers)
    it = iter(loader)
    next(it)  # worker start-up is not throughput
    t = time.perf_counter()
    n = 0
    for batch in it:
        n += batch["action"].shape[0]
    return n / (time.perf_counter() - t), per_sample


def step_rate(
    cfg: PolicyConfig, data: TrainingSet, device: torch.device, batch_size: int, iters: int
) -> tuple[float, list[float]]:
    stats = NormalizerStats.fit(*data.low_dim_arrays(data.split.train), cfg.model)
    policy = HommiPolicy(cfg.model, stats, train=cfg.train, load_encoder_weights=False).to(device).train()
    ema = Ema(policy, cfg.train)
    opt = make_optimizer(policy, cfg.train)
    samples = [data.sample(data.split.train, i % len(data.split.train)) for i in range(batch_size)]
    batch = batch_to_tensors(collate(samples), device)
    bf16 = device.type == "cuda"
    times: list[float] = []
    for i in range(iters + 2):
        if device.type == "cuda":
            torch.cuda.synchronize()
        t = time.perf_counter()
        with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
            loss = policy.compute_loss(batch)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.parameters(), 5.0)
        opt.step()
        opt.zero_grad(set_to_none=True)
        ema.update(policy)
        if device.type == "cuda":
            torch.cuda.synchronize()
        if i >= 2:  # warm-up: allocator, autotuning
            times.append((time.perf_counter() - t) * 1e3)
    return batch_size * 1e3 / float(np.median(times)), times


def row(
    name: str, device: torch.device, data_path: Path, *, batch_size: int, workers: int, iters: int, n_batches: int
) -> dict[str, Any]:
    cfg = get_config(name)
    cfg = _update(cfg, train={"batch_size": batch_size, "num_workers": workers})
    data = TrainingSet([str(data_path)], cfg.model, cfg.train.sampler.model_copy(update={"query_period_s": 1 / 60}))
    one_proc, per_sample = loader_rate(data, batch_size, 0, n_batches)
    loader, _ = loader_rate(data, batch_size, workers, n_batches) if workers else (one_proc, [])
    step, times = step_rate(cfg, data, device, batch_size, iters)
    return {
        "bench": "train",
        "config": name,
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
        "precision": "bf16" if device.type == "cuda" else "fp32",
        "batch_size": batch_size,
        "num_workers": workers,
        "torch_threads": torch.get_num_threads(),
        "loader_samples_per_s": round(loader, 2),
        "loader_samples_per_s_1proc": round(one_proc, 2),
        "step_samples_per_s": round(step, 2),
        "loader_over_step": round(loader / step, 2),
        "step_ms_p50": round(_pct(times, 50), 1),
        "step_ms_p99": round(_pct(times, 99), 1),
        "sample_ms_p50": round(_pct(per_sample, 50), 2),
        "sample_ms_p99": round(_pct(per_sample, 99), 2),
        "goal_loader_over_step": GOAL,
        "meets_goal": bool(loader / step >= GOAL),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hommi.training.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=None, help="loader workers (default: the config's, 4)")
    ap.add_argument("--batch-size", type=int, default=None, help="default: the config's (16)")
    ap.add_argument("--iters", type=int, default=5)
    ap.add_argument("--batches", type=int, default=8)
    ap.add_argument("--cuda-only", action="store_true")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        data = make_dataset(Path(tmp))
        tc = get_config("hommi").train
        bs = a.batch_size or tc.batch_size
        workers = tc.num_workers if a.workers is None else a.workers
        if not a.cuda_only:
            print(
                json.dumps(
                    row(
                        "tiny",
                        torch.device("cpu"),
                        data,
                        batch_size=min(bs, 8),
                        workers=workers,
                        iters=a.iters,
                        n_batches=a.batches,
                    )
                ),
                flush=True,
            )
        if torch.cuda.is_available():
            dev = torch.device("cuda")
            print(
                json.dumps(row("hommi", dev, data, batch_size=bs, workers=workers, iters=a.iters, n_batches=a.batches)),
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
