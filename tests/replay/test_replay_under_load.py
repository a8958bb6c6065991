"""Lockstep is bit-identical whatever the load: a golden run and a stand-in replay of it, both with a busy-loop
process on every core (as in CI with a second heavy job), give byte-identical targets, windows, chunks and
commands. Before the handshake tick (``common.clock.LockstepTicker``) this failed: a target the bridge published in
the first tick reached the router before the WBC had subscribed, was lost, and the next Clock still named it."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.replay.conftest import record_golden, replay_live
from tests.replay.streams import load, stale_executions, unanswerable_at_the_end
from tests.replay.test_pipeline_replay import STALE_ARGS, assert_identical_commands

pytestmark = [pytest.mark.replay, pytest.mark.integration]


@contextlib.contextmanager
def cpu_hog(n: int | None = None) -> Iterator[list[subprocess.Popen[bytes]]]:
    """One busy-looping process per core (or ``n``), killed on the way out."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n or os.cpu_count() or 2)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait(5)


def test_golden_and_replay_are_bit_identical_with_every_core_busy(tmp_path: Path) -> None:
    with cpu_hog() as hogs:
        for d in ("golden", "replay"):
            (tmp_path / d).mkdir()
        golden = record_golden(tmp_path / "golden", sim_s=2.0)
        run = replay_live(golden, tmp_path / "replay", ["wbc", "exec_bridge"], ["--lockstep", "--as-policy"])
        assert all(h.poll() is None for h in hogs), "the load ran throughout"
    g, r = load(golden.path), load(run.path)
    assert unanswerable_at_the_end(run.summary["policy"]["missing_anchors"], g), run.summary["policy"]
    assert golden.launch["stale_executed"] == 0
    assert stale_executions(r, *STALE_ARGS) == []
    for name in ("targets", "obs", "chunks"):
        xg, xr = getattr(g, name), getattr(r, name)
        common = set(xg) & set(xr)
        assert len(common) >= 0.95 * len(xg), name
        differ = sorted(k for k in common if xg[k][1] != xr[k][1])
        assert not differ, f"{name} differ golden vs replay under load: {_first_difference(xg, xr, differ)}"
    assert_identical_commands("golden vs replay under load", g, r)


def _first_difference(xg: dict[Any, Any], xr: dict[Any, Any], differ: list[Any]) -> str:
    """Which messages differ and, for the first, each differing field (golden | replay): what CI prints, so a rare
    failure can be read without the run's files."""
    k = differ[0]
    a, b = xg[k][0], xr[k][0]
    names = [f for f in type(a).model_fields if repr(getattr(a, f)) != repr(getattr(b, f))]
    fields = "; ".join(f"{f}: {getattr(a, f)!r:.300} | {getattr(b, f)!r:.300}" for f in names)
    return f"{len(differ)} of {len(xg)} (keys {differ[:5]}); first {k}: {fields}"
