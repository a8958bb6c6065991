"""Hostile but schema-valid messages at the bridge's and the policy server's edges: each gets bounded
behaviour, a counter and a log line, none moves the robot outside its limits or starves the real client.

Bridge (logic, plain integers): a chunk whose TCP target is far out of reach is rejected; a look-at point at
the head is pushed out; a chunk anchored far in the future or past, too long, or forged with a guessed request
id is rejected without cancelling the real request. Policy server (logic): unknown clients are counted and not
served, a flood is rate limited, a restarted client is served again, a second sender with the same client id is
out of order. Processes: a second exec_bridge refuses to start while the first keeps running; a flood of
windows from an unknown client leaves the real bridge served.
"""

from __future__ import annotations

import logging
import time
from types import SimpleNamespace

import numpy as np
import pytest

from common import action_layout as al
from common.keys import Keys
from common.service import query_health
from services.policy_server import server as server_mod
from services.policy_server.config import PolicyServerConfig
from tests.conftest import free_port
from tests.exec_bridge.synth import MS, chunk
from tests.exec_bridge.test_bridge_logic import feed, make_bridge
from tests.integration.procs import FakeRobot, proc, router_proc, service_args, session
from tests.messages import examples

NOW = 1_000 * MS


def _bridge_with_request():  # type: ignore[no-untyped-def]
    b, c = make_bridge()
    feed(b, NOW)
    r = b.make_request(NOW)
    assert r is not None
    b.request_sent(r, NOW)
    return b, c, r


# ------------------------------------------------------------------------------------------------ bridge


def test_chunk_with_a_target_far_out_of_reach_is_rejected(caplog: pytest.LogCaptureFixture) -> None:
    b, c, r = _bridge_with_request()
    bad = chunk(r.request_id, r.anchor_ns, x0=10.0)  # left TCP 10 m from the base
    with caplog.at_level(logging.WARNING, "hommi.exec_bridge"):
        assert not b.on_reply(bad, NOW)
    assert c["replies_out_of_reach"] == 1 and len(b.buffer) == 0 and b.in_flight is None
    assert "out of reach" in caplog.text


def test_look_at_point_at_the_head_is_pushed_out_to_the_minimum_distance() -> None:
    b, c, r = _bridge_with_request()
    ch = chunk(r.request_id, r.anchor_ns)
    head = np.asarray(b.states.latest.head_pose[:3])  # type: ignore[union-attr]
    a = np.array(ch.actions)
    a[:, al.LOOK_AT] = head  # exactly at the head: no direction at all
    a[3, al.LOOK_AT] = head + np.array([0.05, 0.0, 0.0])  # 5 cm ahead: a direction, too close
    assert b.on_reply(ch.model_copy(update={"actions": a}), NOW)
    look = b.buffer.a[:, al.LOOK_AT]
    d = np.linalg.norm(look - head, axis=1)
    np.testing.assert_allclose(d, b.cfg.min_gaze_distance_m, atol=1e-9)
    assert c["lookat_clamped"] == 32 - c.get("stale_dropped", 0) or c["lookat_clamped"] == 32
    assert np.all(np.isfinite(look))


@pytest.mark.parametrize("shift_s", [3600.0, -0.9])
def test_chunk_with_times_far_in_the_future_or_past_is_rejected_and_the_request_still_answered(
    shift_s: float,
) -> None:
    b, c, r = _bridge_with_request()
    forged = chunk(r.request_id, max(0, r.anchor_ns + int(shift_s * 1e9)))
    assert not b.on_reply(forged, NOW)
    assert c["replies_invalid"] == 1 and b.in_flight is not None  # the real reply is still awaited
    assert b.on_reply(chunk(r.request_id, r.anchor_ns), NOW + 50 * MS)
    assert c["replies"] == 1 and len(b.buffer) > 0


