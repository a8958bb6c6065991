"""`make up`'s launcher: starts router + five services as separate processes, Ctrl-C stops all within 2 s."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil
import pytest
import yaml

from common.config import read_yaml
from common.keys import Keys
from tests.conftest import free_port
from tests.integration.pipeline import SMALL_SPEC
from tests.integration.procs import REPO, env, session, wait_port

pytestmark = pytest.mark.integration
SERVICES = ("sim", "wbc", "exec_bridge", "policy_server")


def _config(tmp: Path, port: int) -> Path:
    cfg = read_yaml(REPO / "deploy" / "sim.yaml")
    cfg["common"]["zenoh"]["connect"] = [f"tcp/127.0.0.1:{port}"]
    cfg["router"]["listen"] = [f"tcp/127.0.0.1:{port}"]
    cfg["sim"]["scene"] = "empty"
    cfg["sim"]["cameras"] = {
        "head": {"width": 128, "height": 128, "streams": ["rgb", "depth"]},
        "wrist_left": {"width": 96, "height": 96},
        "wrist_right": {"width": 96, "height": 96},
    }
    cfg["policy_server"]["backend"] = {"name": "scripted", "options": {"obs_spec": SMALL_SPEC}}
    p = tmp / "up.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def test_ctrl_c_stops_router_and_all_services_within_2s(tmp_path: Path) -> None:
    port = free_port()
    p = subprocess.Popen(
        [sys.executable, "-m", "deploy.launch", "--config", str(_config(tmp_path, port))],
        cwd=REPO,
        env=env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    try:
        keys = Keys("rby1")
        deadline = time.monotonic() + 90
        seen: set[str] = set()
        wait_port(port, 60.0)  # the launcher starts the router first
        with session(port) as s:
            while seen != set(SERVICES):
                assert p.poll() is None, p.stderr.read().decode()[-3000:] if p.stderr else ""
                assert time.monotonic() < deadline, f"only {seen} came up"
                seen = {
                    str(r.ok.key_expr).rsplit("/", 1)[1]
                    for r in s.liveliness().get(keys.live_any, timeout=1.0)
                    if r.ok is not None
                }
                time.sleep(0.2)
        children = psutil.Process(p.pid).children(recursive=True)
        assert len(children) >= 5  # router + four services (the policy server's worker is a thread)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        p.wait(10)
        dt = time.monotonic() - t0
        assert dt < 2.0, f"stopping took {dt:.2f} s"
        assert not [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    finally:
        if p.poll() is None:
            p.kill()
        p.wait(5)
