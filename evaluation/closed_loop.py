"""Closed-loop evaluation: N seeded episodes of one policy in one scene through the whole pipeline, in lockstep.

    spec = EvalSpec(policy="expert", scene="laundry", episodes=20)
    report = evaluate(spec)           # also writes results.json / results.md / results.png into spec.out_dir

The pipeline (router, sim, wbc, exec_bridge, policy_server) is started once by ``deploy.launch.Launcher`` from a
deployment written for the run (``deployment``), services by module name only. This process joins the lockstep
as the participant ``eval`` (``common.service.Runtime`` with a ``LockstepClock``): it sees every tick, and the sim
waits for it. It starts each episode with a ``SimReset`` (episode id, seed) and ends it at the scene's success
predicate (the sim's privileged ``SceneObjects``) or at the timeout, reading everything at exactly the tick it
happens, so a run is deterministic however loaded the machine is.

Per-episode reset instead of a fresh pipeline (both measured in every report: ``startup_s`` is what a fresh
pipeline costs per episode, ``reset_wall_s`` what a reset costs): the reset is a control step (the sim resets the
plant between two steps; the WBC, the bridge and the backend start their episode afresh when the Clock's episode
changes), while a fresh pipeline re-opens five processes, recompiles the MuJoCo model, rebuilds the WBC's QP and
reloads the checkpoint. Episodes start at a whole second (``SimConfig.episode_align_s``) with fresh camera
schedules and noise from the seed, so episode k of a run is the same as that seed run alone.

Per episode: success, time to success, robot-furniture collisions, TCP tracking error at each target's due time
(outside contact: no robot-object or robot-furniture contact at that step), the bridge's holds and stale drops,
the WBC's holds and rejections; optional MCAP recording of the episode (the recorder CLI); aggregates with a
Wilson 95 % interval on the success rate, sim seconds per wall second, and a progress bar.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import signal
import subprocess
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml
import zenoh
from pydantic import BaseModel, ConfigDict, Field, model_validator
from tqdm import tqdm

from common.config import ServiceConfig, ZenohConfig, read_yaml
from common.errors import ConfigError, HommiError
from common.keys import Stream
from common.schemas import Health, RobotState, SceneObjects, SimReset, WbcTarget
from common.service import Runtime, open_session, query_health
from deploy.launch import SERVICES, Launcher, service_env
from hommi.config import PRESETS
from tasks import TASKS, get_task

log = logging.getLogger("hommi.eval")
REPO = Path(__file__).resolve().parents[1]
PARTICIPANT = "eval"
#: Health counters reported per episode (differences over the episode), by service.
COUNTERS = {
    "exec_bridge": (
        "holds",
        "hold_ticks",
        "stale_dropped",
        "stale_executed",
        "replies_late",
        "lockstep_reply_timeouts",
    ),
    "wbc": ("holds", "hold_ticks", "violations", "infeasible", "collision_stop"),
}


#: tracking counts "outside contact" only this long after the robot's last contact with an object (s)
CONTACT_HOLDOFF_S = 0.5


class EvalSpec(BaseModel):
    """What to evaluate, where, and how long."""

    model_config = ConfigDict(extra="forbid")

    policy: str = Field(default="expert", description="'expert', or a hommi checkpoint directory")
    policy_config: str | None = Field(
        default=None, description="hommi preset the checkpoint must match (e.g. rgb_only); None = its own"
    )
    scene: str = Field(default="laundry", description=f"one of {', '.join(TASKS)}")
    episodes: int = Field(default=20, gt=0)
    first_seed: int = Field(default=0, ge=0, description="episode i uses seed first_seed + i")
    timeout_s: float | None = Field(default=None, gt=0, description="sim seconds per episode; None = the task's")
    out_dir: Path = Field(default=Path("eval_out"))
    base_config: Path = Field(default=REPO / "deploy" / "lockstep.yaml", description="deployment to start from")
    port: int | None = Field(default=None, description="router port; None = a free one")
    cameras: Literal["auto", "full", "small"] = Field(
        default="auto",
        description="small: 128/96 px cameras (the expert reads no images: its episodes are the same bit for bit, "
        "at about a third less CPU); auto: small for the expert unless the episodes are recorded (mcap), else full",
    )
    mcap: bool = Field(default=False, description="record every episode to <out_dir>/episode_<k>.mcap")
    startup_timeout_s: float = Field(default=300.0, gt=0)
    sets: list[str] = Field(default_factory=list, description="extra 'svc:key=value' overrides for the services")

    @model_validator(mode="after")
    def _check(self) -> EvalSpec:
        if self.scene not in TASKS:
            raise ValueError(f"unknown scene {self.scene!r}; valid: {', '.join(TASKS)}")
        if self.policy != "expert" and not Path(self.policy).is_dir():
            raise ValueError(f"policy {self.policy!r} is neither 'expert' nor a checkpoint directory")
        if self.policy_config is not None and self.policy_config not in PRESETS:
            raise ValueError(f"unknown policy_config {self.policy_config!r}; valid: {', '.join(PRESETS)}")
        return self

    @property
    def camera_set(self) -> Literal["full", "small"]:
        """``cameras`` with ``auto`` resolved: what the run renders."""
        if self.cameras != "auto":
            return self.cameras
        return "small" if self.policy == "expert" and not self.mcap else "full"

    @property
    def timeout(self) -> float:
        return self.timeout_s if self.timeout_s is not None else float(get_task(self.scene).TIMEOUT_S)


def deployment(spec: EvalSpec, port: int) -> dict[str, Any]:
    """The run's deployment: the base lockstep config with this scene, policy and the ``eval`` participant."""
    cfg = read_yaml(spec.base_config)
    if cfg.get("common", {}).get("clock") != "lockstep":
        raise ConfigError(f"{spec.base_config}: an evaluation needs a lockstep deployment (common.clock: lockstep)")
    endpoint = f"tcp/127.0.0.1:{port}"
    cfg["common"]["zenoh"]["connect"] = [endpoint]
    # a participant may take seconds for a step (the expert plans an episode when it starts; a learned policy on
    # a CPU): the sim waits longer than the bridge waits for a reply (ExecBridgeConfig.lockstep_reply_timeout_s)
    cfg["common"]["lockstep_timeout_s"] = max(float(cfg["common"].get("lockstep_timeout_s", 10.0)), 120.0)
    cfg.setdefault("router", {})["listen"] = [endpoint]
    sim = cfg.setdefault("sim", {})
    sim["scene"] = spec.scene
    sim["seed"] = spec.first_seed
    sim["joints"] = {**sim.get("joints", {}), "initial_posture": "reach"}
    sim["lockstep_participants"] = sorted({*sim.get("lockstep_participants", ["wbc"]), "exec_bridge", PARTICIPANT})
    if spec.camera_set == "small":
        sim["cameras"] = {
            "head": {"width": 128, "height": 128, "streams": ["rgb", "pointmap"]},
            "wrist_left": {"width": 96, "height": 96},
            "wrist_right": {"width": 96, "height": 96},
        }
    cfg.setdefault("wbc", {})["preset"] = spec.scene
    bridge = cfg.setdefault("exec_bridge", {})
    pol = cfg.setdefault("policy_server", {})
    if spec.policy == "expert":
        bridge["privileged"] = True
        pol["backend"] = {"name": "expert", "options": {"scene": spec.scene}}
    else:
        bridge["privileged"] = False  # a learned policy sees what a robot would
        options: dict[str, Any] = {"checkpoint": str(Path(spec.policy).resolve()), "seed": 0}
        if spec.policy_config is not None:
            options["config"] = spec.policy_config
        pol["backend"] = {"name": "hommi", "options": options}
        if _head_pose_policy(spec):
            # the paper's rgb_only baseline: its 6-DoF head pose goes to the whole-body IK (WbcConfig.head_task)
            cfg["wbc"].setdefault("head_task", {})["enabled"] = True
    return cfg


