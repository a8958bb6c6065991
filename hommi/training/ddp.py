"""``torchrun`` / DDP: one entry point for one process, many GPUs and many nodes.

``torchrun --nproc_per_node=8 -m hommi.training.train ...`` (add ``--nnodes``, ``--rdzv_endpoint`` for
several nodes) sets ``RANK``, ``WORLD_SIZE`` and ``LOCAL_RANK``; ``setup`` then joins the process group (NCCL
on CUDA, gloo on CPU) and picks ``cuda:LOCAL_RANK``. Without those variables it is a single process.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

from hommi.runner import resolve_device


@dataclass(frozen=True)
class DistEnv:
    rank: int
    world_size: int
    local_rank: int
    device: torch.device

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def distributed(self) -> bool:
        return self.world_size > 1


def setup(device: str = "auto") -> DistEnv:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local = int(os.environ.get("LOCAL_RANK", "0"))
    dev = resolve_device(device)
    if dev.type == "cuda" and world > 1:
        dev = torch.device("cuda", local)
        torch.cuda.set_device(dev)
    if world > 1 and not dist.is_initialized():
        dist.init_process_group(backend="nccl" if dev.type == "cuda" else "gloo")
    return DistEnv(rank=rank, world_size=world, local_rank=local, device=dev)


def teardown(env: DistEnv) -> None:
    if env.distributed and dist.is_initialized():
        dist.destroy_process_group()


def mean_across(env: DistEnv, values: dict[str, float]) -> dict[str, float]:
    """Average a dict of floats over ranks (identity for one process)."""
    if not env.distributed or not values:
        return values
    keys = sorted(values)
    t = torch.tensor([values[k] for k in keys], dtype=torch.float64, device=env.device)
    dist.all_reduce(t, op=dist.ReduceOp.SUM)
    return {k: float(v) / env.world_size for k, v in zip(keys, t.tolist(), strict=True)}


def gather(env: DistEnv, t: torch.Tensor) -> list[torch.Tensor]:
    """Every rank's copy of a 1-D tensor (same length on every rank), on the CPU, in rank order."""
    if not env.distributed:
        return [t.detach().cpu()]
    n = torch.tensor([t.numel()], dtype=torch.int64, device=env.device)
    sizes = [torch.zeros_like(n) for _ in range(env.world_size)]
    dist.all_gather(sizes, n)
    if any(int(s) != t.numel() for s in sizes):
        raise RuntimeError(f"ddp.gather: ranks hold tensors of lengths {[int(s) for s in sizes]}")
    x = t.detach().to(env.device).contiguous()
    out = [torch.empty_like(x) for _ in range(env.world_size)]
    dist.all_gather(out, x)
    return [o.cpu() for o in out]


def barrier(env: DistEnv) -> None:
    if env.distributed:
        dist.barrier()


__all__ = ["DistEnv", "barrier", "gather", "mean_across", "setup", "teardown"]
