"""Resumable training state, next to a policy checkpoint: safetensors tensors + JSON scalars, no pickle.

``<run>/latest/`` and ``<run>/best/`` are policy checkpoints (``hommi.checkpoint``: config, normaliser, model,
EMA) plus::

    train_state.safetensors   optimizer moments (``opt.<param index>.<name>``), every rank's RNG states
                              (``rng.<rank>.cpu``, ``rng.<rank>.cuda`` for the rank's device)
    train_state.json          epoch, batch (next batch of that epoch), optimizer step, EMA step, scheduler,
                              optimizer param groups, best validation value, metrics history, rng_world_size

Each rank draws its own noise and augmentation (seeded ``seed + rank``), so rank 0 gathers every rank's RNG
state when it saves, and on resume each rank restores its own: a DDP run resumed with the same number of
processes continues exactly. With another number of processes (or a checkpoint written before per-rank states,
which holds one ``rng.cpu``) the ranks cannot continue their streams: they are re-seeded from (seed, rank,
step) and a warning says the resume is not exact.

A directory is written beside its final name and renamed into place (the old one removed after), so a killed
run always leaves a complete ``latest``.
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from hommi.checkpoint import CheckpointError, save_checkpoint
from hommi.config import PolicyConfig
from hommi.model.ema import Ema
from hommi.model.policy import HommiPolicy
from hommi.training import ddp

log = logging.getLogger("hommi.training")

STATE_TENSORS = "train_state.safetensors"
STATE_JSON = "train_state.json"


@dataclass
class Progress:
    epoch: int = 0  # current epoch
    batch: int = 0  # next batch index within the epoch
    step: int = 0  # optimizer steps taken
    best_val: float | None = None
    history: list[dict[str, Any]] = field(default_factory=list)


RngState = dict[str, torch.Tensor]  # "cpu", and "cuda" (the rank's device) on CUDA


def local_rng_state(device: torch.device) -> RngState:
    out = {"cpu": torch.get_rng_state()}
    if device.type == "cuda":
        out["cuda"] = torch.cuda.get_rng_state(device)
    return out


def gather_rng_states(env: ddp.DistEnv) -> list[RngState]:
    """Every rank's RNG state, in rank order (a collective: call it on every rank)."""
    local = local_rng_state(env.device)
    keys = sorted(local)
    flat = torch.cat([local[k].to(torch.uint8).flatten() for k in keys])
    sizes = [local[k].numel() for k in keys]
    return [dict(zip(keys, (p.clone() for p in torch.split(g, sizes)), strict=True)) for g in ddp.gather(env, flat)]


def _rng_from_tensors(t: dict[str, torch.Tensor], world_size: int | None) -> list[RngState]:
    if world_size is None:  # written before per-rank states: one process's state (all its CUDA devices)
        legacy: RngState = {"cpu": t["rng.cpu"]}
        if "rng.cuda.0" in t:
            legacy["cuda"] = t["rng.cuda.0"]
        return [legacy]
    return [{k.split(".", 2)[2]: v for k, v in t.items() if k.startswith(f"rng.{r}.")} for r in range(int(world_size))]


def _set_rng(state: RngState, device: torch.device) -> bool:
    """Restore one rank's state; False when it lacks the device's generator."""
    torch.set_rng_state(state["cpu"])
    if device.type != "cuda":
        return True
    if "cuda" not in state:
        return False
    torch.cuda.set_rng_state(state["cuda"], device)
    return True


def reseed(seed: int, rank: int, step: int) -> None:
    """A fresh, rank-distinct stream for a resume that cannot restore the saved ones."""
    torch.manual_seed(int(np.random.SeedSequence([seed, rank, step]).generate_state(1)[0]))