def _head_pose_policy(spec: EvalSpec) -> bool:
    return spec.policy_config is not None and PRESETS[spec.policy_config].model.action_space == "head_pose"


# --------------------------------------------------------------------------------------------- results


@dataclass
class EpisodeResult:
    episode: int
    seed: int
    success: bool
    time_to_success_s: float | None
    sim_s: float
    wall_s: float
    collisions: int
    collision_steps: int
    tracking_mm_p50: float | None
    tracking_mm_p95: float | None
    tracking_mm_max: float | None
    tracking_samples: int
    counters: dict[str, dict[str, int]] = field(default_factory=dict)
    detail: dict[str, float] = field(default_factory=dict)
    mcap: str | None = None

    @property
    def holds(self) -> int:
        return self.counters.get("exec_bridge", {}).get("holds", 0)

    @property
    def stale_dropped(self) -> int:
        return self.counters.get("exec_bridge", {}).get("stale_dropped", 0)


@dataclass
class EvalReport:
    spec: dict[str, Any]
    episodes: list[EpisodeResult]
    startup_s: float
    total_wall_s: float
    reset_wall_s: list[float]
    aggregate: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "spec": self.spec,
            "aggregate": self.aggregate,
            "episodes": [asdict(e) for e in self.episodes],
            "startup_s": round(self.startup_s, 3),
            "total_wall_s": round(self.total_wall_s, 3),
            "reset_wall_s": [round(r, 4) for r in self.reset_wall_s],
            "files": self.files,
        }


