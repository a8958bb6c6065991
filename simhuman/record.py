"""Record one simulated demonstration (three phones) or a gripper-calibration recording, in the iPhone layout.

One demonstration: the scene laid out from the seed, the task's expert plan from the scene's initial state with
the person's body as the plan's base, the person's motion (``motion``), then the physics at 500 Hz with the
grippers and the cap placed at every step. Each phone captures at its own frame times (``arkit``: start delay,
60 Hz with jitter) and writes, through the shared ``RecordingWriter``: its main video (rendered at
``CameraSizes``), the LiDAR-like depth (256x192 z-depth from the main camera's viewpoint, float16, with noise),
the ultrawide video at 10 Hz (the grippers' shows the finger tags), and its pose with ARKit tracking error in
the ARKit world (``conventions.ours_to_arkit_world``), stamped with its own clock. The success predicate of the
task is evaluated on the final physical state and stored, with the seed, the operator and the clocks, in every
phone's JSON (key ``simulation``); a failed demonstration is written and labelled like any other.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common.geometry import make_T, quat_to_mat
from hommi.data import conventions as cv
from hommi.data.iphone.layout import SIMULATION_KEY, RecordingName
from hommi.data.iphone.writer import RecordingWriter
from simhuman import mjcf
from simhuman.arkit import ClockModel, TrackingError, apply_error, draw_clocks, frame_times, tracking_error
from simhuman.motion import HumanMotion, MotionConfig, Operator
from simhuman.rig import CameraSizes, CapRig, GripperRig
from simhuman.world import PHYSICS_DT_S, World

SIDES = ("left", "right", "head")
#: Key of the simulation's own metadata in every phone's JSON (the app keeps unknown keys; so does the reader).
SIM_KEY = SIMULATION_KEY


class RecordConfig(BaseModel):
    """Everything about how a demonstration is recorded (the task and the seed come separately)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    sizes: CameraSizes = Field(default_factory=CameraSizes)
    gripper: GripperRig = Field(default_factory=GripperRig)
    cap: CapRig = Field(default_factory=CapRig)
    motion: MotionConfig = Field(default_factory=MotionConfig)
    tracking: TrackingError = Field(default_factory=TrackingError)
    clocks: ClockModel = Field(default_factory=ClockModel)
    depth_noise_std_m: float = Field(default=0.003, ge=0, le=0.05, description="LiDAR depth noise (m)")
    depth_max_m: float = Field(default=5.0, gt=0.5, le=20, description="beyond this the LiDAR reads 0")
    ultrawide_every: int = Field(default=6, ge=1, le=60, description="ultrawide frame every n ARFrames (10 Hz)")
    lead_in_s: float = Field(default=2.0, ge=0, le=10, description="recording before the task starts (sync sway)")
    settle_s: float = Field(default=1.5, ge=0, le=10, description="recording after the plan ends")
    calibration_s: float = Field(default=4.0, gt=1, le=30, description="gripper-calibration recording length")
    depth_on: Literal["head", "all"] = Field(
        default="head",
        description="phones that record LiDAR depth: 'all' as the app does, 'head' (the default) only the cap "
        "phone, the one HoMMI uses; the gripper phones then say hasDepth false. Depth is 5.9 MB/s per phone, "
        "so 'all' triples a session's size",
    )
    crf: int = Field(default=23, ge=0, le=51, description="H.264 quality (x264 CRF)")
    preset: str = Field(
        default="superfast", description="x264 preset (superfast: 2.7 ms per 640x480 frame here, veryfast 4.3)"
    )
    session: str = Field(default="simhuman", pattern=r"^[A-Za-z0-9-]+$", description="session name (no '_')")


