"""The policy server across an impaired link (``netfault`` proxy between its zenoh client and the router), in the
lockstep sim pipeline (sim, wbc, exec_bridge, policy server; scripted backend).

- 50 +- 20 ms latency each way and a server clock offset by +-500 ms change nothing: the same chunks (request
  ids, anchors, actions bit for bit) and the same targets as over a clean link, 0 stale actions executed;
- a 2 s partition: the router drops the server after its 1 s lease, the bridge holds within 100 ms of that,
  holds while it is gone, resumes when the link returns, no TCP step > 5 cm per 0.1 s, 0 stale executed;
- a reset in the middle of an action chunk: the partial chunk never reaches the bridge, the server reconnects,
  same guarantees.
Every counter is checked against what was injected.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from netfault import LinkFaults
from tests.integration.pipeline import Recording
from tests.net.links import KEYS, chunk_track, remote_pipeline, run, target_track, tcp_steps_m

pytestmark = pytest.mark.integration
MAX_STEP_M = 0.05


def _when_chunks(rec: Recording, n: int, action, timeout: float = 120.0) -> threading.Thread:  # type: ignore[no-untyped-def]
    """Run ``action`` on a thread once the recording holds ``n`` chunks (the pipeline is in steady state)."""

    def wait() -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with rec.lock:
                if len(rec.chunks) >= n:
                    action()
                    return
            time.sleep(0.01)

    t = threading.Thread(target=wait, daemon=True)
    t.start()
    return t


class LiveLog:
    """Wall times at which the test's own session saw the policy server's token go and come back."""

    def __init__(self, s: zenoh.Session) -> None:
        self.events: list[tuple[float, bool]] = []
        self.sub = s.liveliness().declare_subscriber(
            KEYS.live("policy_server"),
            lambda smp: self.events.append((time.monotonic(), smp.kind == zenoh.SampleKind.PUT)),
        )
        self.targets: list[tuple[float, bool, str]] = []


def _common_prefix(a: list, b: list) -> tuple[list, list]:  # type: ignore[type-arg]
    n = min(len(a), len(b))
    return a[:n], b[:n]


def test_latency_with_jitter_and_offset_server_clock_change_nothing(tmp_path: Path) -> None:
    runs = {}
    for name, faults, offset in (
        ("clean", LinkFaults(), 0.0),
        ("latency+500", LinkFaults(latency_ms=50, jitter_ms=20), 500.0),
        ("latency-500", LinkFaults(latency_ms=50, jitter_ms=20), -500.0),
    ):
        with remote_pipeline(tmp_path, offset_ms=offset, name=name) as (fp, cfg, rec, _):
            fp.set(faults)
            summary = run(cfg, 3.0)
            runs[name] = (summary, fp.counters(), chunk_track(rec), target_track(rec))
    base_chunks, base_targets = runs["clean"][2], runs["clean"][3]
    assert len(base_chunks) >= 25
    # the targets of the run itself: the last 0.2 s before the launcher stops are not compared, since what the
    # bridge sends while the services stop (a hold when the policy server's token goes) depends on shutdown timing
    end_ns = base_targets[0][1] + int((3.0 - 0.2) * 1e9)
    for name, (summary, proxy, chunks, all_targets) in runs.items():
        targets = [t for t in all_targets if t[1] <= end_ns]
        assert summary["stale_executed"] == 0 and summary["errors"] == 0, name
        a, b = _common_prefix(chunks, base_chunks)
        counters = {k: summary["services"][k]["counters"] for k in ("exec_bridge", "policy_server")}
        first = [(c[0], c[1]) for c in chunks[:3]], [(c[0], c[1]) for c in base_chunks[:3]]
        assert len(a) >= 25 and a == b, f"{name}: chunks differ from the clean run: first {first}, {counters}"
        a, b = _common_prefix(targets, [t for t in base_targets if t[1] <= end_ns])
        assert len(a) >= 25 and a == b, f"{name}: targets differ from the clean run"
        if name != "clean":
            assert 30.0 <= proxy["delay_ms_p50"] <= 70.0 and proxy["delay_ms_max"] <= 71.0, proxy
            assert summary["services"]["policy_server"]["counters"]["replies"] >= 25


def _check_fault_run(summary: dict, rec: Recording, live: LiveLog, first_hold_wall: list[float]) -> dict:  # type: ignore[type-arg]
    bridge = summary["services"]["exec_bridge"]
    c, m = bridge["counters"], bridge["metrics"]
    assert summary["stale_executed"] == 0 and c.get("stale_executed", 0) == 0
    assert c["policy_lost"] == 1 and c["hold_policy_lost"] == 1, c
    assert m["lost_to_hold_ms_max"] < 100.0, m  # robot time from "server gone" to the hold target
    # what the test's own session saw: the token went, a policy_lost hold followed within 100 ms, it came back
    gone = [t for t, alive in live.events if not alive]
    back = [t for t, alive in live.events if alive and gone and t > gone[0]]
    assert back, live.events
    assert len([g for g in gone if g < back[-1]]) == 1, live.events  # (the launcher's shutdown adds one after)
    assert first_hold_wall and first_hold_wall[0] - gone[0] < 0.1, (first_hold_wall, gone)
    # holding while gone, tracking again afterwards, and no jump anywhere
    with rec.lock:
        reasons = [(t.hold, t.hold_reason) for t in rec.targets]
    i_hold = reasons.index((True, "policy_lost"))
    assert any(not h for h, _ in reasons[i_hold:]), "never resumed after the link came back"
    assert c["resumes"] >= 2  # the start and after the fault
    steps = tcp_steps_m(rec)
    assert len(steps) > 50 and steps.max() < MAX_STEP_M, f"TCP step {steps.max():.3f} m per 0.1 s"
    assert bridge["streams"]["actions"]["rejected"] == 0  # a cut message never arrives as garbage
    return c


def _watch_first_hold(s: zenoh.Session) -> tuple[list[float], object]:
    from common import codec
    from common.schemas import WbcTarget

    first: list[float] = []

    def on(sample: zenoh.Sample) -> None:
        t = codec.decode(sample.payload.to_bytes(), WbcTarget)
        if t.hold and t.hold_reason == "policy_lost" and not first:
            first.append(time.monotonic())

    return first, s.declare_subscriber(KEYS.wbc_target, on)


def test_two_second_partition_holds_then_resumes_without_a_jump(tmp_path: Path) -> None:
    with remote_pipeline(tmp_path, name="partition") as (fp, cfg, rec, s):
        live = LiveLog(s)
        first_hold, _sub = _watch_first_hold(s)
        t = _when_chunks(rec, 15, lambda: fp.partition(2.0))
        summary = run(cfg, 8.0)
        t.join(1)
        proxy = fp.counters()
    c = _check_fault_run(summary, rec, live, first_hold)
    assert proxy["partitions"] == 1 and proxy["connections"] >= 2, proxy  # the server's client reconnected
    assert c["replies"] >= 30


def test_reset_in_the_middle_of_an_action_chunk(tmp_path: Path) -> None:
    with remote_pipeline(tmp_path, name="reset") as (fp, cfg, rec, s):
        live = LiveLog(s)
        first_hold, _sub = _watch_first_hold(s)
        # chunks (~6 KB) go up from the server; nothing else it sends is that large
        t = _when_chunks(rec, 15, lambda: fp.reset(min_read=4000, direction="up"))
        summary = run(cfg, 6.0)
        t.join(1)
        proxy = fp.counters()
    c = _check_fault_run(summary, rec, live, first_hold)
    assert proxy["resets_mid_read"] == 1 and proxy["connections_reset"] == 1 and proxy["connections"] >= 2, proxy
    # the request whose reply was cut is never answered: dropped with the lost server, and the plan restarted
    assert c["requests"] - c["replies"] >= 1
    assert np.isfinite(summary["services"]["wbc"]["metrics"].get("track_ee_err_p50", 0.0))
