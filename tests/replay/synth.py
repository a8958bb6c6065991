"""Small synthetic recordings written with the recorder's own writer (no zenoh, no sim)."""

from __future__ import annotations

from pathlib import Path

from common import codec
from common.keys import Keys
from common.schemas import Clock, Message
from recording.writer import Received, RecordingWriter
from tests.exec_bridge.synth import frame_at, state_at

KEYS = Keys("rby1")
MS = 1_000_000
STEP_NS = 10 * MS


def write(path: Path, items: list[tuple[str, Message | bytes, int]], **kw: object) -> Path:
    """``(key, message or raw bytes, log_time_ns)`` in order -> an MCAP file."""
    w = RecordingWriter(path, **kw)  # type: ignore[arg-type]
    try:
        w.add_metadata("hommi", {"robot_id": "rby1", "key": KEYS.all})
        for key, msg, log_ns in items:
            payload = msg if isinstance(msg, bytes) else codec.encode(msg)
            w.add(Received(key, payload, log_ns, "application/msgpack"))
    finally:
        w.close()
    return path


def lockstep_items(steps: int, t0_ns: int = 1_000_000_000, log0_ns: int = 5_000_000_000) -> list:  # type: ignore[type-arg]
    """A lockstep run's sim outputs: state every step, a 16x16 head frame every 5 steps (captured at the step,
    delivered 2 steps later), a Clock per step; log times 1 ms apart per step (the recorder's arrival order)."""
    out: list[tuple[str, Message, int]] = []
    pending: list[tuple[int, Message]] = []
    for k in range(steps):
        t = t0_ns + k * STEP_NS
        log = log0_ns + k * MS
        if k % 5 == 0:
            pending.append((t + 2 * STEP_NS, frame_at("head", "rgb", t, 2 * STEP_NS, k // 5)))
        out.append((KEYS.robot_state, state_at(t, k), log))
        for due, f in [p for p in pending if p[0] <= t]:
            out.append((KEYS.camera("head", "rgb"), f, log))
            pending.remove((due, f))
        out.append((KEYS.clock, Clock(t_ns=t, step=k, seqs={KEYS.robot_state: k}), log))
    return out
