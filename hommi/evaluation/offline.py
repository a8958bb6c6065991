"""Offline evaluation: the held-out action error of a checkpoint on a dataset (no robot, no simulator).

    python -m hommi.evaluation.offline --checkpoint runs/x/best --data data.zarr [--episodes all|val]
        [--batch-size 16] [--max-batches N] [--seed 0] [--device auto] [--weights auto|ema|model]

Samples are cut exactly as in training (the checkpoint's ``train.sampler`` and model config); ``--episodes
val`` (default) uses the checkpoint's recorded validation episodes of each dataset, ``all`` every episode.
Prints one JSON object: loss and the DDIM-sampled errors of ``hommi.training.metrics.evaluate`` (position
mm, rotation deg, look-at mm, width mm, normalised action MSE) and the sample count.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch

from common.errors import HommiError
from hommi.checkpoint import load_checkpoint
from hommi.data.sampler import SampleTable
from hommi.data.samples import TrainingSet
from hommi.model.policy import batch_to_tensors
from hommi.representation.model_inputs import collate
from hommi.runner import resolve_device
from hommi.training.metrics import evaluate


def evaluate_checkpoint(
    checkpoint: str | Path,
    data: Sequence[str],
    *,
    episodes: str = "val",
    batch_size: int = 16,
    max_batches: int | None = None,
    seed: int = 0,
    device: str = "auto",
    weights: str = "auto",
) -> dict[str, Any]:
    loaded = load_checkpoint(checkpoint, weights=weights, device=resolve_device(device))  # type: ignore[arg-type]
    cfg = loaded.config
    sampler = cfg.train.sampler.model_copy(update={"val_ratio": 0.0})
    ts = TrainingSet(list(data), cfg.model, sampler)
    table = ts.split.train  # every episode (val_ratio 0)
    if episodes == "val":
        names = loaded.info.get("val_episodes")
        if not names:
            raise HommiError(f"checkpoint {str(checkpoint)!r} records no validation episodes; use --episodes all")
        keep = SampleTable()
        for d, ds in enumerate(ts.datasets):
            wanted = set(names[d]) if d < len(names) else set()
            for i in range(len(table)):
                s = table[i]
                if s.dataset == d and ds.episodes[s.episode].meta.name in wanted:
                    keep.add(d, s.episode, s.obs[None], s.actions[None])
        table = keep.freeze(cfg.model.obs_steps, cfg.model.action_horizon)
    if len(table) == 0:
        raise HommiError("no samples to evaluate")
    dev = next(loaded.policy.parameters()).device

    def batches() -> Iterator[dict[str, torch.Tensor]]:
        idx = np.arange(len(table))
        for j, lo in enumerate(range(0, len(idx), batch_size)):
            if max_batches is not None and j >= max_batches:
                return
            yield batch_to_tensors(collate([ts.sample(table, int(i)) for i in idx[lo : lo + batch_size]]), dev)

    autocast = torch.bfloat16 if dev.type == "cuda" else None
    res = evaluate(loaded.policy.eval(), batches(), seed=seed, autocast=autocast)
    n = len(table) if max_batches is None else min(len(table), max_batches * batch_size)
    return {"checkpoint": str(checkpoint), "weights": loaded.weights, "episodes": episodes, "samples": n, **res}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hommi.evaluation.offline", description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", action="append", required=True)
    ap.add_argument("--episodes", choices=("val", "all"), default="val")
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--max-batches", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--device", default="auto")
    ap.add_argument("--weights", choices=("auto", "ema", "model"), default="auto")
    a = ap.parse_args(argv)
    data = [p for item in a.data for p in item.split(",") if p]
    try:
        out = evaluate_checkpoint(
            a.checkpoint,
            data,
            episodes=a.episodes,
            batch_size=a.batch_size,
            max_batches=a.max_batches,
            seed=a.seed,
            device=a.device,
            weights=a.weights,
        )
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    print(json.dumps(out, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
