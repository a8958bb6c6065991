"""Run the replayer inside the test process against an in-process router (fast; no interpreter start-up)."""

from __future__ import annotations

import asyncio
import contextlib
import queue
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from common import codec
from common.keys import Keys
from common.schemas import Clock as ClockMsg
from common.schemas import ClockAck
from common.service import Runtime, zenoh_config
from services.recorder.config import ReplayConfig
from services.recorder.replay import Replayer, prepare
from tests.harness import client_config


async def replay_inproc(path: Path, port: int, timeout_s: float = 30.0, **fields: Any) -> dict[str, Any]:
    """Replay ``path`` with ``ReplayConfig(**fields)`` through the router on ``port``; returns the summary."""
    cfg = ReplayConfig(zenoh=client_config(port), **fields)
    plan = prepare(cfg, path)
    session = await asyncio.to_thread(zenoh.open, zenoh_config(cfg.zenoh))
    rt = Runtime("replay", cfg, session, asyncio.get_running_loop(), clock_master=True)
    try:
        r = Replayer(rt, cfg, path, plan)
        await asyncio.wait_for(r.run(), timeout_s)
        return r.summary()
    finally:
        rt.close()
        session.close()


class FakeParticipant:
    """A lockstep participant in a test session: on every new Clock it waits for the inputs named in ``seqs``,
    calls ``check(clock, received)``, then acknowledges from its own thread (never from a zenoh callback)."""

    def __init__(
        self,
        s: zenoh.Session,
        keys: Keys,
        name: str,
        check: Callable[[ClockMsg, dict[str, list[Any]]], None],
        hold_first_ack_s: float = 0.0,
    ) -> None:
        self.s = s
        self.keys = keys
        self.name = name
        self.check = check
        self.hold_first_ack_s = hold_first_ack_s
        self.received: dict[str, list[Any]] = {}
        self.last_seq: dict[str, int] = {}
        self.clocks: list[ClockMsg] = []
        self.errors: list[str] = []
        self._lock = threading.Lock()
        self._ticks: queue.Queue[ClockMsg] = queue.Queue()
        self._stop = threading.Event()
        self._ack = s.declare_publisher(keys.clock_ack(name))
        self._sub = s.declare_subscriber(keys.all, self._on_sample)
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._token: Any = None

    def __enter__(self) -> FakeParticipant:
        self._thread.start()
        self._token = self.s.liveliness().declare_token(self.keys.live(self.name))
        return self

    def __exit__(self, *a: object) -> None:
        self._stop.set()
        self._thread.join(5)
        for h in (self._token, self._sub, self._ack):
            with contextlib.suppress(Exception):
                h.undeclare()

    def _on_sample(self, sample: zenoh.Sample) -> None:
        key = str(sample.key_expr)
        if key.startswith(self.keys.clock):
            if key == self.keys.clock:
                self._ticks.put(codec.decode(sample.payload.to_bytes(), ClockMsg))
            return
        msg = codec.decode_any(sample.payload.to_bytes())
        with self._lock:
            self.received.setdefault(key, []).append(msg)
            seq = getattr(msg, "seq", None)
            if isinstance(seq, int):
                self.last_seq[key] = max(self.last_seq.get(key, -1), seq)

    def _run(self) -> None:
        done = -1
        while not self._stop.is_set():
            try:
                clock = self._ticks.get(timeout=0.05)
            except queue.Empty:
                continue
            self.clocks.append(clock)
            if clock.step <= done:
                if clock.step == done:
                    self._send_ack(clock)  # a re-published tick: acknowledge again
                continue
            if not self._wait_inputs(clock.seqs):
                self.errors.append(f"step {clock.step}: inputs {clock.seqs} did not arrive")
            with self._lock:
                snapshot = {k: list(v) for k, v in self.received.items()}
            try:
                self.check(clock, snapshot)
            except AssertionError as e:
                self.errors.append(f"step {clock.step}: {e}")
            if done == -1 and self.hold_first_ack_s:
                self._stop.wait(self.hold_first_ack_s)  # provoke the replayer's re-publishing
            done = clock.step
            self._send_ack(clock)

    def _wait_inputs(self, seqs: dict[str, int], timeout: float = 5.0) -> bool:
        deadline = threading.Event()
        for _ in range(int(timeout / 0.002)):
            with self._lock:
                if all(self.last_seq.get(k, -1) >= v for k, v in seqs.items()):
                    return True
            deadline.wait(0.002)
        return False

    def _send_ack(self, clock: ClockMsg) -> None:
        self._ack.put(codec.encode(ClockAck(service=self.name, t_ns=clock.t_ns, step=clock.step)))
