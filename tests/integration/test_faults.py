"""Faults between the bridge and the policy server, across real processes (wall clock, a fake robot):
a backend that takes 300 ms, a server that dies mid-run, one that restarts, and malformed replies.
Always: zero stale actions executed; hold within 100 ms of losing the server; smooth resume."""

from __future__ import annotations

import signal
import threading
import time

import numpy as np
import pytest
import zenoh

from common import codec
from common.errors import DecodeError
from common.keys import Keys
from common.schemas import WbcTarget
from common.service import query_health
from tests.conftest import free_port
from tests.integration.procs import FakeRobot, proc, router_proc, service_args, session

pytestmark = pytest.mark.integration

BRIDGE_SETS = ("inputs=['rgb/head']", "cameras={head: {timestamp: receive, latency_ms: 0}}")


def policy_sets(delay_s: float = 0.0) -> tuple[str, ...]:
    return (
        'backend.options.obs_spec={"rgb/head": [16, 16, 3]}',
        f"backend.options.infer_delay_s={delay_s}",
    )


class TargetLog:
    def __init__(self, s: zenoh.Session, keys: Keys) -> None:
        self.items: list[tuple[float, WbcTarget]] = []
        self.lock = threading.Lock()
        self.sub = s.declare_subscriber(keys.wbc_target, self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            t = codec.decode(sample.payload.to_bytes(), WbcTarget)
        except DecodeError:
            return
        with self.lock:
            self.items.append((time.monotonic(), t))

    def snapshot(self) -> list[tuple[float, WbcTarget]]:
        with self.lock:
            return list(self.items)


def _wait(pred, timeout: float = 20.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise TimeoutError("condition not met")
        time.sleep(0.02)


def _counter(s: zenoh.Session, keys: Keys, svc: str, name: str) -> int:
    h = query_health(s, keys, svc, 2.0)
    return 0 if h is None else h.counters.get(name, 0)


def _tracking(items: list[tuple[float, WbcTarget]]) -> list[WbcTarget]:
    return [t for _, t in items if not t.hold]


def _max_step(targets: list[WbcTarget]) -> float:
    """Largest change of the left TCP target between consecutive 10 Hz targets (m)."""
    p = np.array([t.ee_left[:3] for t in targets])
    return float(np.max(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0


def test_slow_backend_300ms_drops_stale_actions_and_never_executes_them() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router_proc(port), session(port) as s:
        log = TargetLog(s, keys)
        with (
            proc(service_args("services.policy_server", port, *policy_sets(0.3))),
            proc(service_args("services.exec_bridge", port, *BRIDGE_SETS)),
            FakeRobot(s, keys),
        ):
            _wait(lambda: _counter(s, keys, "exec_bridge", "replies") >= 5, 30)
            h = query_health(s, keys, "exec_bridge")
            assert h is not None
            # 300 ms inference: the first ~6 of 32 actions are stale on arrival, dropped, never executed
            assert h.counters.get("stale_dropped", 0) >= 5 * 5
            assert h.counters.get("stale_executed", 0) == 0
            assert h.metrics["rtt_ms_p50"] >= 300
            tracking = _tracking(log.snapshot())
            assert len(tracking) >= 10
            assert _max_step(tracking) < 0.05  # smooth across chunk seams


def test_server_dies_then_restarts_hold_within_100ms_and_resume_smoothly() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router_proc(port), session(port) as s:
        log = TargetLog(s, keys)
        with proc(service_args("services.exec_bridge", port, *BRIDGE_SETS)), FakeRobot(s, keys, follow_targets=True):
            with proc(service_args("services.policy_server", port, *policy_sets())) as policy:
                _wait(lambda: _counter(s, keys, "exec_bridge", "replies") >= 5, 30)
                _wait(lambda: len(_tracking(log.snapshot())) >= 5)
                t_kill = time.monotonic()
                policy.send_signal(signal.SIGKILL)
                policy.wait(5)
                _wait(lambda: any(t.hold and t.hold_reason == "policy_lost" for _, t in log.snapshot()), 5)
            first_hold = min(ts for ts, t in log.snapshot() if t.hold and t.hold_reason == "policy_lost")
            assert first_hold - t_kill < 0.1, f"hold after {1e3 * (first_hold - t_kill):.0f} ms"
            n_before = len(_tracking(log.snapshot()))
            held = [t for _, t in log.snapshot() if t.hold][-1]
            time.sleep(0.5)
            assert all(t.hold for ts, t in log.snapshot() if ts > first_hold + 0.15)  # stays held
            with proc(service_args("services.policy_server", port, *policy_sets())):
                _wait(lambda: len(_tracking(log.snapshot())) >= n_before + 8, 30)
                after = [t for ts, t in log.snapshot() if ts > first_hold and not t.hold]
                # resume starts at the held pose and blends into the new plan without a jump
                assert np.linalg.norm(after[0].ee_left[:3] - held.ee_left[:3]) < 0.05
                assert _max_step(after) < 0.05
                assert _counter(s, keys, "exec_bridge", "stale_executed") == 0
                assert _counter(s, keys, "exec_bridge", "policy_lost") == 1


def test_malformed_replies_are_rejected_and_counted() -> None:
    port = free_port()
    keys = Keys("rby1")
    with (
        router_proc(port),
        session(port) as s,
        proc(service_args("services.policy_server", port, *policy_sets())),
        proc(service_args("services.exec_bridge", port, *BRIDGE_SETS)),
        FakeRobot(s, keys),
    ):
        _wait(lambda: _counter(s, keys, "exec_bridge", "replies") >= 2, 30)
        pub = s.declare_publisher(keys.policy_actions("bridge"))
        for i in range(20):
            pub.put(b"\x93\x01\x02" + bytes([i]) * 40)
        _wait(lambda: query_health(s, keys, "exec_bridge").streams["actions"].rejected >= 20, 10)  # type: ignore[union-attr]
        # still serving afterwards
        n = _counter(s, keys, "exec_bridge", "replies")
        _wait(lambda: _counter(s, keys, "exec_bridge", "replies") > n + 2, 10)
        assert _counter(s, keys, "exec_bridge", "stale_executed") == 0