def wilson(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (95 % for the default z)."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    d = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / d
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def aggregate(episodes: list[EpisodeResult], startup_s: float, reset_wall_s: list[float]) -> dict[str, Any]:
    n = len(episodes)
    wins = [e for e in episodes if e.success]
    lo, hi = wilson(len(wins), n)
    times = [e.time_to_success_s for e in wins if e.time_to_success_s is not None]
    p95s = [e.tracking_mm_p95 for e in episodes if e.tracking_mm_p95 is not None]
    sim_s = sum(e.sim_s for e in episodes)
    wall_s = sum(e.wall_s for e in episodes)

    def pct(a: list[float], q: float) -> float | None:
        return round(float(np.percentile(a, q)), 3) if a else None

    return {
        "episodes": n,
        "successes": len(wins),
        "success_rate": round(len(wins) / n, 4) if n else 0.0,
        "success_ci95": [round(lo, 4), round(hi, 4)],
        "time_to_success_s_mean": round(float(np.mean(times)), 3) if times else None,
        "time_to_success_s_p50": pct(times, 50),
        "collisions_total": sum(e.collisions for e in episodes),
        "episodes_with_collision": sum(1 for e in episodes if e.collisions),
        "tracking_mm_p95_median": pct(p95s, 50),
        "tracking_mm_p95_max": round(max(p95s), 3) if p95s else None,
        "holds_total": sum(e.holds for e in episodes),
        "stale_dropped_total": sum(e.stale_dropped for e in episodes),
        "stale_executed_total": sum(e.counters.get("exec_bridge", {}).get("stale_executed", 0) for e in episodes),
        "sim_s": round(sim_s, 3),
        "wall_s": round(wall_s, 3),
        "sim_s_per_wall_s": round(sim_s / wall_s, 4) if wall_s > 0 else None,
        "wall_s_per_episode_mean": round(wall_s / n, 3) if n else None,
        "startup_s": round(startup_s, 3),
        "reset_wall_s_mean": round(float(np.mean(reset_wall_s)), 4) if reset_wall_s else None,
    }


# --------------------------------------------------------------------------------------------- the participant


class _Episode:
    """Bookkeeping of the running episode (all on the event loop)."""

    def __init__(self, episode: int, seed: int, wall_start: float) -> None:
        self.episode = episode
        self.seed = seed
        self.wall_start = wall_start
        self.started_ns: int | None = None
        self.first_tick_wall: float | None = None
        self.success_ns: int | None = None
        self.last: SceneObjects | None = None
        self.base: dict[str, Health | None] = {}
        self.targets: dict[int, WbcTarget] = {}  # due time -> target
        self.errors_mm: list[float] = []
        self.last_contact_ns: int | None = None
        self.recorder: subprocess.Popen[bytes] | None = None
        self.mcap: Path | None = None


def in_contact(t_ns: int, last_contact_ns: int | None) -> bool:
    """Within ``CONTACT_HOLDOFF_S`` of the robot's last contact with an object or furniture: a pinch on a small
    grasp feature touches only on some physics steps, yet the hand is loaded the whole time."""
    return last_contact_ns is not None and t_ns - last_contact_ns < CONTACT_HOLDOFF_S * 1e9


def _tracking(ep: _Episode, st: RobotState, objs: SceneObjects) -> None:
    """TCP error of the worse hand at a target's due time, outside contact (``in_contact``)."""
    if objs.object_contact or objs.furniture_contact:
        ep.last_contact_ns = objs.capture_ns
    tgt = ep.targets.pop(st.capture_ns, None)
    if tgt is None or tgt.hold or in_contact(objs.capture_ns, ep.last_contact_ns):
        return
    e = max(
        float(np.linalg.norm(st.ee_left[:3] - tgt.ee_left[:3])),
        float(np.linalg.norm(st.ee_right[:3] - tgt.ee_right[:3])),
    )
    ep.errors_mm.append(1e3 * e)


def _diff(a: Health | None, b: Health | None, names: tuple[str, ...]) -> dict[str, int]:
    if a is None or b is None:
        return {}
    return {n: int(b.counters.get(n, 0) - a.counters.get(n, 0)) for n in names}


async def _health(session: zenoh.Session, rt: Runtime) -> dict[str, Health | None]:
    out = {}
    for svc in COUNTERS:
        out[svc] = await asyncio.to_thread(query_health, session, rt.keys, svc, 5.0)
    return out


def _start_recorder(spec: EvalSpec, config: Path, path: Path) -> subprocess.Popen[bytes]:
    log_path = spec.out_dir / "logs" / f"{path.stem}.recorder.log"
    log_path.parent.mkdir(parents=True, exist_ok=True)
    with open(log_path, "ab") as out:
        cmd = [sys.executable, "-m", "services.recorder.record", "--config", str(config), "--out", str(path)]
        return subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=service_env())