@dataclass
class DemoResult:
    """What one demonstration was and how it ended (the manifest's row)."""

    prefix: str
    seed: int
    task: str
    operator_height_m: float
    success: bool
    detail: dict[str, float]
    duration_s: float
    plan_s: float
    clocks: dict[str, dict[str, float]]
    files: dict[str, str]
    wall_s: float = 0.0
    cpu_s: float = 0.0
    frames: dict[str, int] = field(default_factory=dict)
    timing_s: dict[str, float] = field(default_factory=dict)  # wall time per stage: physics, render, write

    def row(self) -> dict[str, Any]:
        return {
            "prefix": self.prefix,
            "seed": self.seed,
            "task": self.task,
            "operator_height_m": self.operator_height_m,
            "success": self.success,
            "detail": self.detail,
            "duration_s": round(self.duration_s, 3),
            "plan_s": round(self.plan_s, 3),
            "clocks": self.clocks,
            "files": self.files,
            "frames": self.frames,
            "wall_s": round(self.wall_s, 2),
            "cpu_s": round(self.cpu_s, 2),
            "timing_s": {k: round(v, 2) for k, v in self.timing_s.items()},
        }


def _ns(t: float) -> int:
    return round(t * 1e9)


# ----------------------------------------------------------------------------------------------- capture


