"""``make train CONFIG=... DATA=...``: train a HoMMI policy (one process, or ``torchrun`` for DDP).

    python -m hommi.training.train --config tiny --data data.zarr [--data more.zarr.zip] --out runs/x
        [--set train.epochs=50 --set train.batch_size=8] [--encoder-weights dinov3_vitb16.pth]
        [--allow-random-encoder] [--resume] [--device auto] [--no-progress]
    torchrun --nproc_per_node=8 -m hommi.training.train --config hommi --data ... --out ...

``--config`` is a preset name (``hommi.config.PRESETS``) or a YAML file holding a ``PolicyConfig`` dict, with
an optional ``base: <preset>`` to start from. ``--set`` takes dotted paths with YAML values. The last line
on stdout is a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

from common.config import _parse_value, _set_path, deep_merge, read_yaml
from common.errors import ConfigError, HommiError
from hommi.config import PRESETS, PolicyConfig, config_from_json, get_config


def resolve_config(name: str, overrides: list[str], encoder_weights: str | None = None) -> PolicyConfig:
    if name in PRESETS:
        base = get_config(name).model_dump(mode="json")
    elif Path(name).is_file():
        data = read_yaml(name)
        start = data.pop("base", None)
        base = deep_merge(get_config(start).model_dump(mode="json") if start else {}, data)
    else:
        raise ConfigError(f"--config {name!r} is neither a preset ({', '.join(sorted(PRESETS))}) nor a file")
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key.path=value")
        key, value = item.split("=", 1)
        _set_path(base, key.strip().split("."), _parse_value(value, f"--set {key}"))
    if encoder_weights is not None:
        _set_path(base, ["model", "encoder", "weights"], encoder_weights)
    return config_from_json(base)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hommi.training.train", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", required=True, help="preset name or YAML file")
    ap.add_argument("--data", action="append", required=True, help="dataset path (repeat, or comma-separate)")
    ap.add_argument("--out", required=True, help="run directory")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config override")
    ap.add_argument("--encoder-weights", default=None, help="local DINOv3 weights (Meta .pth / timm / HF safetensors)")
    ap.add_argument("--allow-random-encoder", action="store_true", help="train a real-size DINOv3 from random init")
    ap.add_argument("--resume", action="store_true", help="continue from <out>/latest")
    ap.add_argument("--device", default="auto")
    ap.add_argument("--no-progress", action="store_true")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    data = [p for item in args.data for p in item.split(",") if p]
    try:
        cfg = resolve_config(args.config, args.set, args.encoder_weights)
        from hommi.training.loop import Trainer

        trainer = Trainer(
            cfg,
            data,
            args.out,
            resume=args.resume,
            allow_random_encoder=args.allow_random_encoder,
            device=args.device,
            progress_bar=not args.no_progress,
        )
        try:
            summary: dict[str, Any] = trainer.fit()
        finally:
            trainer.close()
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if trainer.env.is_main:
        print(json.dumps(summary, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
