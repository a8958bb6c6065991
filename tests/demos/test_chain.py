"""The whole learning chain on CPU, through the make targets a user runs: simulated demonstrations (``make
demos``) -> ``make ingest`` -> a short tiny-config ``make train`` -> ``make eval`` with 2 episodes. Every stage's
output is checked (files, episodes, labels, checkpoint, metrics, results), not the success rate: a few training
steps on two demonstrations learn nothing. Cameras are small so the chain fits in a few minutes on 2 cores."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
VENV = Path(sys.prefix)


def _make(target: str, *args: str, timeout: float) -> str:
    cmd = ["make", "-s", "-C", str(REPO), "-o", str(VENV / ".installed-stamp"), f"VENV={VENV}", target, *args]
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(REPO))
    p = subprocess.run(cmd, check=False, capture_output=True, text=True, timeout=timeout, env=env)
    assert p.returncode == 0, f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout[-3000:]}\n{p.stderr[-3000:]}"
    return p.stdout


def _last_json(out: str) -> dict:
    return json.loads([line for line in out.splitlines() if line.startswith("{")][-1])


@pytest.mark.integration
@pytest.mark.timeout(1800)
def test_demos_ingest_train_eval(tmp_path: Path) -> None:
    export, data, run, ev = tmp_path / "export", tmp_path / "data.zarr", tmp_path / "run", tmp_path / "eval"
    sizes = "--set record.sizes.head_main=[160,120] --set record.sizes.wrist_main=[96,72] --no-progress"
    # seeds 11 and 12: laundry layouts with short plans (about 25 s each)
    s = _last_json(_make("demos", "SCENE=laundry", "N=2", "SEED0=11", f"OUT={export}", f"ARGS={sizes}", timeout=900))
    assert s["demos"] == 2 and s["new"] == 2
    rows = [json.loads(x) for x in (export / "simhuman_manifest.jsonl").read_text().splitlines()]
    assert [r["seed"] for r in rows] == [11, 12] and all(isinstance(r["success"], bool) for r in rows)
    assert len(list(export.rglob("*_demonstration_*.json"))) == 6

    s = _last_json(_make("ingest", f"SRC={export}", f"OUT={data}", "ARGS=--no-plots", timeout=900))
    assert s["written"] == 2 and s["errors"] == 0, s
    from hommi.data.store import Dataset

    ds = Dataset(data)
    assert ds.n_episodes == 2 and ds.step_rate_hz == 60.0
    metas = [e.meta for e in ds.episodes]
    assert all(m.origin == "sim" and m.task == "laundry" for m in metas)
    assert {m.operator_height_m for m in metas} <= {1.67, 1.82}
    assert [m.success for m in metas] == [r["success"] for r in rows]

    train_set = (
        "train.max_steps=6 train.batch_size=4 train.num_workers=0 train.val_every_epochs=1 train.log_every_steps=2"
    )
    s = _last_json(
        _make(
            "train", "CONFIG=tiny", f"DATA={data}", f"OUT={run}", f"SET={train_set}", "ARGS=--no-progress", timeout=900
        )
    )
    assert s["step"] == 6
    for f in ("model.safetensors", "ema.safetensors", "normalizer.json", "config.json"):
        assert (run / "latest" / f).is_file(), f
    assert (run / "metrics.jsonl").read_text().strip() and (run / "curves.png").is_file()

    s = _last_json(
        _make(
            "eval",
            f"POLICY={run / 'latest'}",
            "SCENE=laundry",
            "N=2",
            f"EVAL_ARGS=--cameras small --timeout 4 --first-seed 1000 --out {ev}",
            timeout=900,
        )
    )
    res = json.loads((ev / "results.json").read_text())
    assert len(res["episodes"]) == 2 and [e["seed"] for e in res["episodes"]] == [1000, 1001]
    assert (ev / "results.md").is_file() and (ev / "results.png").is_file()
