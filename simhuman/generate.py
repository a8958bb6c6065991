"""N seeded simulated-human demonstrations of a task in one session folder (the iPhone export layout).

Per demonstration ``i``: seed ``seed0 + i`` lays the scene out exactly as the robot sim does for that seed
(``scene.randomize`` with ``np.random.default_rng(seed)``), the operator alternates between the paper's two
heights, the task's expert plan is built from the scene's initial state with the person as the plan's base,
and ``record.record_demo`` writes the three phones. Both grippers' calibration recordings are written once per
session first. Every demonstration, failed or not, gets a row in ``<out>/simhuman_manifest.jsonl`` (seed,
operator height, success with the predicate's numbers, clocks, files, timing); re-running skips the seeds the
manifest already lists with all their files present.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field
from tqdm import tqdm

from common.geometry import T_to_pose7, make_T
from hommi.data import conventions as cv
from simhuman.motion import OPERATOR_HEIGHTS_M, Operator, PlanSamples, human_motion, upsample
from simhuman.record import DemoResult, RecordConfig, record_calibration, record_demo, session_start
from simhuman.rig import GRIPPERS
from simhuman.world import PHYSICS_DT_S, World

MANIFEST = "simhuman_manifest.jsonl"


#: The start hands (in the body = plan base frame): at the robot's "reach" TCP positions (services/sim/config.py
#: ``REACH_POSE_DEG``, the task scenes' start and the WBC's nominal posture; tests/demos/test_generate.py checks
#: them against the sim), fingers open sideways, approach tilted 35 deg forward from vertical, and both grippers
#: held upright with the phone on top, as operators hold them (and as the ingest's flipped-hands check expects):
#: that is the robot's right-hand reach orientation, for both hands. The robot's left arm in REACH_POSE_DEG is
#: rolled 180 deg about its approach axis from this (its wrist camera underneath); a policy trained on these
#: demonstrations is evaluated with the robot's left wrist rolled to match (left_arm_6 = 93.7 - 180 deg).
UPRIGHT_R = ((0.0, 0.819152, -0.573576), (-1.0, 0.0, 0.0), (0.0, 0.573576, 0.819152))


class StartPosture(BaseModel):
    """Where the person holds the grippers at the start, in the body (plan base) frame (the plan's TCP
    orientations derive from it)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    left_m: tuple[float, float, float] = Field(default=(0.62, 0.16, 0.85))
    right_m: tuple[float, float, float] = Field(default=(0.62, -0.16, 0.85))
    R_left: tuple[tuple[float, float, float], ...] = Field(default=UPRIGHT_R, description="rotation, rows")
    R_right: tuple[tuple[float, float, float], ...] = Field(default=UPRIGHT_R, description="rotation, rows")
    opening_m: float = Field(default=0.085, ge=0, le=0.12)

    def tcp(self, side: str) -> np.ndarray:
        """Our TCP in the body frame (re-orthonormalised)."""
        R = np.asarray(self.R_left if side == "left" else self.R_right, dtype=np.float64)
        u, _, vt = np.linalg.svd(R)
        return make_T(u @ vt, np.array(self.left_m if side == "left" else self.right_m))


class GenerateConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    scene: str = Field(default="laundry", description="task scene (tasks.TASKS)")
    n: int = Field(default=50, ge=1, le=100000, description="number of demonstrations")
    seed0: int = Field(default=0, ge=0, description="seed of the first demonstration")
    operator_heights_m: tuple[float, ...] = Field(default=OPERATOR_HEIGHTS_M, min_length=1)
    workers: int = Field(default=1, ge=1, le=64, description="processes (one MuJoCo world each)")
    start: StartPosture = Field(default_factory=StartPosture)
    record: RecordConfig = Field(default_factory=RecordConfig)


# ------------------------------------------------------------------------------------------ the plan


def sample_plan(plan: Any, t_s: np.ndarray, t0_s: float) -> PlanSamples:
    """A ``tasks.plan.HandEyePlan`` (times from ``plan.t0_ns``) on the grid ``t_s`` (recording time; the plan
    starts at ``t0_s``): its actions (``common.action_layout``) and its virtual base."""
    from common import action_layout as al
    from tasks.plan import min_jerk

    t_ns = np.round((t_s - t0_s) * 1e9).astype(np.int64) + plan.t0_ns
    a = plan.sample(t_ns)
    T_l, T_r, look, w = al.unpack(a)
    ks = plan.keyframes
    ts = np.array([k.t_s for k in ks])
    tp = (t_ns - plan.t0_ns) / 1e9
    base = np.empty((t_s.size, 3))
    seg = np.clip(np.searchsorted(ts, tp, side="left"), 1, len(ks) - 1) if len(ks) > 1 else np.zeros(t_s.size, int)
    for i in range(t_s.size):
        if len(ks) == 1 or tp[i] <= ts[0]:
            b = ks[0].base
        elif tp[i] >= ts[-1]:
            b = ks[-1].base
        else:
            ka, kb = ks[seg[i] - 1], ks[seg[i]]
            s = float(min_jerk(np.array((tp[i] - ka.t_s) / max(kb.t_s - ka.t_s, 1e-9))))
            b = ka.base.interp(kb.base, s)
        base[i] = (b.x, b.y, b.yaw)
    phase = [plan.phase_at(int(x)) for x in t_ns]
    return PlanSamples(t_s, base, T_l, T_r, look, np.clip(w, 0.0, None), phase)


