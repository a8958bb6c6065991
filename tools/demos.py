"""``python -m tools.demos --scene laundry --n 50 --out DIR``: simulated-human demonstrations in the iPhone
export layout (``simhuman``), ready for ``make ingest SRC=DIR``.

Prints one JSON summary line at the end (demonstrations, successes, the seeds that failed their task's success
predicate, timing per demonstration); every demonstration, failed or not, is in ``DIR/simhuman_manifest.jsonl``.
Exit status 0 when every demonstration was written (failed predicates included: they are labelled, not
errors), 2 on a bad argument or config.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import yaml
from pydantic import ValidationError

from common.config import deep_merge, read_yaml
from common.errors import ConfigError


def _set(d: dict, key: str, value: str) -> None:
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = yaml.safe_load(value)


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from simhuman.generate import GenerateConfig, generate

    ap = argparse.ArgumentParser(prog="python -m tools.demos", description=__doc__)
    ap.add_argument("--scene", default=None, help="task scene (laundry, delivery, tablescape)")
    ap.add_argument("--n", type=int, default=None, help="number of demonstrations")
    ap.add_argument("--out", type=Path, help="export folder to write (created; resumable)")
    ap.add_argument(
        "--robot-calibration",
        type=Path,
        metavar="FILE",
        help="write a robot camera calibration whose wrist cameras see what the phones saw (for make eval: "
        "--set sim:calibration=FILE) and exit",
    )
    ap.add_argument("--seed0", type=int, default=None, help="seed of the first demonstration")
    ap.add_argument("--workers", type=int, default=None, help="processes (one MuJoCo world each)")
    ap.add_argument("--config", type=Path, help="YAML file with GenerateConfig fields")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="e.g. record.depth_on=all")
    ap.add_argument("--no-progress", action="store_true")
    ap.add_argument("--print-config", action="store_true", help="print the resolved config and exit")
    a = ap.parse_args(argv)
    try:
        data = read_yaml(a.config) if a.config else {}
        for k, v in (("scene", a.scene), ("n", a.n), ("seed0", a.seed0), ("workers", a.workers)):
            if v is not None:
                data[k] = v
        over: dict = {}
        for kv in a.set:
            if "=" not in kv:
                raise ConfigError(f"--set {kv!r}: expected KEY=VALUE")
            k, v = kv.split("=", 1)
            _set(over, k, v)
        cfg = GenerateConfig.model_validate(deep_merge(data, over))
    except (ConfigError, ValidationError, yaml.YAMLError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if a.print_config:
        print(yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False))
        return 0
    if a.robot_calibration is not None:
        from simhuman.robot_views import write

        print(json.dumps({"robot_calibration": str(write(a.robot_calibration, cfg.record.gripper))}))
        return 0
    if a.out is None:
        print("error: --out is required", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    rows = list(generate(cfg, a.out, progress=not a.no_progress))
    from simhuman.generate import read_manifest

    allrows = [r for s, r in sorted(read_manifest(a.out).items()) if cfg.seed0 <= s < cfg.seed0 + cfg.n]
    wall = np.array([r["wall_s"] for r in rows]) if rows else np.zeros(0)
    cpu = np.array([r["cpu_s"] for r in rows]) if rows else np.zeros(0)
    dur = np.array([r["duration_s"] for r in rows]) if rows else np.zeros(0)
    summary = {
        "out": str(a.out),
        "scene": cfg.scene,
        "demos": len(allrows),
        "new": len(rows),
        "success": sum(bool(r["success"]) for r in allrows),
        "failed_seeds": [r["seed"] for r in allrows if not r["success"]],
        "demo_s_p50": round(float(np.median(dur)), 2) if rows else None,
        "wall_s_per_demo_p50": round(float(np.median(wall)), 1) if rows else None,
        "cpu_s_per_demo_p50": round(float(np.median(cpu)), 1) if rows else None,
        "wall_s_per_30s_of_demo_p50": round(float(np.median(wall / np.maximum(dur, 1e-9)) * 30.0), 1) if rows else None,
        "wall_s": round(time.perf_counter() - t0, 1),
        "load_avg_1m": round(os.getloadavg()[0], 1),
    }
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
