"""The session ingest: an iPhUMI export folder (or a robot run's MCAP) -> episodes appended to a dataset.

- Discovery, then per demonstration: plan (``human.plan_demonstration``) in the process pool, then its frames in
  chunks (``frames.render_chunk``) in the pool, appended in order by the one ``DatasetWriter`` in this process.
- Idempotent and resumable: an episode already in the dataset with the same ``EpisodeMeta.ingest_fingerprint`` (inputs'
  names, sizes, mtimes, JSON contents, and the config) is skipped; with another fingerprint it is re-ingested and
  replaces the old one atomically (``DatasetWriter.open_episode(replace=True)``; the same name and position), or,
  with ``replace_changed=False``, reported as stale and left as it is. A changed demonstration that QA now rejects
  is removed from the dataset (the dataset follows its inputs and config); one that fails with an input error is
  left as it was (and reported). Each written episode is committed on its own (directory datasets), so a killed
  ingest leaves every finished episode and nothing of the one in progress.
- Never writes into the source folder.
- The pointmaps' Blosc level is the dataset's (``IngestConfig.pointmap_clevel``, ``resolve_pointmap_clevel``):
  unset, an existing dataset's own; a level other than its own fails before any work. It is not in the
  fingerprint (one dataset holds one level, and it is lossless), so it never makes an episode re-ingest.
- Rejected (QA) and failed (input error) demonstrations are listed in the result and the report with reasons.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import os
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import forkserver
from pathlib import Path
from typing import Literal

import numpy as np
from tqdm import tqdm

from hommi.data import conventions as cv
from hommi.data.episode import DatasetError, EpisodeMeta, Steps
from hommi.data.frame_codec import POINTMAP_CLEVEL, ImageCodec, pointmap_codec
from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.frames import (
    Assembler,
    Frames,
    FrameTask,
    TaskResult,
    distinct_sources,
    frame_tasks,
    render_task,
    select,
    speculative_runs,
)
from hommi.data.ingest.human import (
    CAMERAS,
    EpisodePlan,
    StreamPlan,
    demo_inputs,
    input_fingerprint,
    plan_demonstration,
)
from hommi.data.input_error import InputError
from hommi.data.iphone import video
from hommi.data.iphone.discover import Demonstration, discover
from hommi.data.iphone.layout import SIMULATION_KEY, recording_files
from hommi.data.store import (
    RGB_PREFIX,
    Dataset,
    DatasetWriter,
    dataset_frame_codecs,
    dataset_pointmap_codec,
    describe_codec,
    is_zip,
    read_json_attrs,
)

log = logging.getLogger("hommi.data.ingest")

Status = Literal["written", "replaced", "skipped", "rejected", "error", "stale"]
CHANGED = "its inputs or the config changed since it was written: re-ingested, replacing it"
KEPT = "the episode already in the dataset (from older inputs or config) was kept"
REMOVED = "the episode already in the dataset (from older inputs or config) was removed"
MAX_CHUNK_S = 10.0  # a task never holds more frames of one camera than this many seconds (bounded memory)


@dataclass
class EpisodeResult:
    name: str
    status: Status
    reasons: list[str] = field(default_factory=list)
    plan: EpisodePlan | None = None
    steps: int = 0
    seconds: float = 0.0
    cpu_s: dict[str, float] = field(default_factory=dict)  # process CPU seconds per stage (``write_plan``)


@dataclass
class SessionResult:
    source: str
    dataset: str
    episodes: list[EpisodeResult]
    ignored: list[str]
    wall_s: float = 0.0

    def count(self, status: Status) -> int:
        return sum(1 for e in self.episodes if e.status == status)

    @property
    def ok(self) -> bool:
        return not any(e.status in ("error", "stale") for e in self.episodes)


def _workers(cfg: IngestConfig) -> int:
    return cfg.workers or os.cpu_count() or 1


def _threads(cfg: IngestConfig) -> int:
    return cfg.decode_threads or max(1, (os.cpu_count() or 1) // _workers(cfg))


def existing_episodes(out: Path) -> dict[str, str]:
    """name -> ingest fingerprint of the episodes already committed in ``out`` ('' for other writers')."""
    if not out.exists() or not int(read_json_attrs(out).get("n_episodes", 0)):
        return {}  # no dataset yet, or every episode was removed
    ds = Dataset(out)
    return {e.meta.name: e.meta.ingest_fingerprint for e in ds.episodes}


def resolve_pointmap_clevel(out: Path, cfg: IngestConfig) -> IngestConfig:
    """``cfg`` with the pointmap level the dataset ``out`` is written with: an existing dataset's own (the
    config's, when set, must equal it: a ``DatasetError`` otherwise), else the config's or ``POINTMAP_CLEVEL``."""
    have = dataset_pointmap_codec(out)
    if have is None:
        return cfg.model_copy(update={"pointmap_clevel": cfg.pointmap_clevel or POINTMAP_CLEVEL})
    own = have.get("clevel")
    level = cfg.pointmap_clevel or own
    if not isinstance(level, int) or not 1 <= level <= 9 or dict(pointmap_codec(level).get_config()) != have:
        asked = f"pointmap_clevel {cfg.pointmap_clevel}" if cfg.pointmap_clevel else "Blosc zstd (bitshuffle)"
        raise DatasetError(
            f"dataset {str(out)!r} stores its pointmaps as {describe_codec(have)}, the ingest was asked for "
            f"{asked}: a dataset has one pointmap codec (leave pointmap_clevel unset to use the dataset's, or "
            "ingest into a new dataset)"
        )
    return cfg.model_copy(update={"pointmap_clevel": level})


def check_image_codec(out: Path, cfg: IngestConfig) -> None:
    """Before any work: the RGB codec asked for (``cfg.image_codec``, JPEG q95 or JPEG-XL) must be the one the
    existing dataset ``out`` stores its RGB with (one zarr array has one codec). Without this check a mismatch
    failed only after every frame was encoded (workers) or the dataset's codec was used instead (writer)."""
    want = dict(ImageCodec(cfg.image_codec).make().get_config())
    have = dataset_frame_codecs(out, RGB_PREFIX)
    other = {k: c for k, c in have.items() if c != want}
    if other:
        key, codec = next(iter(other.items()))
        raise DatasetError(
            f"dataset {str(out)!r} stores its RGB as {describe_codec(codec)} ({key}"
            f"{f' and {len(other) - 1} more' if len(other) > 1 else ''}), the ingest was asked for image_codec "
            f"{cfg.image_codec!r} ({describe_codec(want)}): a dataset has one RGB codec (set image_codec to the "
            "dataset's, or ingest into a new dataset)"
        )


def plan_steps(plan: EpisodePlan) -> Steps:
    """The plan's low-dim steps (no frames)."""
    return Steps(
        timestamps_ns=np.round(plan.t * 1e9).astype(np.int64),
        T_left=plan.T_left,
        T_right=plan.T_right,
        T_head_camera=plan.T_head_camera,
        widths=plan.widths,
        look_at=plan.look_at,
        T_head=cv.head_camera_to_head_link(plan.T_head_camera),
    )


def _slice(s: Steps, a: int, b: int, frames: dict[str, Frames], index: dict[str, np.ndarray]) -> Steps:
    rgb = {k.split("/", 1)[1]: v for k, v in frames.items() if k.startswith("rgb/")}
    pointmaps = {k.split("/", 1)[1]: v for k, v in frames.items() if k.startswith("pointmap/")}
    return Steps(
        timestamps_ns=s.timestamps_ns[a:b],
        T_left=s.T_left[a:b],
        T_right=s.T_right[a:b],
        T_head_camera=s.T_head_camera[a:b],
        widths=s.widths[a:b],
        look_at=None if s.look_at is None else s.look_at[a:b],
        T_head=None if s.T_head is None else s.T_head[a:b],
        rgb=rgb,  # type: ignore[arg-type]
        pointmaps=pointmaps,  # type: ignore[arg-type]
        frame_index=index,
    )


def meta_for(plan: EpisodePlan, cfg: IngestConfig, origin: str = "human") -> EpisodeMeta:
    """The episode's metadata; a simulated recording (its JSON's ``simulation`` block, ``simhuman``) is
    ``origin="sim"`` with its task, operator height and success label (a failed demonstration stays labelled)."""
    sim = plan.info.get(SIMULATION_KEY)
    labels: dict = {}
    if isinstance(sim, dict):
        origin = "sim"
        labels = {
            "task": str(sim.get("task", "")),
            "operator_height_m": _opt_float(sim.get("operatorHeightM")),
            "success": None if sim.get("success") is None else bool(sim["success"]),
        }
    return EpisodeMeta(
        name=plan.name,
        origin=origin,
        **({"task": "; ".join(plan.info.get("tasks", []))} | labels),
        source_files=tuple(plan.source_files),
        ingest_config=cfg.model_dump(mode="json"),
        ingest_fingerprint=plan.fingerprint,
        extra={
            "info": plan.info,
            "clock_offsets": [e.as_dict() for e in plan.clock],
            "qa": [v.as_dict() for v in plan.verdicts],
        },
    )


def _opt_float(v: object) -> float | None:
    return None if v is None else float(v)  # type: ignore[arg-type]


def _task_frames(cfg: IngestConfig) -> tuple[int, int]:
    """(frames per task, at most), from ``chunk_s`` and ``MAX_CHUNK_S``."""
    n = max(1, round(cfg.chunk_s * cfg.fps))
    return n, max(n, round(MAX_CHUNK_S * cfg.fps))


@dataclass
class Speculation:
    """Main-video tasks started while the episode's plan was still running (``speculate``): every frame of
    whole GOPs from each video's start (which of them the steps show is in the plan)."""

    videos: dict[str, video.VideoInfo]
    futures: list[tuple[FrameTask, Future]] = field(default_factory=list)

    def covered(self) -> dict[str, int]:
        """camera -> the video frames 0 .. n-1 these tasks produce."""
        out: dict[str, int] = {}
        for t, _ in self.futures:
            out[t.camera] = max(out.get(t.camera, 0), int(t.sources[-1]) + 1)
        return out

    def matches(self, plan: EpisodePlan) -> bool:
        """The plan read the same videos (frame counts and keyframes) as the probe these tasks were cut from."""
        return all(
            s.camera in self.videos
            and np.array_equal(self.videos[s.camera].pts, s.video.pts)
            and np.array_equal(self.videos[s.camera].key_pts, s.video.key_pts)
            for s in plan.streams
        )

    def cancel(self) -> None:
        for _, f in self.futures:
            f.cancel()  # the ones already running finish in the pool; their frames are dropped


def probe_main_videos(d: Demonstration) -> dict[str, video.VideoInfo] | None:
    """side -> ``video.probe`` of each camera's main video, made once in this process for both the plan (which
    then does not probe them again: ``plan_demonstration(videos=)``) and the speculative tasks cut from it
    (``speculate``). With FFmpeg's probing decode (~110 CPU-ms a 1920x1440 video): the reorder depth it measures
    lets every task reopen its video without one (``video.REOPEN_OPTIONS``). None when a side is missing or a
    video cannot be probed: the plan probes it itself and reports the error."""
    videos: dict[str, video.VideoInfo] = {}
    for side in CAMERAS:
        if side not in d.sides:
            return None
        try:
            videos[side] = video.probe(recording_files(d.sides[side])["rgb"])
        except InputError:
            return None
    return videos


def speculate(
    cfg: IngestConfig,
    pool: ProcessPoolExecutor | None,
    plan: Future | None,
    probed: dict[str, video.VideoInfo] | None,
) -> Speculation | None:
    """While a demonstration's plan runs in one worker, keep the other workers decoding its main videos
    (``probed``: ``probe_main_videos``) from the start: whole GOPs, interleaved across the videos
    (``frames.speculative_runs``), at most ``2 * workers + 2`` tasks (their memory, and the work lost when QA
    rejects the episode). None without a pool of >= 2 workers, when the plan is already done, or without the
    probes (the plan reports why)."""
    w = _workers(cfg)
    if pool is None or plan is None or w < 2 or plan.done() or probed is None:
        return None
    videos = {CAMERAS[side]: info for side, info in probed.items()}
    task_frames, max_frames = _task_frames(cfg)
    todo = iter(speculative_runs(videos, task_frames, max_frames))
    codec = ImageCodec(cfg.image_codec) if cfg.encode_in == "workers" else None
    no_steps = np.zeros(0, dtype=np.int64)
    res = {cam: cfg.head_res if cam == "head" else cfg.wrist_res for cam in videos}
    spec = Speculation(videos)
    while not plan.done():
        running = [f for _, f in spec.futures if not f.done()]
        while len(running) < w and len(spec.futures) < 2 * w + 2:  # the idle workers, and one queued
            t = next(todo, None)
            if t is None:
                break
            stream = StreamPlan(t.camera, videos[t.camera], no_steps, res[t.camera])
            f = pool.submit(render_task, t, stream, cfg.pointmap_res, _threads(cfg), codec)
            spec.futures.append((t, f))
            running.append(f)
        wait([plan, *running], return_when=FIRST_COMPLETED)
    return spec


def write_plan(
    writer: DatasetWriter,
    plan: EpisodePlan,
    cfg: IngestConfig,
    pool: ProcessPoolExecutor | None,
    bar: tqdm | None,
    *,
    replace: bool = False,
    cpu_s: dict[str, float] | None = None,
    spec: Speculation | None = None,
) -> int:
    """Produce the episode's frames as pool tasks (``frames.frame_tasks``: per camera, whole GOPs, decoded,
    resized and, with ``encode_in="workers"``, compressed in the task) and append the steps in order as soon
    as every frame they show has arrived (``replace``: the episode replaces the dataset's episode of that
    name); returns its steps. At most ``2 * workers`` tasks are in flight and ``2 * ahead`` results wait to
    be appended (``ahead``: ``2 * workers + 2``, at least the keys + 2; bounded memory). ``spec``: tasks
    started before the plan was known (``speculate``); the frames of theirs that steps show are used, the
    rest dropped. ``cpu_s`` accumulates the process CPU
    seconds per stage (decode, pointmap, encode in the workers; write: the appends in this process, which
    include the compression with ``encode_in="writer"``)."""
    low = plan_steps(plan)
    n = plan.t.size
    if spec is not None and not spec.matches(plan):
        spec.cancel()
        spec = None
    asm = Assembler(plan.streams)
    ahead = max(2 * _workers(cfg) + 2, len(asm.numbers) + 2)  # > one task per key covering the next step
    covered = spec.covered() if spec is not None else None
    tasks = frame_tasks(plan.streams, *_task_frames(cfg), covered=covered, tail=ahead if pool is not None else 0)
    stream = {s.camera: s for s in plan.streams}
    threads = _threads(cfg)
    codec = ImageCodec(cfg.image_codec) if cfg.encode_in == "workers" else None
    clevel = int(writer.pointmap_codec.get_config().get("clevel", POINTMAP_CLEVEL))  # the dataset's (checked there)
    cpu = cpu_s if cpu_s is not None else {}
    queue = iter(tasks)
    workers = _workers(cfg)
    pending: set[Future] = set()
    unappended: list[tuple[str, int]] = []  # (key, end) of results received and not wholly appended
    speculative: dict[Future, FrameTask] = {}
    if spec is not None:
        shown = {s.camera: distinct_sources(s.frame_for_step)[1] for s in plan.streams}
        speculative = {f: t for t, f in spec.futures}
        pending.update(speculative)

    def add(r: TaskResult | None, cpu_s: dict[str, float]) -> None:
        for k, v in cpu_s.items():
            cpu[k] = cpu.get(k, 0.0) + v
        if r is not None:
            asm.add(r)
            unappended.append((r.key, r.first + len(r.frames)))

    def submit() -> bool:
        t = next(queue, None)
        if t is None:
            return False
        args = (t, stream[t.camera], plan.pointmap_res, threads, codec, clevel)
        if pool is None:
            r = render_task(*args)
            add(r, r.cpu_s)
        else:
            pending.add(pool.submit(render_task, *args))
        return True

    def may_submit() -> bool:
        """Every worker busy and one more task queued per worker (a worker that finishes while this process
        appends steps finds its next task), while fewer than ``2 * ahead`` results wait to be appended. The
        two are counted apart: about one result per key waits at any time (the keys' tasks cover different
        step ranges, small pointmap tasks run ahead of a video's), and counting them against one bound of
        ``ahead`` let as few as one task run at a time, the other worker idle, until the step-limiting task
        came back (the whole tail ran that way)."""
        return len(pending) < 2 * workers and len(unappended) < 2 * ahead

    a = 0
    try:
        with writer.open_episode(meta_for(plan, cfg), replace=replace) as app:
            while a < n:
                while may_submit() and submit():
                    if pool is None:
                        break  # inline: one task, then append what it completed
                if pending:
                    done, _ = wait(pending, return_when=FIRST_COMPLETED)
                    for f in done:
                        pending.discard(f)
                        r = f.result()
                        t = speculative.pop(f, None)
                        add(r if t is None else select(r, t.sources, shown[t.camera]), r.cpu_s)
                    while may_submit() and submit():  # refilled before appending: no worker waits for the writer
                        pass
                b = asm.ready_steps()
                if b > a:
                    t0 = time.process_time()
                    frames, index = asm.take(a, b)
                    app.append(_slice(low, a, b, frames, index))
                    cpu["write"] = cpu.get("write", 0.0) + time.process_time() - t0
                    if bar is not None:
                        bar.update(b - a)
                    a = b
                    unappended[:] = [(k, e) for k, e in unappended if asm.given(k) < e]
                elif not pending and not submit():
                    raise RuntimeError(f"{plan.name}: frames for step {a} were never produced (a bug)")
    finally:
        for f in pending:
            f.cancel()  # an error: the queued tasks of this episode are not run
    return n


#: What a worker runs: imported once in the forkserver (~0.6 CPU-s: scipy, cv2, av, zarr codecs), not per worker
WORKER_MODULES = ["hommi.data.ingest.human", "hommi.data.ingest.frames"]


def mp_context() -> mp.context.BaseContext:
    """The workers' start method: forkserver with ``WORKER_MODULES`` preloaded, so each pool's workers start
    as forks of a process that has imported them (a pool per ingest call, the benchmark's several, costs no
    imports after the first). The preload applies if the forkserver is not running yet."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(WORKER_MODULES)
    return ctx


def _start_forkserver(cfg: IngestConfig) -> None:
    """Start the forkserver (it imports ``WORKER_MODULES``) while this process discovers and fingerprints."""
    if _workers(cfg) > 1:
        mp_context()
        forkserver.ensure_running()


def _pool(cfg: IngestConfig) -> ProcessPoolExecutor | None:
    w = _workers(cfg)
    if w <= 1:
        return None
    return ProcessPoolExecutor(max_workers=w, mp_context=mp_context())


def ingest(
    src: str | Path, out: str | Path, cfg: IngestConfig | None = None, *, progress: bool = True
) -> SessionResult:
    """Ingest every demonstration under ``src`` (an export folder) or one robot run (``.mcap``) into ``out``."""
    cfg = cfg or IngestConfig()
    src, out = Path(src), Path(out)
    cfg = resolve_pointmap_clevel(out, cfg)  # before any work: a level the dataset cannot hold fails here
    check_image_codec(out, cfg)  # likewise the RGB codec
    if src.suffix == ".mcap":
        from hommi.data.ingest.robot_run import ingest_mcap

        return ingest_mcap(src, out, cfg, progress=progress)
    if out.resolve().is_relative_to(src.resolve()):
        raise ValueError(f"{out}: the dataset must not be written inside the source folder {src}")
    t0 = time.perf_counter()
    _start_forkserver(cfg)
    disc = discover(src)
    existing = existing_episodes(out)
    results: list[EpisodeResult] = []
    todo = []
    changed: set[str] = set()  # in the dataset with another fingerprint: re-ingested, replacing it
    for d in disc.demonstrations:
        if d.prefix in existing:
            fp = input_fingerprint(demo_inputs(d), cfg) if not d.problems else ""
            if fp and existing[d.prefix] == fp:
                results.append(
                    EpisodeResult(d.prefix, "skipped", ["already in the dataset with the same inputs and config"])
                )
                continue
            if not cfg.replace_changed:
                results.append(
                    EpisodeResult(
                        d.prefix,
                        "stale",
                        [
                            "in the dataset, but its inputs or the config changed since (replace_changed=false: "
                            "left as it is)"
                        ],
                    )
                )
                continue
            changed.add(d.prefix)
        todo.append(d)
    pool = _pool(cfg)
    commit_each = not is_zip(out)
    try:
        with contextlib.ExitStack() as stack:
            if pool is not None:
                stack.callback(pool.shutdown, cancel_futures=True)
            writer: DatasetWriter | None = None
            plans: deque[tuple] = deque()
            queue = iter(todo)

            def submit_plan() -> None:
                d = next(queue, None)
                if d is None:
                    return
                if pool is None:
                    plans.append((d, None, None))
                    return
                probed = None if d.problems else probe_main_videos(d)  # the plan's and its speculative tasks'
                plans.append((d, pool.submit(plan_demonstration, d, cfg, root=src, videos=probed), probed))

            for _ in range(max(1, _workers(cfg) // 2)):
                submit_plan()
            bar = tqdm(total=None, unit="step", desc="ingest", disable=not progress)
            pbar = tqdm(total=len(todo), unit="demo", desc="demos", disable=not progress, position=1)

            def open_writer() -> DatasetWriter:
                nonlocal writer
                if writer is None:
                    writer = stack.enter_context(
                        DatasetWriter(
                            out,
                            step_rate_hz=cfg.fps,
                            image_codec=ImageCodec(cfg.image_codec),
                            pointmap_codec=pointmap_codec(cfg.pointmap_clevel or POINTMAP_CLEVEL),
                        )
                    )
                return writer

            while plans:
                d, f, probed = plans.popleft()
                submit_plan()
                t1 = time.perf_counter()
                kept = [KEPT] if d.prefix in changed else []
                spec = speculate(cfg, pool, f, probed)  # the idle workers decode while the plan runs
                try:
                    plan = f.result() if f is not None else plan_demonstration(d, cfg, root=src)
                except (InputError, DatasetError) as e:
                    if spec is not None:
                        spec.cancel()
                    results.append(EpisodeResult(d.prefix, "error", [str(e), *kept], seconds=time.perf_counter() - t1))
                    log.error("%s", e)
                    pbar.update(1)
                    continue
                except Exception as e:  # a bug or an unforeseen input: reported with the demo, the others go on
                    if spec is not None:
                        spec.cancel()
                    msg = f"{d.prefix}: unexpected {type(e).__name__}: {e}"
                    results.append(EpisodeResult(d.prefix, "error", [msg, *kept], seconds=time.perf_counter() - t1))
                    log.exception("%s", msg)
                    pbar.update(1)
                    continue
                if not plan.accepted:
                    if spec is not None:
                        spec.cancel()
                    removed = []
                    if d.prefix in changed:
                        open_writer().delete_episode(d.prefix)
                        if commit_each:
                            open_writer().commit()
                        removed = [REMOVED]
                    results.append(
                        EpisodeResult(
                            d.prefix, "rejected", plan.reasons + removed, plan, plan.t.size, time.perf_counter() - t1
                        )
                    )
                    pbar.update(1)
                    continue
                cpu = {"plan": plan.cpu_s}
                try:
                    n = write_plan(
                        open_writer(), plan, cfg, pool, bar, replace=d.prefix in changed, cpu_s=cpu, spec=spec
                    )
                except (InputError, DatasetError) as e:
                    results.append(
                        EpisodeResult(d.prefix, "error", [str(e), *kept], plan, seconds=time.perf_counter() - t1)
                    )
                    log.error("%s", e)
                    pbar.update(1)
                    continue
                if commit_each:
                    open_writer().commit()
                status: Status = "replaced" if d.prefix in changed else "written"
                why = [CHANGED] if d.prefix in changed else []
                results.append(EpisodeResult(d.prefix, status, why, plan, n, time.perf_counter() - t1, cpu))
                pbar.update(1)
            bar.close()
            pbar.close()
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    order = {d.prefix: i for i, d in enumerate(disc.demonstrations)}
    results.sort(key=lambda r: order.get(r.name, 0))
    return SessionResult(str(src), str(out), results, disc.ignored, time.perf_counter() - t0)


__all__ = [
    "EpisodeResult",
    "SessionResult",
    "check_image_codec",
    "existing_episodes",
    "ingest",
    "plan_steps",
    "probe_main_videos",
    "resolve_pointmap_clevel",
    "write_plan",
]