def initial_state(scene_state: Any, base: tuple[float, float, float], start: StartPosture, head: np.ndarray) -> Any:
    """The plan's initial ``SceneState``: the scene's objects, the person's body as the base, the start hands and
    the cap camera's pose as the head (its forward axis is what the plan's first gaze point extends)."""
    from tasks.scene_state import ROBOT_BASE, ROBOT_HEAD, ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, SceneState

    x, y, yaw = base
    T_base = make_T(
        np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1.0]]),
        np.array([x, y, 0.0]),
    )
    poses = dict(scene_state.poses)
    poses[ROBOT_BASE] = T_to_pose7(T_base)
    poses[ROBOT_TCP_LEFT] = T_to_pose7(T_base @ start.tcp("left"))
    poses[ROBOT_TCP_RIGHT] = T_to_pose7(T_base @ start.tcp("right"))
    poses[ROBOT_HEAD] = T_to_pose7(head)
    return SceneState(poses, dict(scene_state.joints), dict(scene_state.speeds))


#: The person's head pitch at the start (deg, down), on top of the cap's: the robot starts looking down too.
START_HEAD_PITCH_DEG = 20.0
#: The plan and the person's motion are computed on this grid, then interpolated to the physics steps.
MOTION_HZ = 100.0


def motion_on_grid(plan: Any, duration_s: float, op: Operator, rc: RecordConfig, rng: np.random.Generator) -> Any:
    """The person's motion for the whole recording on the physics grid (plan starts at ``rc.lead_in_s``)."""
    tc = np.arange(math.ceil(duration_s * MOTION_HZ) + 1) / MOTION_HZ
    samples = sample_plan(plan, tc, rc.lead_in_s)
    coarse = human_motion(samples, op, rc.cap, rc.motion, rng)
    tf = np.arange(round(tc[-1] / PHYSICS_DT_S) + 1) * PHYSICS_DT_S
    return upsample(coarse, tf)


# ------------------------------------------------------------------------------------------ workers


@dataclass
class _Worker:
    world: World
    task: Any
    cfg: GenerateConfig


_W: _Worker | None = None
SceneFactory = Callable[[str], Any]


def _default_scene(name: str) -> Any:
    from simscene import make_scene  # the task scenes shared with the robot sim

    return make_scene(name)


def _init(cfg: GenerateConfig, scene_factory: SceneFactory) -> None:
    global _W
    from tasks import get_task

    os.environ.setdefault("MUJOCO_GL", "egl")
    scene = scene_factory(cfg.scene)
    r = cfg.record
    _W = _Worker(World.build(scene, r.gripper, r.cap, r.sizes), get_task(cfg.scene), cfg)


def _head_pose(base: tuple[float, float, float], op: Operator, cfg: GenerateConfig) -> np.ndarray:
    """The head at the start as the plan reads a head pose (``RobotState.head_pose`` axes: x forward along the
    cap camera's optical axis, z up): looking ahead at the floor in front of the task (head pitched
    ``START_HEAD_PITCH_DEG`` plus the cap's own pitch), so the plan's first gaze point is 1 m along that axis."""
    from simhuman.rig import rot_y

    x, y, yaw = base
    Rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1.0]])
    T_body = make_T(Rz, np.array([x, y, 0.0]))
    T_neck = T_body @ make_T(rot_y(START_HEAD_PITCH_DEG), np.array([cfg.record.motion.stand_forward_m, 0.0, op.neck_z]))
    return cv.head_camera_to_head_link(T_neck @ cfg.record.cap.T_head_C())


