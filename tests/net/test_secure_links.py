"""mTLS + ACL with real zenoh sessions against the router process (``deploy.router`` with tls and acl).

- a client without a certificate, with one from another CA, or on plain tcp cannot connect (and the router counts
  each rejected handshake);
- a certified peer without the right rule (the policy server's identity, a stranger's) cannot put robot commands or
  read cameras: nothing reaches the sim (its command stream counts nothing), the router counts and logs the denial;
  the same puts from the wbc's identity do reach the sim, so the observation itself can fail.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import pytest
import zenoh

from common import codec
from common.keys import Keys
from common.service import query_health
from tests.conftest import free_port
from tests.integration.procs import proc
from tests.messages import examples
from tests.net.secure import STRANGER, make_pki, secure_router, secure_session, service_sets

pytestmark = pytest.mark.integration
KEYS = Keys("rby1")


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_pki(tmp_path_factory.mktemp("pki"))


def _raw_client(port: int, endpoint: str, **tls: str) -> zenoh.Config:
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([endpoint]))
    c.insert_json5("scouting/multicast/enabled", "false")
    for k, v in tls.items():
        c.insert_json5(f"transport/link/tls/{k}", json.dumps(v))
    return c


def _router_counters(s: zenoh.Session) -> dict[str, int]:
    """The router's audit counters ({} until its health queryable is up)."""
    h = query_health(s, KEYS, "router", 2.0)
    return {} if h is None else h.counters


def _wait(pred, timeout: float = 20.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "condition not met"
        time.sleep(0.05)


def test_clients_without_a_valid_certificate_cannot_connect(tmp_path: Path, pki: Path) -> None:
    port = free_port()
    other = pki.parent / "other"
    ep = f"tls/127.0.0.1:{port}"
    with secure_router(tmp_path, port, pki):
        attempts = {
            "no certificate": _raw_client(port, ep, root_ca_certificate=str(pki / "ca.pem")),
            "certificate of another CA": _raw_client(
                port,
                ep,
                root_ca_certificate=str(pki / "ca.pem"),
                connect_certificate=str(other / "wbc.pem"),
                connect_private_key=str(other / "wbc.key"),
                enable_mtls=True,
            ),
            "plain tcp": _raw_client(port, f"tcp/127.0.0.1:{port}"),
        }
        for what, cfg in attempts.items():
            with pytest.raises(zenoh.ZError):
                s = zenoh.open(cfg)
                s.close()
                pytest.fail(f"{what}: the router accepted the session")
        with secure_session(port, pki, "monitor") as mon:
            _wait(lambda: _router_counters(mon).get("tls_rejected", 0) >= 3, 5)


def test_certified_peer_without_the_right_rule_cannot_command_the_robot_or_read_cameras(
    tmp_path: Path, pki: Path
) -> None:
    port = free_port()
    sim_sets = (
        "cameras.head.width=32",
        "cameras.head.height=32",
        "cameras.head.streams=['rgb']",
        "cameras.wrist_left.enabled=false",
        "cameras.wrist_right.enabled=false",
        "scene=empty",
    )
    args = ["-m", "services.sim"]
    for s in (*service_sets(port, pki), *sim_sets):
        args += ["--set", s]
    garbage = b"\x93\x01\x02" + b"\x07" * 40
    command = codec.encode(next(m for m in examples().values() if type(m).SCHEMA == "RobotCommand"))
    with (
        secure_router(tmp_path, port, pki),
        proc(args) as sim,
        secure_session(port, pki, "monitor") as mon,
        secure_session(port, pki, "recorder") as rec,
        secure_session(port, pki, "policy_server") as pol,
        secure_session(port, pki, STRANGER) as stranger,
    ):
        _wait(lambda: (h := query_health(mon, KEYS, "sim", 1.0)) is not None and "command" in h.streams, 60)
        seen = {"recorder": 0, "policy_server": 0, STRANGER: 0}
        lock = threading.Lock()

        def counter(who: str):  # type: ignore[no-untyped-def]
            def cb(_: zenoh.Sample) -> None:
                with lock:
                    seen[who] += 1

            return cb

        subs = [
            rec.declare_subscriber(KEYS.cameras, counter("recorder")),
            pol.declare_subscriber(KEYS.cameras, counter("policy_server")),
            stranger.declare_subscriber(KEYS.cameras, counter(STRANGER)),
        ]
        _wait(lambda: seen["recorder"] >= 10, 30)
        for who in (pol, stranger):
            pub = who.declare_publisher(KEYS.robot_command)
            if who is pol:
                # subscriber declarations reach every identity, so the publisher sends and the router denies;
                # the stranger (no rule at all) never learns of a subscriber and its client drops the puts
                _wait(lambda p=pub: p.matching_status.matching, 5)
            for _ in range(10):
                pub.put(garbage)
                pub.put(command)
        time.sleep(0.5)  # the sim drains commands every 10 ms step
        h = query_health(mon, KEYS, "sim", 2.0)
        assert h is not None and sim.poll() is None
        assert h.streams["command"].received == 0 and h.streams["command"].rejected == 0, h.streams["command"]
        assert seen["policy_server"] == 0 and seen[STRANGER] == 0, seen
        c = _router_counters(mon)
        assert c, "router health did not answer the monitor"
        assert c.get("denied policy_server put ingress robot/command") == 20, c
        assert c.get("denied policy_server declare_subscriber ingress sensors/camera/**", 0) >= 1, c
        assert c["acl_unknown_subjects"] >= 1, c  # the stranger: denied without a per-message log line
        # control: the same bytes from the wbc's identity reach the sim (so the zeros above can fail)
        wbc = secure_session(port, pki, "wbc")
        try:
            pub = wbc.declare_publisher(KEYS.robot_command)
            for _ in range(5):
                pub.put(garbage)
            _wait(lambda: query_health(mon, KEYS, "sim", 1.0).streams["command"].rejected == 5, 10)  # type: ignore[union-attr]
        finally:
            wbc.close()
        for sub in subs:
            sub.undeclare()