@dataclass
class Truth:
    """What the simulation knows per phone at its frame times (tests compare the ingest with it): true time from
    the recording start (s), the main camera's true pose (ARKit axes, our world), the true opening (m)."""

    t: dict[str, list[float]] = field(default_factory=dict)
    T_O_I: dict[str, list[np.ndarray]] = field(default_factory=dict)
    opening: dict[str, list[float]] = field(default_factory=dict)

    def add(self, side: str, t: float, T: np.ndarray, opening: float) -> None:
        self.t.setdefault(side, []).append(t)
        self.T_O_I.setdefault(side, []).append(T.copy())
        self.opening.setdefault(side, []).append(opening)

    def arrays(self, side: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return np.array(self.t[side]), np.stack(self.T_O_I[side]), np.array(self.opening[side])


class _Phone:
    """One phone's frame schedule, tracking error and writer."""

    def __init__(
        self,
        side: str,
        writer: RecordingWriter,
        times: np.ndarray,
        err: tuple[np.ndarray, np.ndarray],
        uw_every: int,
    ) -> None:
        self.side = side
        self.writer = writer
        self.times = times
        self.steps = np.round(times / PHYSICS_DT_S).astype(np.int64)
        self.dp, self.dr = err
        self.i = 0
        self.uw_every = uw_every

    @property
    def next_step(self) -> int | None:
        return int(self.steps[self.i]) if self.i < self.steps.size else None


def _depth(world: World, camera: str, cfg: RecordConfig, rng: np.random.Generator) -> np.ndarray:
    d = world.render_depth(camera, cfg.sizes.depth)
    if cfg.depth_noise_std_m > 0:
        d = d + rng.normal(0.0, cfg.depth_noise_std_m, d.shape).astype(np.float32)
    d[(d > cfg.depth_max_m) | (d < 0)] = 0.0
    return d.astype(np.float16)


def capture(
    world: World,
    phone: _Phone,
    t_abs0: float,
    cfg: RecordConfig,
    rng: np.random.Generator,
    timing: dict[str, float],
    truth: Truth | None = None,
) -> None:
    """The phone's ARFrame now: render its cameras and write them with its reported pose (call after
    ``world.forward()`` at the capture step, so bodies and cameras are where the physics put them)."""
    side = phone.side
    i = phone.i
    t0 = time.perf_counter()
    if side == "head":
        T_O_I = _pose(world, "head")
        rgb = world.render_rgb(mjcf.HEAD_CAMERA, cfg.sizes.head_main)
        depth = _depth(world, mjcf.HEAD_CAMERA, cfg, rng)
        uw = world.render_rgb(mjcf.HEAD_ULTRAWIDE, cfg.sizes.ultrawide) if i % phone.uw_every == 0 else None
    else:
        T_O_I = _pose(world, side)
        rgb = world.render_rgb(mjcf.main_camera(side), cfg.sizes.wrist_main)
        depth = _depth(world, mjcf.main_camera(side), cfg, rng) if cfg.depth_on == "all" else None
        uw = world.render_rgb(mjcf.ultrawide_camera(side), cfg.sizes.ultrawide) if i % phone.uw_every == 0 else None
    t1 = time.perf_counter()
    T_rep = apply_error(T_O_I[None], phone.dp[i : i + 1], phone.dr[i : i + 1])[0]
    phone.writer.add_frame(
        t_abs0 + float(phone.times[i]), cv.ours_to_arkit_world(T_rep), rgb=rgb, ultrawide=uw, depth=depth
    )
    timing["render"] += t1 - t0
    timing["write"] += time.perf_counter() - t1
    if truth is not None:
        truth.add(side, float(phone.times[i]), T_O_I, world.opening(side) if side != "head" else float("nan"))
    phone.i += 1


def _pose(world: World, side: str) -> np.ndarray:
    """A phone's true main-camera pose (ARKit camera axes, our world) from the simulation now."""
    d = world.data
    if side == "head":
        m = world.cap_mocap
        return make_T(quat_to_mat(d.mocap_quat[m]), d.mocap_pos[m].copy())
    return world.gripper_pose(side) @ world.rig.T_P_I()


# ------------------------------------------------------------------------------------------- recording


def record_demo(
    world: World,
    motion: HumanMotion,
    *,
    root: Path,
    name: RecordingName,
    start: datetime,
    seed: int,
    task: str,
    operator: Operator,
    plan_s: float,
    judge: Any,
    cfg: RecordConfig,
    calibration_names: dict[str, str],
    rng: np.random.Generator,
    on_frame: Any = None,
    truth: Truth | None = None,
) -> DemoResult:
    """Run the physics along ``motion`` and write the three phones' recordings (``judge()`` -> Verdict at the
    end). ``motion`` is sampled on the physics grid from t = 0."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    duration = float(motion.t[-1])
    clocks = draw_clocks(rng, SIDES, cfg.clocks)
    K_uw = cfg.gripper.K_ultrawide(cfg.sizes.ultrawide)
    phones: list[_Phone] = []
    for k, side in enumerate(SIDES):
        c = clocks[side]
        times = frame_times(rng, c.start_delay_s, duration, cfg.clocks, PHYSICS_DT_S)
        size = cfg.sizes.head_main if side == "head" else cfg.sizes.wrist_main
        w = RecordingWriter(
            root,
            RecordingName(name.time, name.rand, name.session, name.kind, side),  # type: ignore[arg-type]
            K_main=cfg.gripper.K_main(size),
            K_ultrawide=K_uw,
            main_size=size,
            ultrawide_size=cfg.sizes.ultrawide,
            sides_present=list(SIDES),
            gripper_calibration_run_name=calibration_names.get(side, ""),
            clock_offset_s=c.offset_s,
            arkit_clock_origin_s=3000.0 + 1000.0 * k + float(rng.uniform(0, 500)),
            crf=cfg.crf,
            preset=cfg.preset,
            is_voice_host=side == "head",
            extra=None if side == "head" or cfg.depth_on == "all" else {"hasDepth": False},
        )
        phones.append(_Phone(side, w, times, tracking_error(rng, times, cfg.tracking), cfg.ultrawide_every))
    t_abs0 = start.timestamp()
    world.forward()
    n_steps = motion.t.size
    timing = {"physics": 0.0, "render": 0.0, "write": 0.0}
    lead = round(mjcf.HAND_TIMECONST_S / PHYSICS_DT_S)  # the weld lags its target by about its time constant
    try:
        for k in range(n_steps):
            tp = time.perf_counter()
            kk = min(k + lead, n_steps - 1)
            for side, T in (("left", motion.T_left[kk]), ("right", motion.T_right[kk])):
                world.set_gripper(side, T, float(motion.widths[k, 0 if side == "left" else 1]))
            world.set_cap(motion.T_cap_I[k])
            if k > 0:
                world.step()
            else:
                world.forward()
            due = [ph for ph in phones if ph.next_step == k]
            if due and k > 0:
                world.forward()
            timing["physics"] += time.perf_counter() - tp
            for ph in due:
                capture(world, ph, t_abs0, cfg, rng, timing, truth)
            if on_frame is not None and k % 30 == 0:
                on_frame(k / max(1, n_steps - 1))
        verdict = judge()
    except BaseException:
        for ph in phones:
            ph.writer.close()
        raise
    sim_meta = {
        "generator": "simhuman",
        "task": task,
        "seed": seed,
        "operatorHeightM": operator.height_m,
        "success": bool(verdict.success),
        "successDetail": {k: float(v) for k, v in verdict.detail.items()},
        "planDurationS": plan_s,
        "clockOffsetS": {s: c.offset_s for s, c in clocks.items()},
        "startDelayS": {s: c.start_delay_s for s, c in clocks.items()},
        "trackingError": cfg.tracking.model_dump(),
        "mount": cfg.gripper.mount,
    }
    files = {}
    tw = time.perf_counter()
    for ph in phones:
        ph.writer.meta[SIM_KEY] = sim_meta
        files[ph.side] = str(ph.writer.close())
    timing["write"] += time.perf_counter() - tw
    return DemoResult(
        prefix=name.prefix,
        seed=seed,
        task=task,
        operator_height_m=operator.height_m,
        success=bool(verdict.success),
        detail={k: float(v) for k, v in verdict.detail.items()},
        duration_s=duration,
        plan_s=plan_s,
        clocks={s: {"offset_s": c.offset_s, "start_delay_s": c.start_delay_s} for s, c in clocks.items()},
        files=files,
        wall_s=time.perf_counter() - wall0,
        cpu_s=time.process_time() - cpu0,
        frames={ph.side: ph.i for ph in phones},
        timing_s=timing,
    )


def record_calibration(
    world: World,
    side: str,
    *,
    root: Path,
    start: datetime,
    rand: int,
    cfg: RecordConfig,
    rng: np.random.Generator,
) -> tuple[str, Path]:
    """A gripper-calibration recording (ultrawide video + JSON, as the app keeps): the gripper held still in
    front of the body, its fingers swept closed -> open -> closed twice at a person's pace."""
    name = RecordingName.make(start, rand, cfg.session, "grippercalibration", side)  # type: ignore[arg-type]
    offset = float(np.clip(rng.normal(0.0, cfg.clocks.offset_std_s), -cfg.clocks.max_offset_s, cfg.clocks.max_offset_s))
    w = RecordingWriter(
        root,
        name,
        K_main=cfg.gripper.K_main(cfg.sizes.wrist_main),
        K_ultrawide=cfg.gripper.K_ultrawide(cfg.sizes.ultrawide),
        main_size=cfg.sizes.wrist_main,
        ultrawide_size=cfg.sizes.ultrawide,
        clock_offset_s=offset,
        crf=cfg.crf,
        preset=cfg.preset,
    )
    # held in front, pointing 50 deg down, fingers across (TCP x to the right), far from any furniture
    a = np.deg2rad(50.0)
    z = -np.array([np.cos(a), 0.0, -np.sin(a)])  # our TCP's approach is -z
    x = np.array([0.0, -1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = (0.45, 3.0 if side == "left" else -3.0, 1.0)
    times = frame_times(rng, 0.0, cfg.calibration_s, cfg.clocks, PHYSICS_DT_S)
    steps = np.round(times / PHYSICS_DT_S).astype(np.int64)
    n = int(steps[-1]) + 1
    tt = np.arange(n) * PHYSICS_DT_S
    opening = cfg.gripper.max_opening_m * 0.5 * (1.0 - np.cos(2 * np.pi * 2.0 * tt / cfg.calibration_s))
    world.hold_fingers(side, 0.0)
    world.place_gripper(side, T)
    world.set_gripper(side, T, 0.0)
    world.forward()
    i = 0
    t_abs0 = start.timestamp()
    for k in range(n):
        world.set_gripper(side, T, float(opening[k]))
        world.step()
        while i < steps.size and steps[i] == k:
            uw = None
            if i % cfg.ultrawide_every == 0:
                uw = world.render_rgb(mjcf.ultrawide_camera(side), cfg.sizes.ultrawide)
            w.add_frame(t_abs0 + float(times[i]), ultrawide=uw)
            i += 1
    return name.name, w.close()


def session_start(index: int, base: datetime | None = None) -> datetime:
    """Deterministic wall-clock start of demonstration ``index`` of a session (one every 2 minutes)."""
    b = base or datetime(2026, 5, 1, 9, 0, 0, tzinfo=UTC)
    return b + timedelta(seconds=120 * index)


__all__ = [
    "SIDES",
    "SIM_KEY",
    "DemoResult",
    "RecordConfig",
    "Truth",
    "record_calibration",
    "record_demo",
    "session_start",
]
