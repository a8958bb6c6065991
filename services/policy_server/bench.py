"""Inference latency benchmark of the HoMMI backend (``make bench-policy``).

Usage::

    python -m services.policy_server.bench     # tiny on CPU; + hommi on GPU when CUDA is there
    python -m services.policy_server.bench --configs hommi --device cuda --modes eager,graphs

Each measurement is one JSON line::

    {"bench": "policy", "config": "tiny", "device": "cpu", "mode": "eager", "precision": "fp32",
     "p50_ms": ..., "p99_ms": ..., "mean_ms": ..., "model_p50_ms": ..., "prepare_p50_ms": ..., ...}

The timed call is the backend's whole ``infer``: window validation, the gripper-centric representation (with
FPS; the token-selection cache is cleared before every call, so both steps pay it), host-to-device copies,
the image encodings, ``num_inference_steps`` DDIM steps, and decoding to the wire. Weights are random
(latency does not depend on them). Modes: ``eager``, ``graphs`` (CUDA graph replay), ``compile``
(torch.compile), ``compile+graphs``. A mode that fails prints a line with ``"error"`` and the exit status
becomes 1.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from typing import Any

import numpy as np
import torch

from common.errors import HommiError
from hommi.config import get_config
from hommi.make_checkpoint import random_policy
from hommi.synthetic import synthetic_window
from services.policy_server.backends.hommi import HommiBackend, HommiBackendOptions

MODES: dict[str, dict[str, bool]] = {
    "eager": {"compile": False, "cuda_graphs": False},
    "graphs": {"compile": False, "cuda_graphs": True},
    "compile": {"compile": True, "cuda_graphs": False},
    "compile+graphs": {"compile": True, "cuda_graphs": True},
}


def bench_one(config: str, device: str, mode: str, *, iters: int, warmup: int, threads: int | None) -> dict[str, Any]:
    cfg = get_config(config)
    line: dict[str, Any] = {
        "bench": "policy",
        "config": config,
        "device": torch.device(device).type,
        "mode": mode,
    }
    opts = HommiBackendOptions(
        checkpoint="<random-init, in memory>",
        device=device,
        seed=0,
        warmup_iters=warmup,
        cpu_threads=threads,
        **MODES[mode],
    )
    t0 = time.perf_counter()
    backend = HommiBackend(random_policy(cfg, seed=0, jitter=0.02), cfg, opts, model_id=f"bench:{config}")
    backend.warmup()
    line["warmup_s"] = round(time.perf_counter() - t0, 2)
    window = synthetic_window(cfg.model, seed=1)
    totals, model, prepare = [], [], []
    for _ in range(iters):
        backend._cache.clear()  # pay the FPS of both steps every time (worst case)
        t = time.perf_counter()
        backend.infer(window)
        totals.append((time.perf_counter() - t) * 1e3)
        model.append(backend.last_timings_ms["model"])
        prepare.append(backend.last_timings_ms["prepare"])
    line.update(
        {
            "precision": "bf16" if backend.runner.opts.autocast_dtype is not None else "fp32",
            "p50_ms": round(float(np.percentile(totals, 50)), 3),
            "p99_ms": round(float(np.percentile(totals, 99)), 3),
            "mean_ms": round(float(np.mean(totals)), 3),
            "model_p50_ms": round(float(np.percentile(model, 50)), 3),
            "prepare_p50_ms": round(float(np.percentile(prepare, 50)), 3),
            "iters": iters,
            "ddim_steps": cfg.model.diffusion.num_inference_steps,
            "threads": torch.get_num_threads(),
            "torch": torch.__version__,
        }
    )
    if line["device"] == "cuda":
        line["gpu"] = torch.cuda.get_device_name(backend.device)
    else:
        line["cpu"] = platform.processor() or platform.machine()
    return line


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="HoMMI policy inference latency")
    ap.add_argument("--configs", default="auto", help="comma list, or 'auto': tiny on CPU (+ hommi on CUDA)")
    ap.add_argument("--device", default="auto", help="'auto': tiny on cpu, hommi on cuda; or cpu / cuda")
    ap.add_argument("--modes", default="auto", help="comma list of " + ", ".join(MODES) + "; auto: eager (+graphs)")
    ap.add_argument("--iters", type=int, default=50)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None, help="CPU threads (torch default if unset)")
    args = ap.parse_args(argv)
    cuda = torch.cuda.is_available()
    plan: list[tuple[str, str, str]] = []
    configs = (["tiny", "hommi"] if cuda else ["tiny"]) if args.configs == "auto" else args.configs.split(",")
    for config in configs:
        device = args.device if args.device != "auto" else ("cuda" if cuda and config != "tiny" else "cpu")
        if args.modes == "auto":
            modes = ["eager", "graphs"] if device.startswith("cuda") else ["eager"]
        else:
            modes = args.modes.split(",")
        plan += [(config, device, mode) for mode in modes]
    failed = False
    for config, device, mode in plan:
        if mode not in MODES:
            print(json.dumps({"bench": "policy", "config": config, "mode": mode, "error": "unknown mode"}))
            failed = True
            continue
        try:
            line = bench_one(config, device, mode, iters=args.iters, warmup=args.warmup, threads=args.threads)
        except (HommiError, RuntimeError) as e:  # report and go on with the other measurements
            line = {
                "bench": "policy",
                "config": config,
                "device": device,
                "mode": mode,
                "error": str(e)[:500],
            }
            failed = True
        print(json.dumps(line), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