def run_one(index: int, out: str, calibration_names: dict[str, str]) -> DemoResult:
    """Demonstration ``index`` of the session (in a worker: ``_init`` built its world)."""
    import mujoco

    if _W is None:
        raise RuntimeError("worker not initialised")
    w, task, cfg = _W.world, _W.task, _W.cfg
    seed = cfg.seed0 + index
    op = Operator(height_m=cfg.operator_heights_m[index % len(cfg.operator_heights_m)])
    mujoco.mj_resetData(w.model, w.data)
    sp = w.scene.randomize(w.model, w.data, np.random.default_rng(seed))
    base = (float(sp.x), float(sp.y), float(sp.yaw))
    rng = np.random.default_rng([seed, 1])
    rc = cfg.record
    head0 = _head_pose(base, op, cfg)
    w.forward()
    st0 = initial_state(w.scene.state(w.model, w.data), base, cfg.start, head0)
    plan = task.expert_plan(st0, round(rc.lead_in_s * 1e9))
    plan.t0_ns = 0  # recording time starts at 0; the plan starts at lead_in_s
    duration = rc.lead_in_s + plan.duration_s + rc.settle_s
    motion = motion_on_grid(plan, duration, op, rc, rng)
    for side, T in (("left", motion.T_left[0]), ("right", motion.T_right[0])):
        w.hold_fingers(side, cfg.start.opening_m)
        w.place_gripper(side, T)
    w.forward()
    from hommi.data.iphone.layout import RecordingName

    start = session_start(index + 1)
    name = RecordingName.make(start, 10000 + (seed * 7919) % 90000, rc.session, "demonstration", "head")

    def judge() -> Any:
        return task.success(w.scene.state(w.model, w.data))

    res = record_demo(
        w,
        motion,
        root=Path(out),
        name=name,
        start=start,
        seed=seed,
        task=cfg.scene,
        operator=op,
        plan_s=plan.duration_s,
        judge=judge,
        cfg=rc,
        calibration_names=calibration_names,
        rng=rng,
    )
    return res


def run_calibration(out: str) -> dict[str, str]:
    if _W is None:
        raise RuntimeError("worker not initialised")
    import mujoco

    w, cfg = _W.world, _W.cfg
    names = {}
    for k, side in enumerate(GRIPPERS):
        mujoco.mj_resetData(w.model, w.data)
        names[side], _ = record_calibration(
            w,
            side,
            root=Path(out),
            start=session_start(0),
            rand=12000 + k,
            cfg=cfg.record,
            rng=np.random.default_rng([cfg.seed0, 99, k]),
        )
    return names


# ------------------------------------------------------------------------------------------ session


def read_manifest(out: Path) -> dict[int, dict]:
    p = out / MANIFEST
    rows: dict[int, dict] = {}
    if p.exists():
        for line in p.read_text().splitlines():
            if line.strip():
                r = json.loads(line)
                if all(Path(f).exists() for f in r.get("files", {}).values()):
                    rows[int(r["seed"])] = r
    return rows


def generate(
    cfg: GenerateConfig,
    out: str | Path,
    *,
    progress: bool = True,
    scene_factory: SceneFactory | None = None,
) -> Iterator[dict]:
    """Write the session; yields each new manifest row as its demonstration finishes (in seed order)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    factory = scene_factory or _default_scene
    done = read_manifest(out)
    cal_file = out / "simhuman_calibration.json"
    todo = [i for i in range(cfg.n) if cfg.seed0 + i not in done]
    bar = tqdm(total=cfg.n, initial=cfg.n - len(todo), desc=f"demos {cfg.scene}", unit="demo", disable=not progress)
    ok = sum(bool(r["success"]) for r in done.values())
    _init(cfg, factory)
    try:
        if cal_file.exists():
            cal = json.loads(cal_file.read_text())
        else:
            cal = run_calibration(str(out))
            cal_file.write_text(json.dumps(cal))
        results: Iterator[DemoResult]
        if cfg.workers > 1 and len(todo) > 1:
            ctx = mp.get_context("spawn")
            pool = ProcessPoolExecutor(cfg.workers, mp_context=ctx, initializer=_init, initargs=(cfg, factory))
            results = pool.map(run_one, todo, [str(out)] * len(todo), [cal] * len(todo))
        else:
            pool = None
            results = (run_one(i, str(out), cal) for i in todo)
        with (out / MANIFEST).open("a") as mf:
            for r in results:
                row = r.row()
                mf.write(json.dumps(row) + "\n")
                mf.flush()
                ok += bool(r.success)
                bar.update(1)
                bar.set_postfix(success=f"{ok}/{bar.n}", last=f"{r.duration_s:.0f}s in {r.wall_s:.0f}s")
                yield row
        if pool is not None:
            pool.shutdown()
    finally:
        bar.close()
        if _W is not None:
            _W.world.close()


__all__ = ["MANIFEST", "GenerateConfig", "StartPosture", "generate", "initial_state", "read_manifest", "sample_plan"]
