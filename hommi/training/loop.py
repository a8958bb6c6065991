"""``Trainer``: datasets + a ``PolicyConfig`` -> a run directory with checkpoints, logs and curves.

Run directory::

    config.json            the resolved PolicyConfig and the data paths (rank 0, at start)
    latest/  best/         policy checkpoints + resumable training state (``hommi.training.state``)
    tb/                    TensorBoard event files
    metrics.jsonl          train loss / lr every ``log_every_steps``, validation metrics
    curves.png             loss and validation curves

Per optimizer step: ``grad_accum_steps`` micro-batches of ``batch_size`` per rank (bf16 autocast on CUDA),
gradient clipping, AdamW, the warm-up + cosine schedule, the EMA update. Validation (EMA weights) every
``val_every_epochs`` and at the end: held-out loss and DDIM-sampled action errors; ``best`` keeps the lowest
``val/action_mse`` (the authors' ``val_action_mse_error``). ``resume=True`` continues from ``latest``
exactly: weights, EMA, optimizer, schedule, every rank's RNG, and the sampler position (epoch, batch).
"""

from __future__ import annotations

import json
import logging
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel as DDP

from common.errors import ConfigError
from hommi.checkpoint import check_compatible, read_checkpoint_config
from hommi.config import PolicyConfig
from hommi.data.sampler import EpochOrder
from hommi.data.samples import TrainingSet
from hommi.model.ema import Ema
from hommi.model.normalizer import NormalizerStats
from hommi.model.policy import HommiPolicy, batch_to_tensors
from hommi.training import ddp
from hommi.training.data import SampleDataset, make_loader
from hommi.training.logs import RunLog
from hommi.training.metrics import evaluate
from hommi.training.optim import make_optimizer, make_scheduler
from hommi.training.state import Progress, gather_rng_states, load_training_state, save_training_state

log = logging.getLogger("hommi.training")


class _LossModule(nn.Module):
    """DDP wraps ``forward``; the policy's training entry is ``compute_loss``."""

    def __init__(self, policy: HommiPolicy) -> None:
        super().__init__()
        self.policy = policy

    def forward(self, batch: dict[str, torch.Tensor]) -> torch.Tensor:
        return self.policy.compute_loss(batch)


def check_encoder_init(cfg: PolicyConfig, allow_random_encoder: bool) -> None:
    """Refuse to fine-tune a real-size DINOv3 from random weights unless asked to."""
    enc = cfg.model.encoder
    if enc.weights is None and not enc.overrides and not allow_random_encoder:
        raise ConfigError(
            f"config {cfg.name!r} trains {enc.timm_name} from a random initialisation: set "
            "model.encoder.weights to a local dinov3-vitb16 file (Meta .pth, timm or Hugging Face safetensors; "
            "--encoder-weights) or pass --allow-random-encoder"
        )