def save_training_state(
    path: Path,
    cfg: PolicyConfig,
    policy: HommiPolicy,
    ema: Ema | None,
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LRScheduler,
    progress: Progress,
    info: dict[str, Any],
    rng_states: Sequence[RngState],
) -> Path:
    """Write the checkpoint + training state to ``path`` atomically (aside, then rename). ``rng_states``: every
    rank's (``gather_rng_states``)."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp-{uuid.uuid4().hex[:8]}"
    save_checkpoint(tmp, cfg, policy, ema=None if ema is None else ema.model, info=info)
    osd = opt.state_dict()
    tensors: dict[str, torch.Tensor] = {
        f"rng.{r}.{k}": v.contiguous() for r, st in enumerate(rng_states) for k, v in st.items()
    }
    for idx, st in osd["state"].items():
        for name, v in st.items():
            t = v if isinstance(v, torch.Tensor) else torch.tensor(v)
            tensors[f"opt.{idx}.{name}"] = t.detach().to("cpu").contiguous().clone()
    save_file(tensors, str(tmp / STATE_TENSORS))
    ssd = {k: v for k, v in sched.state_dict().items() if k != "lr_lambdas"}
    meta = {
        "epoch": progress.epoch,
        "batch": progress.batch,
        "step": progress.step,
        "best_val": progress.best_val,
        "history": progress.history,
        "ema_step": None if ema is None else ema.step,
        "scheduler": ssd,
        "param_groups": osd["param_groups"],
        "rng_world_size": len(rng_states),
    }
    (tmp / STATE_JSON).write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    old = path.parent / f".{path.name}.old-{uuid.uuid4().hex[:8]}"
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)
    return path


def load_training_state(
    path: Path,
    policy: HommiPolicy,
    ema: Ema | None,
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LRScheduler,
    *,
    rank: int = 0,
    world_size: int = 1,
    seed: int = 0,
) -> Progress:
    """Restore the model (``model.safetensors``), EMA, optimizer, scheduler and this rank's RNG from ``path``
    (re-seeded from ``seed``, rank and step, with a warning, when the saved states are for another world size)."""
    from hommi.checkpoint import EMA_FILE, MODEL_FILE

    path = Path(path)
    for f in (MODEL_FILE, STATE_TENSORS, STATE_JSON):
        if not (path / f).is_file():
            raise CheckpointError(f"cannot resume: {str(path / f)!r} is missing")
    policy.load_state_dict(load_file(str(path / MODEL_FILE)), strict=True)
    if ema is not None:
        if not (path / EMA_FILE).is_file():
            raise CheckpointError(f"cannot resume: {str(path / EMA_FILE)!r} is missing")
        ema.model.load_state_dict(load_file(str(path / EMA_FILE)), strict=True)
    meta = json.loads((path / STATE_JSON).read_text())
    t = load_file(str(path / STATE_TENSORS))
    state: dict[int, dict[str, torch.Tensor]] = {}
    for k, v in t.items():
        if k.startswith("opt."):
            _, idx, name = k.split(".", 2)
            state.setdefault(int(idx), {})[name] = v
    dev = next(policy.parameters()).device
    osd = {
        "state": {i: {n: (v if n == "step" else v.to(dev)) for n, v in st.items()} for i, st in state.items()},
        "param_groups": meta["param_groups"],
    }
    opt.load_state_dict(osd)
    ssd = dict(meta["scheduler"])
    ssd["lr_lambdas"] = [None] * len(opt.param_groups)
    sched.load_state_dict(ssd)
    if ema is not None and meta.get("ema_step") is not None:
        ema.step = int(meta["ema_step"])
    progress = Progress(
        epoch=int(meta["epoch"]),
        batch=int(meta["batch"]),
        step=int(meta["step"]),
        best_val=meta.get("best_val"),
        history=list(meta.get("history", [])),
    )
    saved = _rng_from_tensors(t, meta.get("rng_world_size"))
    if len(saved) == world_size and _set_rng(saved[rank], dev):
        return progress
    reseed(seed, rank, progress.step)
    log.warning(
        "resume from %s is not exact: it holds RNG states for %d process(es) on %s, this run has %d on %s; "
        "rank %d re-seeded from (seed, rank, step)",
        path,
        len(saved),
        "cuda" if "cuda" in saved[0] else "cpu",
        world_size,
        dev.type,
        rank,
    )
    return progress


__all__ = [
    "STATE_JSON",
    "STATE_TENSORS",
    "Progress",
    "RngState",
    "gather_rng_states",
    "load_training_state",
    "local_rng_state",
    "save_training_state",
]