def _stop_recorder(p: subprocess.Popen[bytes]) -> None:
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


async def _wait_live(session: zenoh.Session, rt: Runtime, name: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        replies = await asyncio.to_thread(lambda: list(session.liveliness().get(rt.keys.live(name), timeout=0.5)))
        if any(r.ok is not None for r in replies):
            return
        await asyncio.sleep(0.2)
    raise HommiError(f"{name} did not come up within {timeout_s} s")


async def run_episodes(spec: EvalSpec, config: Path, session: zenoh.Session, t_launch: float) -> EvalReport:
    """Join the lockstep as ``eval`` and run every episode (the pipeline is already starting)."""
    cfg = ServiceConfig(
        clock="lockstep",
        zenoh=ZenohConfig(mode="client", connect=read_yaml(config)["common"]["zenoh"]["connect"]),
        lockstep_startup_timeout_s=spec.startup_timeout_s,
        lockstep_timeout_s=120.0,
    )
    rt = Runtime(PARTICIPANT, cfg, session, asyncio.get_running_loop())
    objects = rt.subscribe("objects", rt.keys.sim_objects, SceneObjects, Stream.SIM_OBJECTS)
    states = rt.subscribe("state", rt.keys.robot_state, RobotState, Stream.STATE)
    targets = rt.subscribe("target", rt.keys.wbc_target, WbcTarget, Stream.TARGET)
    reset_out = rt.publisher("reset", rt.keys.sim_reset, SimReset, Stream.SIM_RESET)
    results: list[EpisodeResult] = []
    resets: list[float] = []
    seeds = [spec.first_seed + i for i in range(spec.episodes)]
    timeout_ns = int(spec.timeout * 1e9)
    bar = tqdm(total=spec.episodes, desc=f"eval {spec.scene}", unit="ep", file=sys.stderr, dynamic_ncols=True)
    ep: _Episode | None = None
    startup_s = 0.0
    t_eval = time.monotonic()

    async def begin(k: int) -> _Episode:
        e = _Episode(k + 1, seeds[k], time.monotonic())
        if spec.mcap:
            e.mcap = spec.out_dir / f"episode_{k + 1:03d}_seed{seeds[k]}.mcap"
            e.recorder = _start_recorder(spec, config, e.mcap)
            await _wait_live(session, rt, "recorder", 60.0)
        reset_out.put(SimReset(episode=e.episode, seed=e.seed))
        return e

    try:
        async for tick in rt.clock.ticker(10_000_000):
            objs, st = objects.latest, states.latest
            fresh = targets.drain()
            if objs is None or st is None:
                continue
            if ep is None:  # the first tick after the handshake: the pipeline is up
                startup_s = time.monotonic() - t_launch
                ep = await begin(0)
                continue
            if tick.episode != ep.episode or objs.episode != ep.episode:
                continue  # the reset takes effect after this tick's acks
            if ep.started_ns is None:
                ep.started_ns = objs.episode_start_ns
                ep.first_tick_wall = time.monotonic()
                resets.append(ep.first_tick_wall - ep.wall_start)
                ep.base = await _health(session, rt)
            for tg in fresh:
                if tg.start_ns >= ep.started_ns:
                    ep.targets[tg.start_ns + tg.duration_ns] = tg
            _tracking(ep, st, objs)
            ep.last = objs
            elapsed = objs.capture_ns - ep.started_ns
            if objs.success and ep.success_ns is None:
                ep.success_ns = objs.capture_ns
            if ep.success_ns is None and elapsed < timeout_ns:
                continue
            results.append(await _finish(ep, session, rt))
            bar.update(1)
            bar.set_postfix(success=f"{sum(r.success for r in results)}/{len(results)}")
            if len(results) == spec.episodes:
                break
            ep = await begin(len(results))
    finally:
        bar.close()
        if ep is not None and ep.recorder is not None:
            _stop_recorder(ep.recorder)
    total = time.monotonic() - t_eval
    spec_json = json.loads(spec.model_dump_json()) | {"timeout_s": spec.timeout, "cameras": spec.camera_set}
    if _head_pose_policy(spec):
        spec_json["head_mode"] = "pose"  # WbcConfig.head_task.enabled
    rep = EvalReport(spec_json, results, startup_s, total, resets)
    rep.aggregate = aggregate(results, startup_s, resets)
    return rep


async def _finish(ep: _Episode, session: zenoh.Session, rt: Runtime) -> EpisodeResult:
    end = await _health(session, rt)
    o = ep.last
    if o is None or ep.started_ns is None or ep.first_tick_wall is None:
        raise HommiError(f"episode {ep.episode} ended before its first tick")
    errs = ep.errors_mm
    if ep.recorder is not None:
        await asyncio.to_thread(_stop_recorder, ep.recorder)
    return EpisodeResult(
        episode=ep.episode,
        seed=ep.seed,
        success=ep.success_ns is not None,
        time_to_success_s=None if ep.success_ns is None else round((ep.success_ns - ep.started_ns) / 1e9, 3),
        sim_s=round((o.capture_ns - ep.started_ns) / 1e9, 3),
        wall_s=round(time.monotonic() - ep.first_tick_wall, 3),
        collisions=o.collisions,
        collision_steps=o.collision_steps,
        tracking_mm_p50=round(float(np.percentile(errs, 50)), 3) if errs else None,
        tracking_mm_p95=round(float(np.percentile(errs, 95)), 3) if errs else None,
        tracking_mm_max=round(float(np.max(errs)), 3) if errs else None,
        tracking_samples=len(errs),
        counters={svc: _diff(ep.base.get(svc), end.get(svc), names) for svc, names in COUNTERS.items()},
        detail={k: round(v, 4) for k, v in o.detail.items()},
        mcap=str(ep.mcap) if ep.mcap is not None else None,
    )


# --------------------------------------------------------------------------------------------- entry point


def evaluate(spec: EvalSpec) -> EvalReport:
    """Start the pipeline, run the episodes, stop everything, write the report files."""
    from evaluation.report import write_reports

    spec.out_dir.mkdir(parents=True, exist_ok=True)
    port = spec.port or _free_port()
    config = spec.out_dir / "deployment.yaml"
    config.write_text(yaml.safe_dump(deployment(spec, port), sort_keys=False))
    launcher = Launcher(str(config), list(SERVICES), list(spec.sets), service_env(), log_dir=spec.out_dir / "logs")
    t_launch = time.monotonic()
    try:
        launcher.start()
        report = asyncio.run(_run(spec, config, launcher, t_launch))
    finally:
        codes = launcher.shutdown()
    crashed = {n: c for n, c in codes.items() if c not in (0, -signal.SIGTERM, -signal.SIGKILL)}
    report.aggregate["exit_codes"] = codes
    if crashed:
        report.aggregate["crashed"] = crashed
    report.files = write_reports(report, spec.out_dir)
    return report


async def _run(spec: EvalSpec, config: Path, launcher: Launcher, t_launch: float) -> EvalReport:
    z = ZenohConfig(mode="client", connect=read_yaml(config)["common"]["zenoh"]["connect"])
    session = await open_session(z)
    try:
        task = asyncio.create_task(run_episodes(spec, config, session, t_launch))
        while not task.done():
            launcher.poll_crashes()
            if launcher.crashed:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
                raise HommiError(f"a service exited during the evaluation: {launcher.crashed} (logs in {spec.out_dir})")
            await asyncio.wait({task}, timeout=0.5)
        return task.result()
    finally:
        session.close()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])