class Trainer:
    def __init__(
        self,
        cfg: PolicyConfig,
        data: Sequence[str],
        out: str | Path,
        *,
        resume: bool = False,
        allow_random_encoder: bool = False,
        device: str = "auto",
        progress_bar: bool = True,
    ) -> None:
        check_encoder_init(cfg, allow_random_encoder)
        self.cfg = cfg
        self.tc = cfg.train
        self.out = Path(out)
        self.env = ddp.setup(device)
        self.data_paths = [str(p) for p in data]
        self.progress_bar = progress_bar and self.env.is_main
        latest = self.out / "latest"
        if resume and not latest.is_dir():
            raise ConfigError(f"--resume: {str(latest)!r} does not exist")
        if not resume and latest.exists():
            raise ConfigError(f"run directory {str(self.out)!r} already has a checkpoint; pass --resume or a new --out")
        self.data = TrainingSet(self.data_paths, cfg.model, self.tc.sampler)
        split = self.data.split
        if len(split.train) == 0:
            raise ConfigError("no training samples: every episode is shorter than the action horizon")
        self.order = EpochOrder(
            len(split.train), self.tc.batch_size, seed=self.tc.seed, rank=self.env.rank, world_size=self.env.world_size
        )
        if resume:
            saved, _ = read_checkpoint_config(latest)
            check_compatible(saved, cfg)
            stats = NormalizerStats.from_json(json.loads((latest / "normalizer.json").read_text()))
        else:
            stats = NormalizerStats.fit(*self.data.low_dim_arrays(split.train), cfg.model)
        torch.manual_seed(self.tc.seed)
        self.policy = HommiPolicy(cfg.model, stats, train=self.tc).to(self.env.device)
        self.ema = Ema(self.policy, self.tc)
        self.model: nn.Module = _LossModule(self.policy)
        if self.env.distributed:
            ids = [self.env.device.index] if self.env.device.type == "cuda" else None
            self.model = DDP(self.model, device_ids=ids, find_unused_parameters=True)
        steps_per_epoch = self.order.batches_per_epoch // self.tc.grad_accum_steps
        if steps_per_epoch < 1:
            raise ConfigError(
                f"an epoch has {self.order.batches_per_epoch} batches, fewer than grad_accum_steps "
                f"{self.tc.grad_accum_steps}"
            )
        self.steps_per_epoch = steps_per_epoch
        self.total_steps = self.tc.epochs * steps_per_epoch
        if self.tc.max_steps is not None:
            self.total_steps = min(self.total_steps, self.tc.max_steps)
        self.opt = make_optimizer(self.policy, self.tc, world_size=self.env.world_size)
        self.sched = make_scheduler(self.opt, self.tc.epochs * steps_per_epoch, self.tc)
        self.progress = Progress()
        if resume:  # every rank continues its own RNG stream (hommi.training.state)
            self.progress = load_training_state(
                latest,
                self.policy,
                self.ema,
                self.opt,
                self.sched,
                rank=self.env.rank,
                world_size=self.env.world_size,
                seed=self.tc.seed,
            )
        else:  # noise and augmentation draws differ per rank
            torch.manual_seed(self.tc.seed + self.env.rank)
        self.autocast = torch.bfloat16 if self._bf16() else None
        self.log = RunLog(self.out, enabled=self.env.is_main)
        if self.env.is_main:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / "config.json").write_text(
                json.dumps(
                    {
                        "config": cfg.model_dump(mode="json"),
                        "data": self.data_paths,
                        "val_episodes": split.val_episodes,
                    },
                    indent=1,
                )
                + "\n"
            )
        self._validated_at = -1
        self.train_ds = SampleDataset(self.data, split.train)
        self.val_ds = SampleDataset(self.data, split.val)

    def _bf16(self) -> bool:
        p = self.tc.precision
        return p == "bf16" or (p == "auto" and self.env.device.type == "cuda")

    # ------------------------------------------------------------------------------------------ steps

    def _autocast(self) -> Any:
        if self.autocast is None:
            return torch.autocast(self.env.device.type, enabled=False)
        return torch.autocast(self.env.device.type, dtype=self.autocast)

    def _micro_step(self, batch_np: dict[str, Any], *, sync: bool) -> float:
        batch = batch_to_tensors(batch_np, self.env.device)
        ctx = self.model.no_sync() if (self.env.distributed and not sync) else _null()
        with ctx, self._autocast():
            loss = self.model(batch)
        (loss / self.tc.grad_accum_steps).backward()
        return float(loss.detach())

    def _optimizer_step(self) -> float:
        gnorm = float("nan")
        if self.tc.grad_clip_norm is not None:
            gnorm = float(torch.nn.utils.clip_grad_norm_(self.policy.parameters(), self.tc.grad_clip_norm))
        self.opt.step()
        self.opt.zero_grad(set_to_none=True)
        self.sched.step()
        self.ema.update(self.policy)
        return gnorm

    # ------------------------------------------------------------------------------------------ validation

    def validate(self) -> dict[str, float]:
        if len(self.val_ds) == 0:
            return {}
        bs = self.tc.batch_size
        n = len(self.val_ds)
        mine = list(range(self.env.rank, n, self.env.world_size))
        batches = [torch.tensor(mine[i : i + bs]).numpy() for i in range(0, len(mine), bs)]
        loader = make_loader(self.val_ds, batches, num_workers=min(self.tc.num_workers, 2))
        policy = self.ema.model
        policy.eval()
        tensors = (batch_to_tensors(b, self.env.device) for b in loader)
        res = evaluate(policy, tensors, seed=1234, sample_batches=self.tc.val_sample_batches, autocast=self.autocast)
        return ddp.mean_across(self.env, res)

    def _save(self, name: str, val: dict[str, float]) -> None:
        rng = gather_rng_states(self.env)  # a collective: every rank takes part, rank 0 writes
        if not self.env.is_main:
            return
        info = {
            "epoch": self.progress.epoch,
            "step": self.progress.step,
            "val": val,
            "data": self.data_paths,
            "val_episodes": self.data.split.val_episodes,
        }
        save_training_state(
            self.out / name, self.cfg, self.policy, self.ema, self.opt, self.sched, self.progress, info, rng
        )

    def _after_validation(self, val: dict[str, float]) -> None:
        p = self.progress
        self._validated_at = p.step
        if not val:
            return
        self.log.scalars(p.step, {f"val/{k}": v for k, v in val.items()}, epoch=p.epoch)
        p.history.append({"step": p.step, "epoch": p.epoch, **val})
        key = val.get("action_mse", val["loss"])
        if p.best_val is None or key < p.best_val:
            p.best_val = key
            self._save("best", val)
        self.log.plot()

    # ------------------------------------------------------------------------------------------ loop

    def fit(self) -> dict[str, Any]:
        from tqdm import tqdm

        p, tc = self.progress, self.tc
        bar = tqdm(
            total=self.total_steps, initial=p.step, disable=not self.progress_bar, unit="step", dynamic_ncols=True
        )
        self.policy.train()
        t0, seen = time.perf_counter(), 0
        last_val: dict[str, float] = {}
        done = p.step >= self.total_steps
        while not done and p.epoch < tc.epochs:
            batches = self.order.batches(p.epoch, p.batch)
            loader = make_loader(
                self.train_ds, batches, num_workers=tc.num_workers, pin_memory=self.env.device.type == "cuda"
            )
            losses: list[float] = []
            for batch in loader:
                micro = p.batch % tc.grad_accum_steps
                sync = micro == tc.grad_accum_steps - 1
                losses.append(self._micro_step(batch, sync=sync))
                p.batch += 1
                seen += tc.batch_size
                if not sync:
                    continue
                gnorm = self._optimizer_step()
                p.step += 1
                bar.update(1)
                if p.step % tc.log_every_steps == 0 or p.step == self.total_steps:
                    loss = sum(losses) / len(losses)
                    vals = ddp.mean_across(self.env, {"train/loss": loss})
                    vals.update({"train/lr": self.opt.param_groups[-1]["lr"], "train/grad_norm": gnorm})
                    vals["train/samples_per_s"] = seen * self.env.world_size / (time.perf_counter() - t0)
                    self.log.scalars(p.step, vals, epoch=p.epoch)
                    bar.set_postfix(loss=f"{vals['train/loss']:.4f}", epoch=p.epoch)
                losses = []
                if p.step >= self.total_steps:
                    done = True
                    break
            if p.batch >= self.order.batches_per_epoch:
                p.epoch, p.batch = p.epoch + 1, 0
                if p.epoch % tc.val_every_epochs == 0 or p.epoch == tc.epochs:
                    last_val = self.validate()
                    self._after_validation(last_val)
                    self.policy.train()
                if p.epoch % tc.checkpoint_every_epochs == 0 or p.epoch == tc.epochs:
                    self._save("latest", last_val)
        bar.close()
        if self._validated_at != p.step:
            last_val = self.validate()
            self._after_validation(last_val)
        self._save("latest", last_val)
        self.log.plot()
        self.log.close()
        ddp.barrier(self.env)
        return {"step": p.step, "epoch": p.epoch, "val": last_val, "best_val": p.best_val, "out": str(self.out)}

    def close(self) -> None:
        ddp.teardown(self.env)


class _null:
    def __enter__(self) -> None:
        return None

    def __exit__(self, *_: object) -> None:
        return None


__all__ = ["Trainer", "check_encoder_init"]
