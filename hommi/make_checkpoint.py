"""Write a random-init checkpoint (normalizer fitted on synthetic samples) for tests and end-to-end runs.

Usage::

    python -m hommi.make_checkpoint --config tiny --out /tmp/hommi_tiny
    # then serve it: backend {"name": "hommi", "options": {"checkpoint": "/tmp/hommi_tiny", "seed": 0}}

The weights are random (``torch.manual_seed(seed)``): the actions are valid, finite and deterministic for a
seeded backend, but meaningless. ``--encoder-weights`` initialises the DINOv3 encoder from a local file
instead.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from hommi.checkpoint import save_checkpoint
from hommi.config import PolicyConfig, get_config
from hommi.model.ema import Ema
from hommi.model.normalizer import NormalizerStats
from hommi.model.policy import HommiPolicy
from hommi.representation.model_inputs import collate
from hommi.synthetic import synthetic_training_samples


def random_policy(cfg: PolicyConfig, *, seed: int = 0, n_samples: int = 8, jitter: float = 0.0) -> HommiPolicy:
    """A random-init policy whose normalizer is fitted on ``n_samples`` synthetic samples.

    ``jitter`` > 0 adds N(0, jitter^2) to the DiT's zero-initialised adaLN and output layers, so that the
    predicted noise (and hence the served actions) depends on the observation; 0 is the training start.
    """
    stats = NormalizerStats.fit_samples(collate(synthetic_training_samples(cfg.model, n_samples, seed=seed)), cfg.model)
    torch.manual_seed(seed)
    policy = HommiPolicy(cfg.model, stats, train=cfg.train)
    if jitter > 0:
        with torch.no_grad():
            for layer in policy.denoiser.zero_initialised():
                for p in layer.parameters():
                    p.add_(jitter * torch.randn_like(p))
    return policy


def make_random_checkpoint(
    config: str | PolicyConfig,
    out: str | Path,
    *,
    seed: int = 0,
    n_samples: int = 8,
    ema: bool = True,
    jitter: float = 0.02,
) -> Path:
    """Write a random-init checkpoint for ``config`` (a preset name or a config) to ``out``; ``jitter`` as in
    ``random_policy`` (default on, so a served random checkpoint reacts to what it sees)."""
    cfg = get_config(config) if isinstance(config, str) else config
    policy = random_policy(cfg, seed=seed, n_samples=n_samples, jitter=jitter)
    ema_model = Ema(policy, cfg.train).model if ema else None
    info = {
        "kind": "random-init",
        "seed": seed,
        "jitter": jitter,
        "normalizer": f"fitted on {n_samples} synthetic samples",
    }
    return save_checkpoint(out, cfg, policy, ema=ema_model, info=info)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default="tiny", help="preset name (hommi.config.PRESETS)")
    ap.add_argument("--out", required=True, help="checkpoint directory to write")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--samples", type=int, default=8, help="synthetic samples for the normalizer")
    ap.add_argument("--encoder-weights", default=None, help="local DINOv3 file (.pth Meta layout or .safetensors)")
    ap.add_argument("--no-ema", action="store_true", help="do not write ema.safetensors")
    ap.add_argument("--jitter", type=float, default=0.02, help="noise on the zero-init DiT layers (0: exact init)")
    args = ap.parse_args(argv)
    cfg = get_config(args.config)
    if args.encoder_weights:
        enc = cfg.model.encoder.model_copy(update={"weights": args.encoder_weights})
        cfg = cfg.model_copy(update={"model": cfg.model.model_copy(update={"encoder": enc})})
    path = make_random_checkpoint(
        cfg, args.out, seed=args.seed, n_samples=args.samples, ema=not args.no_ema, jitter=args.jitter
    )
    print(json.dumps({"checkpoint": str(path), "config": cfg.name, "seed": args.seed}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
