"""Resumable training state, next to a policy checkpoint: safetensors tensors + JSON scalars, no pickle.

``<run>/latest/`` and ``<run>/best/`` are policy checkpoints (``hommi.checkpoint``: config, normaliser, model,
EMA) plus::

    train_state.safetensors   optimizer moments (``opt.<param index>.<name>``), RNG states (``rng.*``)
    train_state.json          epoch, batch (next batch of that epoch), optimizer step, EMA step, scheduler,
                              optimizer param groups, best validation value, metrics history

A directory is written beside its final name and renamed into place (the old one removed after), so a killed
run always leaves a complete ``latest``.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load_file, save_file

from hommi.checkpoint import CheckpointError, save_checkpoint
from hommi.config import PolicyConfig
from hommi.model.ema import Ema
from hommi.model.policy import HommiPolicy

STATE_TENSORS = "train_state.safetensors"
STATE_JSON = "train_state.json"


@dataclass
class Progress:
    epoch: int = 0  # current epoch
    batch: int = 0  # next batch index within the epoch
    step: int = 0  # optimizer steps taken
    best_val: float | None = None
    history: list[dict[str, Any]] = field(default_factory=list)


def _rng_tensors() -> dict[str, torch.Tensor]:
    out = {"rng.cpu": torch.get_rng_state()}
    if torch.cuda.is_available():
        for i, s in enumerate(torch.cuda.get_rng_state_all()):
            out[f"rng.cuda.{i}"] = s
    return out


def _set_rng(t: dict[str, torch.Tensor]) -> None:
    torch.set_rng_state(t["rng.cpu"])
    cuda = sorted(k for k in t if k.startswith("rng.cuda."))
    if cuda and torch.cuda.is_available():
        torch.cuda.set_rng_state_all([t[k] for k in cuda])


def save_training_state(
    path: Path,
    cfg: PolicyConfig,
    policy: HommiPolicy,
    ema: Ema | None,
    opt: torch.optim.Optimizer,
    sched: torch.optim.lr_scheduler.LRScheduler,
    progress: Progress,
    info: dict[str, Any],
) -> Path:
    """Write the checkpoint + training state to ``path`` atomically (aside, then rename)."""
    path = Path(path)
    tmp = path.parent / f".{path.name}.tmp-{uuid.uuid4().hex[:8]}"
    save_checkpoint(tmp, cfg, policy, ema=None if ema is None else ema.model, info=info)
    osd = opt.state_dict()
    tensors: dict[str, torch.Tensor] = _rng_tensors()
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
) -> Progress:
    """Restore the model (``model.safetensors``), EMA, optimizer, scheduler and RNG from ``path``."""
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
    _set_rng(t)
    return Progress(
        epoch=int(meta["epoch"]),
        batch=int(meta["batch"]),
        step=int(meta["step"]),
        best_val=meta.get("best_val"),
        history=list(meta.get("history", [])),
    )


__all__ = ["STATE_JSON", "STATE_TENSORS", "Progress", "load_training_state", "save_training_state"]
