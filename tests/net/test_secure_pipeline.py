"""The authorised pipeline over mTLS + ACL: sim, wbc, exec_bridge and policy server in lockstep, each with its own
certificate, through the ACL router. It runs exactly as on plain tcp, and the router denies nothing (so the ACL
grants every right the pipeline needs), while a peer with the policy server's identity that floods robot
commands meanwhile is denied every one."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest
import yaml

from common import codec
from common.keys import Keys
from common.service import query_health
from tests.conftest import free_port
from tests.integration.pipeline import lockstep_config, run_launcher
from tests.messages import examples
from tests.net.secure import make_pki, secure_router, secure_session, tls

pytestmark = pytest.mark.integration
KEYS = Keys("rby1")


def secure_lockstep_config(tmp: Path, port: int, certs: Path) -> Path:
    path = lockstep_config(tmp, port)
    cfg = yaml.safe_load(path.read_text())
    cfg["common"]["zenoh"]["connect"] = [f"tls/127.0.0.1:{port}"]
    cfg["common"]["zenoh"]["tls"] = tls(certs).model_dump()
    cfg["common"]["lockstep_timeout_s"] = 60.0  # a loaded 2-core machine can take long to load the sim
    path.write_text(yaml.safe_dump(cfg))
    return path


def test_authorised_pipeline_over_mtls_and_acl_runs_and_nothing_is_denied(tmp_path: Path) -> None:
    certs = make_pki(tmp_path)
    port = free_port()
    cfg = secure_lockstep_config(tmp_path, port, certs)
    command = codec.encode(next(m for m in examples().values() if type(m).SCHEMA == "RobotCommand"))
    with secure_router(tmp_path, port, certs), secure_session(port, certs, "policy_server") as rogue:
        stop = threading.Event()

        def flood() -> None:
            pub = rogue.declare_publisher(KEYS.robot_command)
            while not stop.wait(0.02):
                pub.put(command)

        t = threading.Thread(target=flood, daemon=True)
        t.start()
        try:
            rc, summary, err = run_launcher(cfg, duration_s=4.0)
        finally:
            stop.set()
            t.join(2)
        with secure_session(port, certs, "monitor") as mon:
            router = query_health(mon, KEYS, "router", 2.0)
    assert rc == 0, f"launcher failed: {summary}\n{err[-3000:]}"
    assert summary["errors"] == 0 and summary["stale_executed"] == 0
    assert summary["services"]["exec_bridge"]["counters"]["replies"] >= 25
    sim = summary["services"]["sim"]
    assert sim["streams"]["command"]["rejected"] == 0
    assert router is not None
    denied = {k: v for k, v in router.counters.items() if k.startswith("denied ")}
    # the rogue's commands, and nothing of the authorised pipeline
    assert set(denied) == {"denied policy_server put ingress robot/command"}, denied
    assert denied["denied policy_server put ingress robot/command"] >= 20
