"""Replay fixtures: one lockstep sim run recorded at test time (the golden run), and replays of it against live
exec_bridge and WBC processes, each recorded by the recorder itself. Every process is killed on the way out."""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import zenoh

from common.keys import Keys
from common.service import query_health
from tests.conftest import free_port
from tests.integration.pipeline import lockstep_config, run_launcher
from tests.integration.procs import REPO, env, router_proc, session

GOLDEN_SIM_S = 3.0
KEYS = Keys("rby1")


@contextlib.contextmanager
def spawn(args: list[str], log: Path) -> Iterator[subprocess.Popen[str]]:
    """A ``python -m ...`` child with stdout to ``log``.out and stderr to ``log``.err (pipes could fill up)."""
    with open(log.with_suffix(".out"), "w") as out, open(log.with_suffix(".err"), "w") as err:
        p = subprocess.Popen([sys.executable, *args], cwd=REPO, env=env(), stdout=out, stderr=err, text=True)
        try:
            yield p
        finally:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(5)


def tail(log: Path, n: int = 3000) -> str:
    return "".join(p.read_text()[-n:] for p in (log.with_suffix(".out"), log.with_suffix(".err")) if p.exists())


def _live(s: zenoh.Session, name: str) -> bool:
    return any(r.ok is not None for r in s.liveliness().get(KEYS.live(name), timeout=0.5))


def wait_live(s: zenoh.Session, name: str, p: subprocess.Popen[str], log: Path, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not _live(s, name):
        if p.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{name} did not come up (rc {p.poll()}):\n{tail(log)}")


@contextlib.contextmanager
def recording(cfg: Path, out: Path, s: zenoh.Session) -> Iterator[dict[str, Any]]:
    """Run the recorder CLI on ``out`` for the body of the ``with``; the dict gets its JSON summary."""
    log = out.with_suffix(".recorder")
    result: dict[str, Any] = {}
    with spawn(["-m", "services.recorder.record", "--config", str(cfg), "--out", str(out)], log) as p:
        wait_live(s, "recorder", p, log)
        yield result
        p.send_signal(signal.SIGINT)
        p.wait(20)
    assert p.returncode == 0, tail(log)
    result |= json.loads(log.with_suffix(".out").read_text().strip().splitlines()[-1])


@dataclass
class Golden:
    path: Path
    config: Path
    launch: dict[str, Any]
    recorder: dict[str, Any]


def record_golden(tmp: Path, sim_s: float = GOLDEN_SIM_S) -> Golden:
    """A lockstep run of the whole pipeline (sim, wbc, exec_bridge, scripted policy; small cameras), recorded by
    the recorder CLI from before the sim's first tick."""
    port = free_port()
    cfg = lockstep_config(tmp, port)
    out = tmp / "golden.mcap"
    with router_proc(port), session(port) as s, recording(cfg, out, s) as rec:
        rc, launch, err = run_launcher(cfg, duration_s=sim_s)
    assert rc == 0, f"golden run failed: {launch}\n{err[-3000:]}"
    assert rec["dropped"] == 0 and rec["error"] == "", rec
    return Golden(out, cfg, launch, rec)


@pytest.fixture(scope="session")
def golden(tmp_path_factory: pytest.TempPathFactory) -> Golden:
    """A 3 s recorded lockstep run of the whole pipeline (``record_golden``)."""
    return record_golden(tmp_path_factory.mktemp("golden"))


@dataclass
class ReplayRun:
    path: Path  # the recording of the replay
    summary: dict[str, Any]  # the replayer's JSON summary
    health: dict[str, Any]  # counters of the live services, taken when the replay ended


def replay_live(golden: Golden, tmp: Path, services: list[str], replay_args: list[str]) -> ReplayRun:
    """Start ``services`` (python -m services.<name>) on a fresh router, replay the golden recording with
    ``replay_args``, record everything; return the replay's recording, summary and the services' health."""
    port = free_port()
    cfg = lockstep_config(tmp, port)
    out = tmp / "replay.mcap"
    health: dict[str, Any] = {}
    with router_proc(port), session(port) as s, recording(cfg, out, s), contextlib.ExitStack() as stack:
        for name in services:
            stack.enter_context(spawn(["-m", f"services.{name}", "--config", str(cfg)], tmp / name))
        rlog = tmp / "replayer"
        args = ["-m", "services.recorder.replay", str(golden.path), "--config", str(cfg), *replay_args]
        with spawn(args, rlog) as rp:
            rp.wait(120)
        assert rp.returncode == 0, tail(rlog)
        summary = json.loads(rlog.with_suffix(".out").read_text().strip().splitlines()[-1])
        for name in services:
            h = query_health(s, KEYS, name, timeout=3.0)
            assert h is not None, f"{name} did not answer its health query:\n{tail(tmp / name)}"
            health[name] = {"counters": h.counters, "errors": h.errors, "state": h.state}
    return ReplayRun(out, summary, health)


@pytest.fixture(scope="session")
def standin_replays(golden: Golden, tmp_path_factory: pytest.TempPathFactory) -> list[ReplayRun]:
    """Two lockstep replays of the golden run: the replayer stands in for the sim (cameras, state, scene) and the
    policy server (recorded chunks) in front of live exec_bridge and wbc processes."""
    return [
        replay_live(
            golden, tmp_path_factory.mktemp(f"standin{i}"), ["wbc", "exec_bridge"], ["--lockstep", "--as-policy"]
        )
        for i in range(2)
    ]
