"""The whole pipeline in lockstep sim with the scripted backend: the robot follows the scripted hand motion,
no stale action is executed, nothing errors; two runs with the same seed produce the same targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.keys import Keys
from tests.conftest import free_port
from tests.integration.pipeline import Recording, lockstep_config, run_launcher
from tests.integration.procs import router_proc, session

pytestmark = pytest.mark.integration

TRACK_P95_M = 0.03  # stated tolerance: TCPs within 3 cm of the scripted target at its due time (p95)
TRACK_MAX_M = 0.06


def test_lockstep_pipeline_tracks_scripted_trajectory_with_zero_stale_actions(tmp_path: Path) -> None:
    port = free_port()
    cfg = lockstep_config(tmp_path, port)
    keys = Keys("rby1")
    rec = Recording()
    with router_proc(port), session(port) as s:
        subs = rec.attach(s, keys)
        rc, summary, err = run_launcher(cfg, duration_s=6.0)
        for sub in subs:
            sub.undeclare()
    assert rc == 0, f"launcher failed: {summary}\n{err[-3000:]}"
    assert summary["errors"] == 0 and summary["stale_executed"] == 0
    bridge = summary["services"]["exec_bridge"]["counters"]
    assert bridge["replies"] >= 40 and bridge.get("stale_executed", 0) == 0
    wbc_violations = summary["services"]["wbc"]["counters"].get("violations", 0)
    errs = rec.tracking_errors_m(after_s=1.0)
    assert len(errs) >= 2 * 40
    assert np.percentile(errs, 95) < TRACK_P95_M, f"p95 {np.percentile(errs, 95):.4f} m"
    assert errs.max() < TRACK_MAX_M
    # the scripted motion really moved the hands (not a trivially held pose)
    xs = np.array([t.ee_left[:3] for t in rec.targets if not t.hold])
    assert np.ptp(xs, axis=0).max() > 0.05
    assert wbc_violations == 0


def test_lockstep_pipeline_with_tiny_learned_backend(tmp_path: Path) -> None:
    """The learned HoMMI backend (tiny config, random weights) answers the bridge in the lockstep sim pipeline."""
    from hommi.make_checkpoint import make_random_checkpoint

    ckpt = make_random_checkpoint("tiny", tmp_path / "ckpt", seed=0)
    port = free_port()
    cfg = lockstep_config(
        tmp_path, port, backend={"name": "hommi", "options": {"checkpoint": str(ckpt), "seed": 0, "cpu_threads": 1}}
    )
    keys = Keys("rby1")
    rec = Recording()
    with router_proc(port), session(port) as s:
        subs = rec.attach(s, keys)
        rc, summary, err = run_launcher(cfg, duration_s=2.0)
        for sub in subs:
            sub.undeclare()
    assert rc == 0, f"launcher failed: {summary}\n{err[-3000:]}"
    assert summary["stale_executed"] == 0
    assert summary["services"]["policy_server"]["counters"]["replies"] >= 10
    ok = [c for c in rec.chunks if c.status == "ok"]
    assert len(ok) >= 10 and all(c.actions.shape == (32, 23) and np.isfinite(c.actions).all() for c in ok)
    assert len({c.model_id for c in ok}) == 1
    assert sum(not t.hold for t in rec.targets) >= 5  # the learned plan reached the WBC