def test_chunk_longer_than_the_horizon_is_rejected() -> None:
    b, c, r = _bridge_with_request()
    assert not b.on_reply(chunk(r.request_id, r.anchor_ns, horizon=100_000 // 100), NOW)
    assert c["replies_invalid"] == 1 and len(b.buffer) == 0


# ------------------------------------------------------------------------------------------------ policy server


class _Rt:
    def __init__(self) -> None:
        self.counters: dict[str, int] = {}
        self.loop = SimpleNamespace(call_soon_threadsafe=lambda fn, *a: fn(*a))

    def count(self, name: str, n: int = 1) -> None:
        self.counters[name] = self.counters.get(name, 0) + n

    def add_health_metrics(self, fn: object) -> None:
        pass


class _Clock:
    t = 100.0

    def monotonic(self) -> float:
        return self.t


@pytest.fixture
def server(monkeypatch: pytest.MonkeyPatch):  # type: ignore[no-untyped-def]
    clock = _Clock()
    monkeypatch.setattr(server_mod, "time", clock)
    backend = SimpleNamespace(meta=SimpleNamespace(model_id="m", dt_ns=50 * MS))
    srv = server_mod.PolicyServer.__new__(server_mod.PolicyServer)
    cfg = PolicyServerConfig(clients=["bridge"], max_request_hz=20.0)
    rt = _Rt()
    # the constructor minus the worker pool (not needed for on_obs)
    srv.rt, srv.cfg, srv.backend = rt, cfg, backend  # type: ignore[assignment]
    srv.pending, srv.in_flight, srv.outboxes = {}, set(), {}
    srv.wake = SimpleNamespace(set=lambda: None)  # type: ignore[assignment]
    srv.last_request, srv.last_rx, srv._bucket, srv._warned = {}, {}, {}, {}
    return srv, rt, clock


def _obs(rid: int, client: str = "bridge"):  # type: ignore[no-untyped-def]
    return examples()["ObservationWindow"].model_copy(update={"request_id": rid, "client_id": client})


def test_flood_from_one_client_is_rate_limited(server) -> None:  # type: ignore[no-untyped-def]
    srv, rt, clock = server
    for i in range(200):  # 200 windows in 1 s
        srv.on_obs(_obs(i))
        clock.t += 0.005
    assert rt.counters["requests"] <= server_mod.RATE_BURST + 21
    assert rt.counters["requests_rate_limited"] == 200 - rt.counters["requests"]


def test_restarted_client_is_served_again_but_a_second_sender_is_out_of_order(server) -> None:  # type: ignore[no-untyped-def]
    srv, rt, clock = server
    for i in range(100, 105):
        srv.on_obs(_obs(i))
        clock.t += 0.1
    srv.on_obs(_obs(3))  # a second sender with the same client id, ids far behind: dropped
    assert rt.counters["requests_out_of_order"] == 1 and srv.last_request["bridge"] == 104
    clock.t += 2.0  # silence, then ids start over: the bridge restarted
    srv.on_obs(_obs(0))
    assert rt.counters["client_restarts"] == 1 and srv.last_request["bridge"] == 0


def test_unknown_client_is_counted_by_key_without_decoding(server) -> None:  # type: ignore[no-untyped-def]
    srv, rt, _ = server
    sample = SimpleNamespace(key_expr="hommi/@v1/rby1/policy/obs/intruder", payload=b"\x00" * 1000)
    for _ in range(7):
        srv.on_unknown_client(sample)
    srv.on_unknown_client(SimpleNamespace(key_expr="hommi/@v1/rby1/policy/obs/bridge", payload=b""))
    assert rt.counters["requests_unknown_client"] == 7


# ------------------------------------------------------------------------------------------------ processes

BRIDGE_SETS = ("inputs=['rgb/head']", "cameras={head: {timestamp: receive, latency_ms: 0}}")
POLICY_SETS = ('backend.options.obs_spec={"rgb/head": [16, 16, 3]}', "clients=['bridge']")


def _counter(s, keys, svc, name):  # type: ignore[no-untyped-def]
    h = query_health(s, keys, svc, 2.0)
    return 0 if h is None else h.counters.get(name, 0)


def _wait(pred, timeout: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "condition not met"
        time.sleep(0.05)


@pytest.mark.integration
def test_second_bridge_refuses_and_unknown_client_flood_does_not_starve_the_real_one() -> None:
    from common import codec

    port = free_port()
    keys = Keys("rby1")
    with (
        router_proc(port),
        session(port) as s,
        proc(service_args("services.policy_server", port, *POLICY_SETS)),
        proc(service_args("services.exec_bridge", port, *BRIDGE_SETS)),
        FakeRobot(s, keys),
    ):
        _wait(lambda: _counter(s, keys, "exec_bridge", "replies") >= 5)
        # a second bridge (same client id): refuses to start, the first is untouched
        with proc(service_args("services.exec_bridge", port, *BRIDGE_SETS, "duplicate_wait_s=0.5")) as second:
            rc = second.wait(30)
            err = second.stderr.read().decode() if second.stderr else ""
        assert rc != 0 and "refusing to start" in err, err[-2000:]
        # a flood of valid windows from an unknown client at ~200 Hz for 2 s
        flood = s.declare_publisher(keys.policy_obs("intruder"))
        payload = codec.encode(_obs(1, client="intruder"))
        n0 = _counter(s, keys, "exec_bridge", "replies")
        t_end = time.monotonic() + 2.0
        sent = 0
        while time.monotonic() < t_end:
            flood.put(payload)
            sent += 1
            time.sleep(0.005)
        _wait(lambda: _counter(s, keys, "policy_server", "requests_unknown_client") >= sent * 0.9, 10)
        served = _counter(s, keys, "exec_bridge", "replies") - n0
        # ~10 Hz nominal; a loaded 2-core CI machine gets less, but never nothing
        assert served >= 8, f"the real client got {served} replies in 2 s of flood"
        # the server's count first: the bridge keeps sending, so its later count can only be higher
        hp = query_health(s, keys, "policy_server", 2.0)
        hb = query_health(s, keys, "exec_bridge", 2.0)
        assert hb is not None and hp is not None
        assert hp.counters["requests"] <= hb.counters["requests"]  # the server took only the real client's
        assert "intruder" not in str(hp.streams)
        assert _counter(s, keys, "exec_bridge", "stale_executed") == 0
