"""`make up`'s launcher: starts router + four services as separate processes; Ctrl-C stops all, each by itself,
within 2 s; stragglers are killed at the grace deadline, all at once."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest
import yaml

from common.config import read_yaml
from common.keys import Keys
from common.service import query_health
from deploy.launch import Launcher
from tests.conftest import free_port
from tests.integration.pipeline import SMALL_SPEC
from tests.integration.procs import REPO, env, session, wait_port

SERVICES = ("sim", "wbc", "exec_bridge", "policy_server")


def _config(tmp: Path, port: int) -> Path:
    cfg = read_yaml(REPO / "deploy" / "sim.yaml")
    cfg["common"]["zenoh"]["connect"] = [f"tcp/127.0.0.1:{port}"]
    cfg["router"]["listen"] = [f"tcp/127.0.0.1:{port}"]
    cfg["sim"]["scene"] = "empty"
    cfg["sim"]["cameras"] = {
        "head": {"width": 128, "height": 128, "streams": ["rgb", "pointmap"]},
        "wrist_left": {"width": 96, "height": 96},
        "wrist_right": {"width": 96, "height": 96},
    }
    cfg["policy_server"]["backend"] = {"name": "scripted", "options": {"obs_spec": SMALL_SPEC}}
    p = tmp / "up.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


def _stop_report(stderr: bytes) -> dict[str, int | None]:
    for line in reversed(stderr.decode(errors="replace").splitlines()):
        if line.startswith('{"launcher": "stopped"'):
            return json.loads(line)["exit_codes"]
    raise AssertionError("the launcher printed no stop report")


@pytest.mark.integration
def test_ctrl_c_stops_router_and_all_services_within_2s(tmp_path: Path) -> None:
    """A running pipeline (every service reports ready, not merely its liveliness token) stops on Ctrl-C: each
    service and then the router exit by themselves (exit code 0: none had to be killed at the 1.5 s grace
    deadline), within 2 s in all, leaving no process behind.

    Measured under load 15-17 on the shared 2-core VM: 0.42 and 0.90 s (before: 2.45 and 3.34 s: services that
    had stopped 15 ms after the signal spent 1-3 s in interpreter finalisation and were killed one after the
    other; the router was signalled at once). Stopping during start-up, while a service still builds its model
    and cannot react yet, is the launcher's SIGKILL path: ``test_shutdown_kills_every_straggler_at_once``."""
    port = free_port()
    p = subprocess.Popen(
        [sys.executable, "-m", "deploy.launch", "--config", str(_config(tmp_path, port))],
        cwd=REPO,
        env=env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    err = bytearray()
    reader = threading.Thread(target=lambda: err.extend(p.stderr.read() if p.stderr else b""), daemon=True)
    reader.start()
    try:
        keys = Keys("rby1")
        deadline = time.monotonic() + 180
        states: dict[str, str | None] = {}
        wait_port(port, 60.0)  # the launcher starts the router first
        with session(port) as s:
            while not all(states.get(n) in ("ready", "holding") for n in SERVICES):
                assert p.poll() is None, bytes(err).decode(errors="replace")[-3000:]
                assert time.monotonic() < deadline, f"not ready: {states}"
                for n in SERVICES:
                    h = query_health(s, keys, n, 1.0)
                    states[n] = h.state if h is not None else None
                time.sleep(0.2)
        children = psutil.Process(p.pid).children(recursive=True)
        assert len(children) >= 5  # router + four services (the policy server's worker is a thread)
        t0 = time.monotonic()
        p.send_signal(signal.SIGINT)
        rc = p.wait(30)
        dt = time.monotonic() - t0
        reader.join(10)
        codes = _stop_report(bytes(err))
        assert codes == dict.fromkeys(("router", *SERVICES), 0), codes  # every one stopped by itself
        assert rc == 0
        assert dt < 2.0, f"stopping took {dt:.2f} s"
        assert not [c for c in children if c.is_running() and c.status() != psutil.STATUS_ZOMBIE]
    finally:
        if p.poll() is None:
            p.kill()
        p.wait(5)


class _FakeProc:
    """A child of the launcher: exits on SIGTERM unless it ignores it (a service still building its model)."""

    def __init__(self, name: str, log: list[tuple[str, str]], ignores_term: bool = False) -> None:
        self.name, self.log, self.ignores_term = name, log, ignores_term
        self.returncode: int | None = None

    def poll(self) -> int | None:
        return self.returncode

    def send_signal(self, sig: int) -> None:
        self.log.append(("signal", f"{self.name} {signal.Signals(sig).name}"))
        if sig == signal.SIGKILL:
            self.returncode = -9
        elif not self.ignores_term:
            self.returncode = 0

    def wait(self, timeout: float | None = None) -> int:
        if self.returncode is None:
            raise subprocess.TimeoutExpired(self.name, timeout or 0.0)
        self.log.append(("reaped", self.name))
        return self.returncode


def _launcher(stuck: tuple[str, ...]) -> tuple[Launcher, list[tuple[str, str]]]:
    log: list[tuple[str, str]] = []
    la = Launcher("unused.yaml", list(SERVICES), [], {})
    for n in ("router", *SERVICES):
        la.procs[n] = _FakeProc(n, log, ignores_term=n in stuck)  # type: ignore[assignment]
    return la, log


def test_shutdown_stops_services_before_the_router() -> None:
    la, log = _launcher(stuck=())
    codes = la.shutdown()
    assert codes == dict.fromkeys(("router", *SERVICES), 0)
    router_term = log.index(("signal", "router SIGTERM"))
    for n in SERVICES:
        assert log.index(("reaped", n)) < router_term, log  # the router goes once the services are gone
    assert not [e for e in log if "SIGKILL" in e[1]]


def test_shutdown_kills_every_straggler_at_once() -> None:
    """Two services ignore SIGTERM: at the grace deadline both (and the router waiting for them) get SIGKILL
    before any of them is reaped, so their teardowns overlap instead of adding up."""
    la, log = _launcher(stuck=("wbc", "sim"))
    codes = la.shutdown()
    assert codes["wbc"] == codes["sim"] == -9 and codes["exec_bridge"] == codes["policy_server"] == 0
    kills = [i for i, e in enumerate(log) if e[1].endswith("SIGKILL")]
    reaps = [log.index(("reaped", n)) for n in ("wbc", "sim")]
    assert len(kills) == 2 and max(kills) < min(reaps), log
    assert log.index(("signal", "router SIGTERM")) < min(kills)  # the router still got its SIGTERM first
