"""Start the whole pipeline as separate processes (what ``make up`` runs) and stop it cleanly.

    python -m deploy.launch --config deploy/sim.yaml                 # until Ctrl-C
    python -m deploy.launch --config deploy/sim.yaml --duration 30   # 30 s of sim time, then a JSON summary

Order: router, then the config's ``launch.services`` (default sim, wbc, exec_bridge, policy_server; the robot
workstation's deploy/robot.yaml lists rby1, cameras, wbc, exec_bridge). Ctrl-C (or SIGTERM) stops the services,
then the router: SIGTERM, and SIGKILL for whatever still runs ``STOP_GRACE_S`` (1.5 s) later. With ``--duration``
the launcher follows the robot clock on the state stream (with the sim on its SceneObjects, published with every
state at the same capture time), collects every service's health, prints one JSON summary
as the last stdout line and exits non-zero if a service errored or crashed, or the bridge executed a stale action.
A run stopped by a signal (Ctrl-C, ``timeout``) says ``interrupted``; a service the signal stopped before the final
query is reported from its last health answer (asked every 5 s), with that answer's sim time.
In simulation the summary's ``task`` reports the scene's success predicate (from the sim's privileged
``SceneObjects``): success, time to success from the episode's start, robot-furniture collisions.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zenoh

from common import codec
from common.config import ServiceConfig, ZenohConfig, load_config, read_yaml
from common.errors import DecodeError, HommiError
from common.keys import Keys
from common.schemas import Health, RobotState, SceneObjects
from common.service import exit_now, query_health, zenoh_config

SERVICES = ("sim", "wbc", "exec_bridge", "policy_server")
OPTIONAL_SERVICES = ("viz",)  # started after the pipeline with --with (``make up VIZ=1``)
#: Every service the launcher can start, by name -> module (``services.<name>`` unless listed here).
MODULES = {"rby1": "services.drivers.rby1", "cameras": "services.drivers.cameras"}
KNOWN = (*SERVICES, *MODULES, *OPTIONAL_SERVICES)
STOP_GRACE_S = 1.5


def _endpoint_port(endpoint: str) -> tuple[str, int]:
    # tcp/127.0.0.1:7447 -> ("127.0.0.1", 7447)
    addr = endpoint.split("/", 1)[1]
    host, _, port = addr.rpartition(":")
    return host.strip("[]") or "127.0.0.1", int(port)


def _wait_port(host: str, port: int, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection((host if host not in ("0.0.0.0", "::") else "127.0.0.1", port), 0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


def service_env(base: dict[str, str] | None = None) -> dict[str, str]:
    """The environment of the service processes: headless EGL rendering, unbuffered logs."""
    env = dict(os.environ if base is None else base)
    env.setdefault("MUJOCO_GL", "egl")
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


class Launcher:
    """Starts the router and the services as ``python -m <module>`` processes and stops them. With ``log_dir``
    each process's output goes to ``<log_dir>/<name>.log`` instead of this process's stderr."""

    def __init__(
        self,
        config: str,
        services: list[str],
        overrides: list[str],
        env: dict[str, str],
        log_dir: Path | None = None,
    ) -> None:
        self.config = config
        self.services = services
        self.overrides = overrides
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.stop = threading.Event()
        self.crashed: dict[str, int] = {}

    def spawn(self, name: str, module: str) -> None:
        cmd = [sys.executable, "-m", module, "--config", self.config]
        for o in self.overrides:
            svc, _, rest = o.partition(":")
            if svc in (name, "all"):
                cmd += ["--set", rest]
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            with open(self.log_dir / f"{name}.log", "ab") as log:
                self.procs[name] = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=self.env)
            return
        # Children print logs on stderr; their stdout goes to our stderr so the summary stays the last stdout line.
        self.procs[name] = subprocess.Popen(cmd, stdout=sys.stderr, stderr=None, env=self.env)

    def start(self, router: bool = True) -> None:
        """Router first (unless ``router`` is False: one is already up), then every service."""
        raw = read_yaml(self.config)
        listen = (raw.get("router") or {}).get("listen", ["tcp/127.0.0.1:7447"])
        if router:
            self.spawn("router", "deploy.router")
        host, port = _endpoint_port(listen[0])
        if not _wait_port(host, port, 10.0):
            raise HommiError(f"router did not open {listen[0]} within 10 s")
        for s in self.services:
            self.spawn(s, MODULES.get(s, f"services.{s}"))

    def poll_crashes(self) -> None:
        for name, p in self.procs.items():
            rc = p.poll()
            if rc is not None and name not in self.crashed:
                self.crashed[name] = rc

    def shutdown(self) -> dict[str, int | None]:
        """SIGTERM every service at once, the router once they are gone; whatever still runs at the grace deadline
        (``STOP_GRACE_S`` after the first SIGTERM) gets SIGKILL, all of them at once, and is then reaped.

        Killing and reaping one straggler after the other added up each one's teardown (a killed process with a
        large address space takes a while to go on a loaded host); the router is last, so services close their
        sessions on a live router."""
        services = [s for s in reversed(self.services) if s in self.procs]
        for name in services:
            self._signal(name, signal.SIGTERM)
        deadline = time.monotonic() + STOP_GRACE_S
        self._wait(services, deadline)
        if "router" in self.procs:
            self._signal("router", signal.SIGTERM)
            self._wait(["router"], deadline)
        stragglers = [n for n, p in self.procs.items() if p.poll() is None]
        for name in stragglers:
            self._signal(name, signal.SIGKILL)
        for name in stragglers:
            self.procs[name].wait()
        return {n: p.returncode for n, p in self.procs.items()}

    def _signal(self, name: str, sig: signal.Signals) -> None:
        p = self.procs[name]
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                p.send_signal(sig)

    def _wait(self, names: list[str], deadline: float) -> None:
        """Until every one of ``names`` has exited or ``deadline`` (monotonic s) has passed."""
        for name in names:
            try:
                self.procs[name].wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                return


class TaskWatch:
    """The sim's SceneObjects stream, reduced to the task's outcome (zenoh callback thread).

    100 Hz in, and only a few messages decide the outcome: each one's ``episode`` and ``success`` are read on
    arrival (``codec.defer``) and a message is validated only if it decides something (the first, a new episode,
    the first success) or is the newest when the summary is made; an invalid one is ignored, as before."""

    FIELDS = ("capture_ns", "episode", "success")

    def __init__(self, on_time: Callable[[int], None] | None = None) -> None:
        """``on_time`` hears every message's capture time (the sim's robot clock: ``main`` follows it there)."""
        self.on_time = on_time
        self.lock = threading.Lock()
        self.last: SceneObjects | None = None
        self.newer: codec.Deferred[SceneObjects] | None = None  # arrived after ``last``, not validated yet
        self.first_success_ns: int | None = None

    def on_sample(self, sample: zenoh.Sample) -> None:
        try:
            d = codec.defer(sample.payload.to_bytes(), SceneObjects, self.FIELDS)
        except DecodeError:
            return
        if self.on_time is not None:
            self.on_time(int(d.fields["capture_ns"]))
        with self.lock:
            last = self.last
            decides = (
                last is None
                or d.fields["episode"] != last.episode
                or (bool(d.fields["success"]) and self.first_success_ns is None)
            )
            if not decides:
                self.newer = d
                return
        try:
            o = d.get()
        except DecodeError:
            return
        self.on_objects(o)

    def on_objects(self, o: SceneObjects) -> None:
        with self.lock:
            if self.last is not None and o.episode != self.last.episode:
                self.first_success_ns = None
            if o.success and self.first_success_ns is None:
                self.first_success_ns = o.capture_ns
            self.last = o
            self.newer = None

    def summary(self) -> dict[str, Any] | None:
        with self.lock:
            if self.newer is not None:
                with contextlib.suppress(DecodeError):
                    self.last = self.newer.get()
                self.newer = None
            o = self.last
            if o is None:
                return None
            t = self.first_success_ns
            return {
                "scene": o.scene,
                "seed": o.seed,
                "episode": o.episode,
                "success": t is not None,
                "time_to_success_s": None if t is None else round((t - o.episode_start_ns) / 1e9, 3),
                "collisions": o.collisions,
                "collision_steps": o.collision_steps,
                "detail": {k: round(v, 4) for k, v in o.detail.items()},
            }


class HealthPoller:
    """Every service's latest health, asked every ``every_s`` wall seconds on a thread of its own: what an
    interrupted run's summary reports for a service the signal stopped before the final query (its counters,
    metrics and WBC tracking up to its last answer, with that answer's sim time)."""

    def __init__(
        self, session: zenoh.Session, keys: Keys, services: list[str], sim_s: Callable[[], float], every_s: float = 5.0
    ) -> None:
        self.session, self.keys, self.services, self.sim_s, self.every_s = session, keys, services, sim_s, every_s
        self.lock = threading.Lock()
        self.last: dict[str, tuple[float, Health]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="health-poller", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        """No more polls; a poll under way finishes on its own (not waited for: the summary and the shutdown keep
        their timing, and ``snapshot`` takes what has arrived)."""
        self._stop.set()

    def poll(self) -> None:
        for s in self.services:
            t = self.sim_s()
            with contextlib.suppress(DecodeError, zenoh.ZError):
                h = query_health(self.session, self.keys, s, timeout=1.0)
                if h is not None:
                    with self.lock:
                        self.last[s] = (t, h)

    def _run(self) -> None:
        while not self._stop.wait(self.every_s):
            self.poll()

    def snapshot(self) -> dict[str, tuple[float, Health]]:
        with self.lock:
            return dict(self.last)


def _health_section(h: Health) -> dict[str, Any]:
    return {
        "state": h.state,
        "counters": h.counters,
        "streams": {k: v.model_dump() for k, v in h.streams.items()},
        "metrics": {k: round(v, 4) for k, v in h.metrics.items()},
        "errors": h.errors[:5],
    }


def _summary(
    session: zenoh.Session,
    keys: Keys,
    services: list[str],
    sim_s: float,
    crashed: dict[str, int],
    task: dict[str, Any] | None = None,
    interrupted: bool = False,
    last_known: dict[str, tuple[float, Health]] | None = None,
) -> dict[str, Any]:
    """``interrupted``: the run was stopped by a signal (Ctrl-C, ``timeout``), which reaches the services too, so
    a service that no longer answers has stopped, not failed (reported as such, not counted as an error), with its
    last answer from ``last_known`` (``HealthPoller``) where there is one: counters, metrics and errors as of
    ``last_answer_sim_s``."""
    out: dict[str, Any] = {"sim_time_s": round(sim_s, 3), "services": {}, "crashed": crashed, "task": task}
    if interrupted:
        out["interrupted"] = True
    errors = len(crashed)
    for s in services:
        h = query_health(session, keys, s, timeout=3.0)
        if h is None:
            if not interrupted:
                out["services"][s] = {"health": "no answer"}
                errors += 1
                continue
            known = (last_known or {}).get(s)
            if known is None:
                out["services"][s] = {"health": "stopped (interrupted)"}
                continue
            t, h = known
            out["services"][s] = {"health": "stopped (interrupted)", "last_answer_sim_s": round(t, 3)}
            out["services"][s] |= _health_section(h)
        else:
            out["services"][s] = _health_section(h)
        errors += h.counters.get("errors", 0) + (1 if h.state == "fault" else 0)
    bridge = out["services"].get("exec_bridge", {})
    out["stale_executed"] = int(bridge.get("counters", {}).get("stale_executed", 0)) if "counters" in bridge else 0
    wbc = out["services"].get("wbc", {}).get("metrics", {})
    out["wbc_tracking"] = {k: v for k, v in wbc.items() if k.startswith("track")}
    out["errors"] = errors
    warnings = realtime_warnings(out["services"])
    if warnings:
        out["warnings"] = warnings
    return out


def realtime_warnings(services: dict[str, Any]) -> list[str]:
    """What the summary must say when the sim could not keep real time (wall clock only: lockstep never slips
    or drops).
    A slip jumps the plant's time to the wall clock without simulating the gap, so the robot state, the cameras
    and the commands all jump: holds, missed requests and a failed task follow, and the run says nothing about
    the pipeline, only about this machine's speed."""
    sim = services.get("sim", {})
    counters = sim.get("counters", {})
    out = []
    dropped = {
        k.removeprefix("captures_dropped_"): int(v) for k, v in counters.items() if k.startswith("captures_dropped_")
    }
    if any(dropped.values()):
        each = ", ".join(f"{cam} {n}" for cam, n in sorted(dropped.items()))
        out.append(
            f"the sim dropped camera captures its render thread could not keep up with ({each}): the cameras ran "
            "below their configured rates (sim.realtime_drop_busy_captures)"
        )
    slips = int(counters.get("realtime_slips", 0))
    if slips:
        rtf = sim.get("metrics", {}).get("rtf")
        speed = f" (recent real-time factor {rtf:.2f})" if isinstance(rtf, float | int) else ""
        out.append(
            f"the sim fell behind real time {slips} times{speed}: this machine cannot simulate physics and render "
            "the configured cameras in real time, so sim time jumped ahead; expect holds, stale states and a failed "
            "task. Run CONFIG=deploy/lockstep.yaml (deterministic at any speed) or lighten sim.cameras"
        )
    return out


def cpu_seconds(launcher: Launcher) -> dict[str, float]:
    """User + system CPU seconds so far of every process the launcher started, and its own (``launch``);
    Linux ``/proc`` (empty elsewhere)."""
    tck = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    out: dict[str, float] = {}
    for name, p in [*launcher.procs.items(), ("launch", None)]:
        pid = os.getpid() if p is None else p.pid
        try:
            fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()  # noqa: SIM115
        except (OSError, IndexError):
            continue
        out[name] = (int(fields[11]) + int(fields[12])) / tck
    return out


def cpu_summary(start: tuple[float, dict[str, float]] | None, launcher: Launcher) -> dict[str, Any]:
    """Per-process CPU use (cores: CPU seconds / wall seconds) from the first robot state to now."""
    if start is None:
        return {}
    t0, c0 = start
    wall = time.monotonic() - t0
    now = cpu_seconds(launcher)
    cores = {k: round((v - c0.get(k, 0.0)) / wall, 3) for k, v in now.items() if wall > 0}
    return {"cpu_cores": cores, "cpu_cores_total": round(sum(cores.values()), 3), "cpu_window_s": round(wall, 1)}


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m deploy.launch", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", required=True, help="deployment YAML (sections: common, router, sim, ...)")
    ap.add_argument("--duration", type=float, default=0.0, help="seconds of sim time to run, then summarise")
    ap.add_argument(
        "--services", default="", help="comma-separated services to start (default: the config's launch.services)"
    )
    ap.add_argument("--with", dest="extra", action="append", default=[], choices=OPTIONAL_SERVICES, help="also start")
    ap.add_argument("--set", action="append", default=[], metavar="SVC:KEY=VALUE", help="e.g. sim:scene=laundry")
    ap.add_argument("--startup-timeout", type=float, default=120.0, help="max wall seconds until sim time moves")
    ap.add_argument("--external-router", action="store_true", help="do not start a router (one is already up)")
    args = ap.parse_args(argv)
    try:
        listed = (read_yaml(args.config).get("launch") or {}).get("services", list(SERVICES))
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    services = [s for s in args.services.split(",") if s] or list(listed)
    services += [s for s in args.extra if s not in services]
    unknown = set(services) - set(KNOWN)
    if unknown:
        print(f"error: unknown services {sorted(unknown)}; valid: {list(KNOWN)}", file=sys.stderr)
        sys.exit(2)
    try:
        common = load_config(ServiceConfig, "launcher", args.config)
    except (HommiError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    launcher = Launcher(args.config, services, args.set, service_env())
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    keys = Keys(common.robot_id)
    first_ns: list[int] = []
    last_ns: list[int] = [0]

    cpu_start: list[tuple[float, dict[str, float]]] = []

    def on_state(sample: zenoh.Sample) -> None:
        # only the capture time is needed: the envelope is parsed (arrays left raw), the message not validated
        try:
            schema, _, body = codec.unpack_envelope(sample.payload.to_bytes(), arrays=False)
        except DecodeError:
            return
        t = body.get("capture_ns")
        if schema != RobotState.SCHEMA or not isinstance(t, int):
            return
        on_time(t)

    def on_time(t: int) -> None:
        if not first_ns:
            first_ns.append(t)
            cpu_start.append((time.monotonic(), cpu_seconds(launcher)))
        last_ns[0] = t

    def sim_elapsed_s() -> float:
        """Robot time since the first state the launcher heard (0 before it)."""
        return (last_ns[0] - first_ns[0]) / 1e9 if first_ns else 0.0

    rc = 0
    summary: dict[str, Any] | None = None
    session = None
    try:
        launcher.start(router=not args.external_router)
        # the launcher watches as the 'monitor' identity (its certificate when the deployment uses mTLS)
        zc = ZenohConfig(mode="client", connect=common.zenoh.connect, tls=common.zenoh.tls)
        session = zenoh.open(zenoh_config(zc, "monitor"))
        # The robot clock: the sim publishes a SceneObjects with every RobotState, at the same capture time, so with
        # the sim the task watch follows it (one 100 Hz stream instead of two); without it, the state stream.
        follow_objects = "sim" in services
        watch = TaskWatch(on_time if follow_objects else None)
        sub = None if follow_objects else session.declare_subscriber(keys.robot_state, on_state)
        task_sub = session.declare_subscriber(keys.sim_objects, watch.on_sample)
        poller = HealthPoller(session, keys, services, sim_elapsed_s)
        if args.duration > 0:
            poller.start()
        t_start = time.monotonic()
        while not stop.is_set():
            launcher.poll_crashes()
            if launcher.crashed:
                print(f"error: service exited: {launcher.crashed}", file=sys.stderr)
                rc = 1
                break
            if args.duration > 0:
                if not first_ns and time.monotonic() - t_start > args.startup_timeout:
                    print("error: no robot state within the startup timeout", file=sys.stderr)
                    rc = 1
                    break
                if first_ns and sim_elapsed_s() >= args.duration:
                    break
            stop.wait(0.05)
        if args.duration > 0:
            sim_s = sim_elapsed_s()
            poller.stop()
            summary = _summary(
                session,
                keys,
                services,
                sim_s,
                launcher.crashed,
                watch.summary(),
                interrupted=stop.is_set(),
                last_known=poller.snapshot(),
            )
            summary |= cpu_summary(cpu_start[0] if cpu_start else None, launcher)
            if summary["errors"] or summary["stale_executed"]:
                rc = 1
        if sub is not None:
            sub.undeclare()
        task_sub.undeclare()
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        rc = 1
    finally:
        codes = launcher.shutdown()
        # who stopped by itself (0) and who had to be killed (-9): one line on stderr, the summary stays on stdout
        print(json.dumps({"launcher": "stopped", "exit_codes": codes}), file=sys.stderr, flush=True)
        if session is not None:
            session.close()
    if summary is not None:
        summary["exit_codes"] = codes
        print(json.dumps(summary), flush=True)
        for w in summary.get("warnings", []):
            print(f"warning: {w}", file=sys.stderr, flush=True)
    exit_now(rc)  # every child reaped, the session closed: skip the interpreter's finalisation


if __name__ == "__main__":
    main()
