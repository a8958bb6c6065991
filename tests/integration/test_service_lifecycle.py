"""Service lifecycle across real processes: the policy server and the bridge exchange messages over zenoh
through a router process; killing the server removes its liveliness token (seen by the bridge and by us);
SIGTERM exits within 1 s; health queries answer with counters."""

from __future__ import annotations

import signal
import threading
import time

import pytest
import zenoh

from common.keys import Keys
from common.service import query_health
from tests.conftest import free_port
from tests.integration.procs import FakeRobot, proc, router_proc, service_args, session, terminate

pytestmark = pytest.mark.integration

POLICY_SETS = ('backend.options.obs_spec={"rgb/head": [16, 16, 3]}',)
BRIDGE_SETS = ("inputs=['rgb/head']", "cameras={head: {timestamp: receive, latency_ms: 0}}")


def _wait(pred, timeout: float = 20.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise TimeoutError("condition not met")
        time.sleep(0.05)


def test_two_services_exchange_liveliness_health_and_sigterm() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router_proc(port), session(port) as s:
        live: dict[str, bool] = {}
        lock = threading.Lock()

        def on_live(sample: zenoh.Sample) -> None:
            with lock:
                live[str(sample.key_expr).rsplit("/", 1)[1]] = sample.kind == zenoh.SampleKind.PUT

        sub = s.liveliness().declare_subscriber(keys.live_any, on_live, history=True)
        with (
            proc(service_args("services.policy_server", port, *POLICY_SETS)) as policy,
            proc(service_args("services.exec_bridge", port, *BRIDGE_SETS)) as bridge,
            FakeRobot(s, keys),
        ):
            _wait(lambda: live.get("policy_server") and live.get("exec_bridge"))
            # the bridge sends observation windows, the server answers with chunks: counters prove it
            _wait(
                lambda: (
                    (query_health(s, keys, "exec_bridge") or object()).__dict__.get("counters", {}).get("replies", 0)
                    >= 3
                )
            )
            hp = query_health(s, keys, "policy_server")
            assert hp is not None and hp.state == "ready" and hp.counters["replies"] >= 3
            assert hp.streams["obs"].received >= 3 and hp.streams["obs"].rejected == 0
            hb = query_health(s, keys, "exec_bridge")
            assert hb is not None and hb.counters["targets"] > 0
            assert hb.counters.get("stale_executed", 0) == 0
            # kill the server hard: its token disappears, the bridge notices and holds
            policy.send_signal(signal.SIGKILL)
            policy.wait(5)
            _wait(lambda: live.get("policy_server") is False, 5.0)
            _wait(lambda: query_health(s, keys, "exec_bridge").counters.get("policy_lost", 0) == 1, 5.0)  # type: ignore[union-attr]
            hb = query_health(s, keys, "exec_bridge")
            assert hb is not None and hb.counters.get("hold_policy_lost", 0) == 1
            # SIGTERM: clean exit within 1 s, token removed
            dt = terminate(bridge, signal.SIGTERM)
            assert bridge.returncode == 0, bridge.stderr.read().decode()[-2000:] if bridge.stderr else ""
            assert dt < 1.0
            _wait(lambda: live.get("exec_bridge") is False, 5.0)
        sub.undeclare()
