"""Soak: the one-host pipeline in real time for a long while, with periodic faults, then one JSON summary.

    python -m deploy.soak --config deploy/sim.yaml --duration 600          # make soak DURATION=600
    python -m deploy.soak --duration 60 --small --fault-every 8             # the short version in the tests

The router and every service run as processes (``deploy.launch.Launcher``); the policy server reaches the router
through a ``netfault`` proxy (as from a GPU box: no shared memory, every byte on the link). Every
``--fault-every`` seconds the next fault of the cycle is injected:

- ``kill_server``: SIGKILL the policy server, restart it ``--restart-after`` s later;
- ``partition``: 2 s link partition (the router drops the server after its 1 s lease);
- ``reset``: a TCP reset in the middle of an action chunk;
- ``latency``: 50 +- 20 ms each way for one period;
- ``stall``: 0.5 s stall (shorter than the lease: late replies, no loss);
- ``malformed``: garbage on the bridge's, the WBC's, the sim's and the policy server's input keys, and a flood of
  valid observation windows from an unknown client.

After each fault the bridge must resume tracking (``recoveries``; ``unrecovered`` otherwise). The summary (last
stdout line) has the faults injected, holds (by reason), recoveries, stale actions executed, crashes (a service
that exited without being killed by the soak; it is restarted and counted), malformed messages rejected, RSS of
every process at the start (after warm-up) and at the end with its growth, and the proxy's counters. Exit code 1
if a stale action was executed, a service crashed, a fault was not recovered from, or a service errored.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
import psutil
import yaml
import zenoh

from common import codec
from common.config import ZenohConfig, read_yaml
from common.keys import Keys
from common.schemas import ObservationWindow
from common.service import query_health, zenoh_config
from deploy.launch import SERVICES, Launcher, _wait_port
from netfault import FaultProxy, LinkFaults

CYCLE = ("kill_server", "partition", "malformed", "reset", "latency", "stall")
LOSS_FAULTS = ("kill_server", "partition", "reset")
SMALL_CAMERAS = {
    "head": {"width": 128, "height": 128, "streams": ["rgb", "pointmap"]},
    "wrist_left": {"width": 96, "height": 96},
    "wrist_right": {"width": 96, "height": 96},
}
SMALL_SPEC = {
    "rgb/head": [128, 128, 3],
    "rgb/wrist_left": [96, 96, 3],
    "rgb/wrist_right": [96, 96, 3],
    "pointmap/head": [32, 32, 3],
}


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _window(client: str, request_id: int = 0) -> ObservationWindow:
    """A small, valid observation window (hostile only in who sends it)."""
    pose = np.array([[0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0]])
    return ObservationWindow(
        client_id=client,
        request_id=request_id,
        anchor_ns=1_000_000_000,
        deadline_ns=2_000_000_000,
        dt_ns=50_000_000,
        timestamps_ns=np.array([1_000_000_000], dtype=np.int64),
        rgb={"head": np.zeros((1, 8, 8, 3), np.uint8)},
        ee_left=pose,
        ee_right=pose,
        gripper_widths=np.zeros((1, 2)),
        base_pose=pose,
        head_pose=pose,
    )


def soak_config(src: str, out_dir: Path, router_port: int, proxy_port: int, small: bool, scene: str) -> Path:
    cfg = read_yaml(src)
    if cfg.get("common", {}).get("clock", "wall") != "wall":
        raise SystemExit("error: the soak runs in real time: use a wall-clock config (deploy/sim.yaml)")
    cfg.setdefault("router", {})["listen"] = [f"tcp/127.0.0.1:{router_port}"]
    z = cfg["common"].setdefault("zenoh", {})
    z["connect"] = [f"tcp/127.0.0.1:{router_port}"]
    z["lease_ms"] = 1000
    ps = cfg.setdefault("policy_server", {})
    ps["zenoh"] = {"connect": [f"tcp/127.0.0.1:{proxy_port}"], "shared_memory": False, "lease_ms": 1000}
    ps["clients"] = [cfg.get("exec_bridge", {}).get("client_id", "bridge")]
    # An open floor: the scripted motion drifts forward, and minutes of it would walk the robot into the furniture
    # of a task scene (its base blocked, the plan out of reach, every chunk rejected: measured in the laundry
    # scene after ~40 s). The scripted backend's drift is switched off for the same reason.
    cfg.setdefault("sim", {})["scene"] = scene
    if small:
        cfg["sim"]["cameras"] = SMALL_CAMERAS
        ps["backend"] = {"name": "scripted", "options": {"obs_spec": SMALL_SPEC}}
    backend = ps.setdefault("backend", {"name": "scripted"})
    if backend.get("name", "scripted") == "scripted":
        backend.setdefault("options", {})["base_speed_mps"] = 0.0
    p = out_dir / "soak.yaml"
    p.write_text(yaml.safe_dump(cfg))
    return p


class Soak:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.tmp = Path(tempfile.mkdtemp(prefix="hommi-soak-"))
        self.router_port = _free_port()
        self.proxy = FaultProxy(("127.0.0.1", self.router_port), seed=args.seed)
        self.faults: dict[str, int] = dict.fromkeys(CYCLE, 0)
        self.crashes: dict[str, int] = {}
        self.recoveries = 0
        self.unrecovered: list[str] = []
        self.malformed_sent = 0
        self.killed: set[str] = set()
        self.rss_start: dict[str, float] = {}
        self.keys = Keys("rby1")
        self.log_lock = threading.Lock()

    def event(self, what: str, **kw: Any) -> None:
        with self.log_lock:
            print(json.dumps({"t": round(time.time(), 3), "soak": what, **kw}), file=sys.stderr, flush=True)

    # ------------------------------------------------------------------------------------------ processes
    def rss_mb(self, launcher: Launcher) -> dict[str, float]:
        out = {}
        for name, p in launcher.procs.items():
            try:
                out[name] = round(psutil.Process(p.pid).memory_info().rss / 2**20, 1)
            except psutil.Error:
                continue
        out["soak+proxy"] = round(psutil.Process().memory_info().rss / 2**20, 1)
        return out

    def check_crashes(self, launcher: Launcher) -> None:
        for name, p in list(launcher.procs.items()):
            rc = p.poll()
            if rc is None or name in self.killed:
                continue
            self.crashes[name] = self.crashes.get(name, 0) + 1
            self.event("crash", service=name, rc=rc)
            if name != "router":
                launcher.spawn(name, f"services.{name}")

    # ------------------------------------------------------------------------------------------ faults
    def inject(self, kind: str, launcher: Launcher, s: zenoh.Session) -> None:
        self.faults[kind] += 1
        self.event("fault", kind=kind, n=self.faults[kind])
        fp = self.proxy
        if kind == "kill_server":
            p = launcher.procs["policy_server"]
            self.killed.add("policy_server")
            p.send_signal(signal.SIGKILL)
            p.wait(10)

            def restart() -> None:
                time.sleep(self.args.restart_after)
                launcher.spawn("policy_server", "services.policy_server")
                self.killed.discard("policy_server")
                self.event("restarted", service="policy_server")

            threading.Thread(target=restart, daemon=True).start()
        elif kind == "partition":
            fp.partition(2.0)
        elif kind == "reset":
            fp.reset(min_read=4000, direction="up")
        elif kind == "latency":
            fp.set(LinkFaults(latency_ms=50, jitter_ms=20))
        elif kind == "stall":
            fp.stall(0.5)
        elif kind == "malformed":
            self.malformed(s)

    def malformed(self, s: zenoh.Session) -> None:
        """Garbage on every service's input keys, and 2 s of valid windows from an unknown client at 100 Hz."""
        k = self.keys
        garbage = [b"", b"\x93\x01\x02", b"\xff" * 64, codec.encode(_window("bridge"))[:50]]
        for key in (
            k.policy_actions("bridge"),
            k.wbc_target,
            k.robot_command,
            k.policy_obs("bridge"),
            k.camera("head", "rgb"),
            k.robot_state,
        ):
            pub = s.declare_publisher(key)
            for g in garbage * 5:
                pub.put(g)
                self.malformed_sent += 1
            pub.undeclare()

        def flood() -> None:
            pub = s.declare_publisher(k.policy_obs("intruder"))
            for i in range(200):
                pub.put(codec.encode(_window("intruder", i)))
                time.sleep(0.01)
            pub.undeclare()

        threading.Thread(target=flood, daemon=True).start()

    def clear_standing(self) -> None:
        if self.proxy.faults != LinkFaults():
            self.proxy.set(LinkFaults())

    # ------------------------------------------------------------------------------------------ run
    def run(self) -> int:
        args = self.args
        self.proxy.start()
        cfg = soak_config(args.config, self.tmp, self.router_port, self.proxy.port, args.small, args.scene)
        env = dict(os.environ)
        env.setdefault("MUJOCO_GL", "egl")
        env.setdefault("PYTHONUNBUFFERED", "1")
        launcher = Launcher(str(cfg), list(SERVICES), [], env)
        summary: dict[str, Any] = {}
        rc = 0
        session = None
        try:
            launcher.start(router=True)
            _wait_port("127.0.0.1", self.router_port, 10)
            session = zenoh.open(
                zenoh_config(ZenohConfig(mode="client", connect=[f"tcp/127.0.0.1:{self.router_port}"]))
            )
            t_ready = self.wait_ready(session, launcher)
            time.sleep(min(5.0, args.duration / 10))  # warm-up before the RSS baseline
            self.rss_start = self.rss_mb(launcher)
            before = self.bridge_counters(session)
            t0 = time.monotonic()
            k = 0
            pending: tuple[str, int] | None = None  # a loss fault waiting for the bridge to resume
            while time.monotonic() - t0 < args.duration:
                next_fault = t0 + (k + 1) * args.fault_every
                while time.monotonic() < min(next_fault, t0 + args.duration):
                    self.check_crashes(launcher)
                    time.sleep(0.1)
                if pending is not None:
                    self.score_recovery(session, *pending)
                    pending = None
                if time.monotonic() - t0 >= args.duration - args.fault_every / 2:
                    break  # leave the last period to recover
                self.clear_standing()
                kind = CYCLE[k % len(CYCLE)]
                resumes = self.bridge_counters(session).get("resumes", 0)
                self.inject(kind, launcher, session)
                pending = (kind, resumes)
                k += 1
            self.clear_standing()
            if pending is not None:
                time.sleep(max(0.0, args.fault_every - (time.monotonic() - t0 - (k - 1) * args.fault_every)))
                self.score_recovery(session, *pending)
            summary = self.summary(session, launcher, before, time.monotonic() - t0, t_ready)
            if (
                summary["stale_executed"]
                or summary["crashes_total"]
                or summary["unrecovered"]
                or summary["service_errors"]
            ):
                rc = 1
        finally:
            codes = launcher.shutdown()
            if session is not None:
                session.close()
            self.proxy.stop()
        summary["exit_codes"] = codes
        print(json.dumps(summary), flush=True)
        return rc

    def wait_ready(self, s: zenoh.Session, launcher: Launcher) -> float:
        t0 = time.monotonic()
        while self.bridge_counters(s).get("replies", 0) < 5:
            self.check_crashes(launcher)
            if time.monotonic() - t0 > self.args.startup_timeout:
                raise SystemExit(f"error: the pipeline did not start within {self.args.startup_timeout} s")
            time.sleep(0.5)
        return time.monotonic() - t0

    def bridge_counters(self, s: zenoh.Session) -> dict[str, int]:
        h = query_health(s, self.keys, "exec_bridge", 2.0)
        return {} if h is None else dict(h.counters)

    def score_recovery(self, s: zenoh.Session, kind: str, resumes_before: int) -> None:
        """The bridge tracks again after the fault: it resumed (loss faults) and is not holding now."""
        deadline = time.monotonic() + self.args.fault_every
        while time.monotonic() < deadline:
            h = query_health(s, self.keys, "exec_bridge", 2.0)
            if h is not None:
                resumed = h.counters.get("resumes", 0) > resumes_before or kind not in LOSS_FAULTS
                if resumed and h.metrics.get("holding", 1.0) == 0.0:
                    self.recoveries += 1
                    self.event("recovered", kind=kind)
                    return
            time.sleep(0.2)
        self.unrecovered.append(kind)
        self.event("not recovered", kind=kind)

    def summary(
        self, s: zenoh.Session, launcher: Launcher, before: dict[str, int], run_s: float, ready_s: float
    ) -> dict[str, Any]:
        health = {name: query_health(s, self.keys, name, 3.0) for name in SERVICES}
        bridge = health["exec_bridge"]
        bc = dict(bridge.counters) if bridge is not None else {}
        holds = {
            k[len("hold_") :]: v - before.get(k, 0)
            for k, v in bc.items()
            if k.startswith("hold_") and k != "hold_ticks"
        }
        rejected = {name: sum(st.rejected for st in h.streams.values()) for name, h in health.items() if h is not None}
        rss_end = self.rss_mb(launcher)
        rss = {}
        for name, end in rss_end.items():
            start = self.rss_start.get(name)
            restarted = name in ("policy_server",) and self.faults["kill_server"] > 0
            entry: dict[str, Any] = {"start_mb": start, "end_mb": end}
            if start:
                entry["growth_pct"] = round(100.0 * (end - start) / start, 2)
                entry["growth_pct_per_10min"] = round(entry["growth_pct"] * 600.0 / max(run_s, 1.0), 2)
            if restarted:
                entry["note"] = "restarted by kill_server: start is the first process, end the last"
            rss[name] = entry
        errors = {name: h.counters.get("errors", 0) for name, h in health.items() if h is not None}
        return {
            "duration_s": round(run_s, 1),
            "startup_s": round(ready_s, 1),
            "faults": dict(self.faults),
            "faults_total": sum(self.faults.values()),
            "holds": bc.get("holds", 0) - before.get("holds", 0),
            "holds_by_reason": holds,
            "policy_lost": bc.get("policy_lost", 0) - before.get("policy_lost", 0),
            "recoveries": self.recoveries,
            "unrecovered": self.unrecovered,
            "stale_executed": bc.get("stale_executed", 0),
            "late_tick_holds": bc.get("late_tick_holds", 0),
            "lost_to_hold_ms_max": bridge.metrics.get("lost_to_hold_ms_max") if bridge is not None else None,
            "crashes": self.crashes,
            "crashes_total": sum(self.crashes.values()),
            "malformed_sent": self.malformed_sent,
            "malformed_rejected": rejected,
            "service_errors": sum(errors.values()),
            "bridge": {k: bc.get(k, 0) - before.get(k, 0) for k in ("requests", "replies", "targets", "resumes")},
            "policy_server": {
                k: v
                for k, v in (health["policy_server"].counters.items() if health["policy_server"] else [])
                if k.startswith("requests") or k in ("replies", "client_restarts", "errors")
            },
            "rss": rss,
            "proxy": self.proxy.counters(),
            "no_health": [n for n, h in health.items() if h is None],
        }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m deploy.soak", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", default="deploy/sim.yaml", help="one-host wall-clock deployment")
    ap.add_argument("--duration", type=float, default=600.0, help="seconds of soak after warm-up")
    ap.add_argument("--fault-every", type=float, default=20.0, help="seconds between faults")
    ap.add_argument("--restart-after", type=float, default=2.0, help="kill_server: restart after this long")
    ap.add_argument("--small", action="store_true", help="small cameras and policy inputs (CI)")
    ap.add_argument("--scene", default="empty", help="sim scene (default: an open floor, see soak_config)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--startup-timeout", type=float, default=180.0)
    args = ap.parse_args(argv)
    sys.exit(Soak(args).run())


if __name__ == "__main__":
    main()
