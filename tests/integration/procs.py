"""Helpers to run services as real processes (``python -m ...``) against a router process."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import zenoh

from common import codec
from common.config import ZenohConfig
from common.keys import Keys
from common.service import zenoh_config
from tests.exec_bridge.synth import frame_at, state_at

REPO = Path(__file__).resolve().parents[2]


def wait_port(port: int, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.2):
            return
        time.sleep(0.05)
    raise TimeoutError(f"nothing listens on {port}")


def env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + os.pathsep + e.get("PYTHONPATH", "")
    e.setdefault("MUJOCO_GL", "egl")
    return e


@contextlib.contextmanager
def proc(args: list[str]) -> Iterator[subprocess.Popen[bytes]]:
    p = subprocess.Popen([sys.executable, *args], cwd=REPO, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        yield p
    finally:
        if p.poll() is None:
            p.kill()
        p.wait(5)
        if p.stdout:
            p.stdout.close()
        if p.stderr:
            p.stderr.close()


@contextlib.contextmanager
def router_proc(port: int) -> Iterator[subprocess.Popen[bytes]]:
    with proc(["-m", "deploy.router", "--set", f"listen=tcp/127.0.0.1:{port}"]) as p:
        wait_port(port)
        yield p


def service_args(module: str, port: int, *sets: str) -> list[str]:
    args = ["-m", module, "--set", f"zenoh.connect=['tcp/127.0.0.1:{port}']"]
    for s in sets:
        args += ["--set", s]
    return args


def session(port: int) -> zenoh.Session:
    return zenoh.open(zenoh_config(ZenohConfig(mode="client", connect=[f"tcp/127.0.0.1:{port}"])))


def terminate(p: subprocess.Popen[bytes], sig: int = signal.SIGTERM) -> float:
    """Send ``sig`` and return how long the process took to exit."""
    t0 = time.monotonic()
    p.send_signal(sig)
    p.wait(10)
    return time.monotonic() - t0


class FakeRobot:
    """Publishes RobotState at 100 Hz and head RGB at 20 Hz on the robot clock (host monotonic) — a stand-in for
    the sim/driver with analytically known values (tests.exec_bridge.synth), standing still at its t=0 poses.
    With ``follow_targets`` its TCPs sit at the latest WbcTarget's poses (a perfectly tracking fake robot), so a
    hold really holds it."""

    def __init__(
        self,
        s: zenoh.Session,
        keys: Keys,
        cams: tuple[str, ...] = ("head",),
        latency_ns: int = 0,
        follow_targets: bool = False,
    ) -> None:
        self.s = s
        self.follow: tuple[np.ndarray, np.ndarray] | None = None
        if follow_targets:
            from common.schemas import WbcTarget

            def on_target(sample: zenoh.Sample) -> None:
                t = codec.decode(sample.payload.to_bytes(), WbcTarget)
                self.follow = (np.array(t.ee_left), np.array(t.ee_right))

            self._tsub = s.declare_subscriber(keys.wbc_target, on_target)
        self.keys = keys
        self.cams = cams
        self.latency_ns = latency_ns
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.targets: list[object] = []

    def __enter__(self) -> FakeRobot:
        self.thread.start()
        return self

    def __exit__(self, *a: object) -> None:
        self.stop.set()
        self.thread.join(2)

    def _run(self) -> None:
        pub_state = self.s.declare_publisher(self.keys.robot_state)
        pubs = {c: self.s.declare_publisher(self.keys.camera(c, "rgb")) for c in self.cams}
        k = 0
        t_start = time.monotonic_ns()
        s0 = state_at(0, 0)
        rest = {"base_pose": s0.base_pose, "ee_left": s0.ee_left, "ee_right": s0.ee_right}
        while not self.stop.is_set():
            now = time.monotonic_ns()
            # standing still (hands at their start poses, base at the origin) unless it follows the targets: a
            # physically possible robot, so the bridge's reach check (TCP targets near the base) holds
            upd: dict[str, object] = {"capture_ns": now, **rest}
            if self.follow is not None:
                upd |= {"ee_left": self.follow[0], "ee_right": self.follow[1]}
            pub_state.put(codec.encode(state_at(now - t_start, k).model_copy(update=upd)))
            if k % 5 == 0:
                for c, p in pubs.items():
                    f = frame_at(c, "rgb", now - self.latency_ns, self.latency_ns, k // 5)
                    p.put(codec.encode(f))
            k += 1
            time.sleep(max(0.0, (t_start + k * 10_000_000 - time.monotonic_ns()) / 1e9))
        pub_state.undeclare()


def last_json_line(text: str) -> dict[str, object]:
    lines = [ln for ln in text.strip().splitlines() if ln.startswith("{")]
    return json.loads(lines[-1])


__all__ = ["FakeRobot", "np"]
