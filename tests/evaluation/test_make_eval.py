"""``make eval`` for the expert with 2 short episodes: the whole pipeline in lockstep with the ``eval``
participant, a reset per episode, and every output (JSON, Markdown, PNG) complete and consistent."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from evaluation.closed_loop import wilson
from tests.integration.procs import REPO, env

pytestmark = pytest.mark.integration


def test_wilson_interval() -> None:
    assert wilson(0, 0) == (0.0, 1.0)
    lo, hi = wilson(19, 20)
    assert lo == pytest.approx(0.7639, abs=1e-3) and hi == pytest.approx(0.9911, abs=1e-3)
    lo, hi = wilson(20, 20)
    assert hi == 1.0 and lo == pytest.approx(0.8389, abs=1e-3)


def test_make_eval_runs_two_short_expert_episodes_and_writes_the_report(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    venv = Path(sys.prefix)
    args = f"--timeout 4 --cameras small --rrd --out {out}"
    p = subprocess.run(
        [
            "make",
            "--no-print-directory",  # under `make test` the parent's MAKEFLAGS would add "make[1]: ..." lines
            "-o",
            str(venv / ".installed-stamp"),
            f"VENV={venv}",
            "eval",
            "POLICY=expert",
            "SCENE=laundry",
            "N=2",
            f"EVAL_ARGS={args}",
        ],
        cwd=REPO,
        env=env(),
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert p.returncode == 0, p.stderr[-4000:]
    summary = json.loads([ln for ln in p.stdout.splitlines() if ln.startswith("{")][-1])
    res = json.loads((out / "results.json").read_text())
    assert summary["aggregate"] == res["aggregate"]
    eps = res["episodes"]
    assert [e["episode"] for e in eps] == [1, 2] and [e["seed"] for e in eps] == [0, 1]
    for e in eps:
        # 4 s is far too short to finish the task: each episode ends at its timeout, after the reset took effect
        assert not e["success"] and e["sim_s"] == pytest.approx(4.0, abs=0.02)
        assert e["collisions"] == 0 and e["tracking_samples"] >= 20
        assert e["tracking_mm_p95"] is not None and e["tracking_mm_p95"] < 10.0
        assert e["counters"]["exec_bridge"]["stale_executed"] == 0
    agg = res["aggregate"]
    assert agg["episodes"] == 2 and agg["successes"] == 0 and agg["success_ci95"][0] == 0.0
    assert agg["startup_s"] > agg["reset_wall_s_mean"] > 0 and agg["sim_s_per_wall_s"] > 0
    assert "crashed" not in agg
    md = (out / "results.md").read_text()
    assert "success **0/2" in md and md.count("\n| ") == 3  # header + 2 episodes
    assert (out / "results.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "deployment.yaml").is_file() and (out / "logs" / "sim.log").is_file()
    # --rrd: an MCAP per episode and the rerun recording drawn from it
    assert len(summary["rrd"]) == 2
    for e in eps:
        mcap = Path(e["mcap"])
        assert mcap.stat().st_size > 10_000 and mcap.with_suffix(".rrd").stat().st_size > 10_000
        assert str(mcap.with_suffix(".rrd")) in summary["rrd"]
    # Episode 2 (seed 1, after a reset) is the episode seed 1 gives alone in a fresh pipeline: the reset leaves
    # nothing behind and nothing in it depends on wall-clock timing (camera seqs restarted per episode once, so the
    # bridge's lockstep catch-up did not wait for episode 2's frames and identical runs differed).
    alone = tmp_path / "alone"
    solo_args = ["--episodes", "1", "--first-seed", "1", "--timeout", "4", "--cameras", "small"]
    q = subprocess.run(
        [sys.executable, "-m", "tools.evaluate", "--scene", "laundry", *solo_args, "--out", str(alone)],
        cwd=REPO,
        env=env(),
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert q.returncode == 0, q.stderr[-4000:]
    solo = json.loads((alone / "results.json").read_text())["episodes"][0]
    same = ("seed", "sim_s", "collisions", "tracking_mm_p50", "tracking_mm_p95", "tracking_mm_max", "tracking_samples")
    assert {k: solo[k] for k in same} == {k: eps[1][k] for k in same}
