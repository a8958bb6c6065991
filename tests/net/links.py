"""The lockstep pipeline with the policy server behind the fault proxy (as if on a GPU box across a link)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import yaml
import zenoh

from common.keys import Keys
from common.schemas import ActionChunk, WbcTarget
from netfault import FaultProxy
from tests.conftest import free_port
from tests.integration.pipeline import Recording, lockstep_config, run_launcher
from tests.integration.procs import router_proc, session

KEYS = Keys("rby1")


def remote_policy_config(
    tmp: Path, port: int, policy_port: int | None = None, *, offset_ms: float = 0.0, name: str = "pipeline"
) -> Path:
    """Lockstep pipeline; the policy server connects to ``policy_port`` (the proxy) without shared memory
    (another host has none: every byte crosses the link) and with its clock offset by ``offset_ms``."""
    path = lockstep_config(tmp, port)
    cfg = yaml.safe_load(path.read_text())
    ps = cfg["policy_server"]
    ps["zenoh"] = {"connect": [f"tcp/127.0.0.1:{policy_port or port}"], "shared_memory": False, "lease_ms": 1000}
    ps["clients"] = ["bridge"]
    if offset_ms:
        ps["test_clock_offset_ms"] = offset_ms
    cfg["common"]["zenoh"]["lease_ms"] = 1000
    cfg["common"]["lockstep_timeout_s"] = 60.0  # a loaded 2-core machine can take long to load the sim
    out = tmp / f"{name}.yaml"
    out.write_text(yaml.safe_dump(cfg))
    return out


@contextlib.contextmanager
def remote_pipeline(tmp: Path, **cfg_kw: Any) -> Iterator[tuple[FaultProxy, Path, Recording, zenoh.Session]]:
    """A router, a fault proxy in front of it for the policy server, and a recording of targets/states/chunks.
    Run the launcher on the yielded config inside the block."""
    port = free_port()
    rec = Recording()
    with router_proc(port), session(port) as s, FaultProxy(("127.0.0.1", port), seed=7) as fp:
        subs = rec.attach(s, KEYS)
        try:
            yield fp, remote_policy_config(tmp, port, fp.port, **cfg_kw), rec, s
        finally:
            for sub in subs:
                sub.undeclare()


def run(config: Path, duration_s: float) -> dict[str, Any]:
    rc, summary, err = run_launcher(config, duration_s=duration_s)
    assert rc == 0, f"launcher failed: {summary}\n{err[-3000:]}"
    return summary


def tcp_steps_m(rec: Recording, every_ns: int = 100_000_000) -> np.ndarray:
    """Largest TCP displacement (either hand) over each 0.1 s of robot time, from the measured states."""
    with rec.lock:
        states = sorted(rec.states, key=lambda s: s.capture_ns)
    t = np.array([s.capture_ns for s in states])
    p = np.array([np.concatenate([s.ee_left[:3], s.ee_right[:3]]) for s in states])
    out = []
    for i in range(len(t)):
        j = int(np.searchsorted(t, t[i] + every_ns))
        if j >= len(t):
            break
        out.append(max(np.linalg.norm(p[j, :3] - p[i, :3]), np.linalg.norm(p[j, 3:] - p[i, 3:])))
    return np.array(out)


def target_track(rec: Recording) -> list[tuple[int, int, bool, tuple[float, ...]]]:
    """The targets as the WBC takes them: one per seq (a participant re-sends its last message when the sim
    re-publishes a tick, and consumers dedupe by seq)."""
    out: dict[int, tuple[int, int, bool, tuple[float, ...]]] = {}
    with rec.lock:
        for t in rec.targets:
            pose = tuple(np.round(np.concatenate([t.ee_left, t.ee_right, t.look_at]), 12))
            row = (t.seq, t.start_ns, t.hold, pose)
            assert out.setdefault(t.seq, row) == row, f"target seq {t.seq} sent twice with different content"
    return [out[k] for k in sorted(out)]


def chunk_track(rec: Recording) -> list[tuple[int, int, bytes]]:
    with rec.lock:
        return [(c.request_id, c.anchor_ns, c.actions.tobytes()) for c in rec.chunks if isinstance(c, ActionChunk)]


__all__ = ["KEYS", "WbcTarget", "chunk_track", "remote_pipeline", "run", "target_track", "tcp_steps_m"]
