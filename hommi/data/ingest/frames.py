"""An episode's frames as pool tasks: one camera's video segment, or a run of head pointmaps, per task.

Every camera's frames at the plan's per-step frame indices, letterboxed like the authors
(``video.letterbox_geometry``; resize in the decoder), and the head pointmaps from depth. Each distinct frame
is produced once: a step that shows the same video (or depth) frame as the step before refers to it through
the dataset's frame index (``Steps.frame_index``), so a dropped video frame or a repeated depth frame costs no
decode, no encode and no storage.

Tasks (``frame_tasks``) are per camera, not per step range: a video task is a run of whole keyframe intervals
(GOPs) of one video, so it seeks to its own first keyframe and no frame is decoded twice (a step range cut
through the three videos' GOPs at once re-decodes, per video and chunk, the frames from the keyframe before
the cut: half a GOP on average), and the three videos' tasks are small enough to keep every worker busy to
the end of a short episode. Each task decodes, resizes (libswscale, in the decoder call), pads and, with
``codec``, compresses frame by frame with the dataset's codec (``frame_codec.EncodedFrames``), so only
compressed bytes cross to the single writer process; without it the frames come back as arrays and the writer
compresses them (``IngestConfig.encode_in = "writer"``, the benchmark's baseline). The writer reassembles the
tasks' frames in step order (``Assembler``). The process CPU time of each stage comes back with the frames
(``make bench-ingest``).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from hommi.data.frame_codec import (
    POINTMAP_CLEVEL,
    EncodedFrames,
    FrameKind,
    ImageCodec,
    encode_frames,
    encode_rgb_frame,
    pointmap_codec,
)
from hommi.data.ingest.head_geometry import intrinsics, pointmap_square
from hommi.data.ingest.human import StreamPlan
from hommi.data.input_error import InputError
from hommi.data.iphone import video

Frames = np.ndarray | EncodedFrames


def frame_numbers(source_for_step: np.ndarray) -> np.ndarray:
    """Episode-local frame numbers (0, 1, ...) of a non-decreasing per-step source-frame index: steps that show
    the same source frame share a number."""
    src = np.asarray(source_for_step, dtype=np.int64)
    if src.size > 1 and np.any(np.diff(src) < 0):
        raise ValueError("the per-step frame index goes backwards (the plan's latest-frame lookup is broken)")
    return np.r_[0, np.cumsum(np.diff(src) != 0)].astype(np.int64) if src.size else src


def distinct_sources(source_for_step: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(per-step episode-local frame numbers, the source frame of each number, increasing)."""
    src = np.asarray(source_for_step, dtype=np.int64)
    numbers = frame_numbers(src)
    return numbers, src[np.searchsorted(numbers, np.arange(int(numbers[-1]) + 1 if src.size else 0))]


@dataclass(frozen=True)
class FrameTask:
    """Frames ``first .. first + len(sources) - 1`` (episode-local numbers) of one key: the video frames (or
    depth frames) ``sources``, in order."""

    kind: FrameKind
    camera: str
    first: int
    sources: np.ndarray
    start_step: int  # the first step that shows one of them (the order tasks are submitted in)

    @property
    def key(self) -> str:
        return f"{self.kind}/{self.camera}"


def gop_runs(info: video.VideoInfo, sources: np.ndarray, min_frames: int, max_frames: int) -> list[tuple[int, int]]:
    """Split the increasing source frames into [i, j) runs of whole keyframe intervals (GOPs), each of at least
    ``min_frames`` decoded frames (from the run's keyframe to its last wanted frame) where the video allows, so
    no frame is decoded by two runs. A GOP with more than ``max_frames`` wanted frames (a video with almost no
    keyframes) is cut into pieces of ``max_frames``, each decoded from the keyframe (bounded memory)."""
    if not sources.size:
        return []
    key_idx = np.searchsorted(info.pts, info.key_pts)  # presentation index of each keyframe
    if not key_idx.size or key_idx[0] != 0:
        key_idx = np.r_[0, key_idx]  # decode_range decodes from the start without seeking
    gop = np.searchsorted(key_idx, sources, side="right") - 1  # the keyframe each wanted frame is decoded from
    bounds = [*np.flatnonzero(np.r_[True, np.diff(gop) != 0]).tolist(), int(sources.size)]
    runs: list[tuple[int, int]] = []
    i = 0
    for a, b in itertools.pairwise(bounds):
        if b - a > max_frames:  # one long GOP
            if a > i:
                runs.append((i, a))
            runs += [(k, min(b, k + max_frames)) for k in range(a, b, max_frames)]
            i = b
        elif int(sources[b - 1]) - int(key_idx[gop[i]]) + 1 >= min_frames or b - i >= max_frames:
            runs.append((i, b))
            i = b
    if i < sources.size:
        runs.append((i, int(sources.size)))
    return runs


#: Rough CPU ms per frame (notes-data.md section 9, 1920x1440 source): decoding, resize + JPEG of a 512^2 / 224^2
#: frame, a 256^2 pointmap + Blosc (zstd-2: ~1.2 ms; zstd-5 datasets ~5.4). Only the order of the last tasks
#: depends on them.
COST_MS = {"decode": 11.0, "rgb_512": 2.5, "rgb_224": 1.1, "pointmap": 2.0}


def task_cost_ms(t: FrameTask, s: StreamPlan) -> float:
    """Estimated CPU ms of a task: decoded frames (from its keyframe) and frames produced."""
    if t.kind == "pointmap":
        return COST_MS["pointmap"] * t.sources.size
    k = np.searchsorted(s.video.key_pts, s.video.pts[int(t.sources[0])], side="right") - 1
    key = int(np.searchsorted(s.video.pts, s.video.key_pts[k])) if k >= 0 else 0
    per = COST_MS["rgb_224"] + (COST_MS["rgb_512"] - COST_MS["rgb_224"]) * min(1.0, (s.res / 512) ** 2)
    return COST_MS["decode"] * (int(t.sources[-1]) - key + 1) + per * t.sources.size


def frame_tasks(
    streams: list[StreamPlan],
    task_frames: int,
    max_frames: int,
    covered: dict[str, int] | None = None,
    tail: int = 0,
) -> list[FrameTask]:
    """Every distinct frame of the episode as tasks of about ``task_frames`` frames (videos: whole GOPs, at
    most ``max_frames``; pointmaps, which need no seek: half that, small fillers for the end), in the order the
    writer needs them (by the first step that shows them), except the last ``tail``: largest first, so the
    workers finish together (``task_cost_ms``). ``covered``: camera -> the video frames ``0 .. covered - 1``
    that tasks already submitted produce (``speculative_runs``), left out."""
    tasks: list[FrameTask] = []
    for s in streams:
        numbers, src = distinct_sources(s.frame_for_step)
        i0 = int(np.searchsorted(src, (covered or {}).get(s.camera, 0)))
        for i, j in gop_runs(s.video, src[i0:], task_frames, max_frames):
            tasks.append(
                FrameTask("rgb", s.camera, i0 + i, src[i0 + i : i0 + j], int(np.searchsorted(numbers, i0 + i)))
            )
        if s.depth_for_step is not None:
            dnum, dsrc = distinct_sources(s.depth_for_step)
            step = max(1, task_frames // 2)
            for i in range(0, dsrc.size, step):
                first_step = int(np.searchsorted(dnum, i))
                tasks.append(FrameTask("pointmap", s.camera, i, dsrc[i : i + step], first_step))
    order = {s.camera: k for k, s in enumerate(streams)}
    by_cam = {s.camera: s for s in streams}
    tasks.sort(key=lambda t: (t.start_step, t.kind == "pointmap", order[t.camera]))
    if tail > 1:
        cut = max(0, len(tasks) - tail)
        tasks[cut:] = sorted(tasks[cut:], key=lambda t: -task_cost_ms(t, by_cam[t.camera]))
    return tasks


def speculative_runs(videos: dict[str, video.VideoInfo], task_frames: int, max_frames: int) -> list[FrameTask]:
    """Every frame of each video as GOP runs (``gop_runs``), interleaved in time (each video's first run, then
    each one's second, ...): what can be decoded before the plan says which frames the steps show
    (``sources`` are video frame indices, ``first`` is meaningless until ``select`` maps them)."""
    per = {
        cam: [
            FrameTask("rgb", cam, 0, np.arange(i, j, dtype=np.int64), 0)
            for i, j in gop_runs(info, np.arange(info.n_frames, dtype=np.int64), task_frames, max_frames)
        ]
        for cam, info in videos.items()
    }
    rounds = max((len(ts) for ts in per.values()), default=0)
    return [ts[k] for k in range(rounds) for ts in per.values() if k < len(ts)]


def select(r: TaskResult, sources: np.ndarray, stream_sources: np.ndarray) -> TaskResult | None:
    """A speculative task's result (every video frame of ``sources``, contiguous) cut to the frames the steps
    show (``stream_sources``: the stream's distinct source frames, increasing), numbered like the episode;
    None when no step shows any of them."""
    s0, s1 = int(sources[0]), int(sources[-1])
    i, j = np.searchsorted(stream_sources, [s0, s1 + 1])
    if j <= i:
        return None
    keep = stream_sources[i:j] - s0
    f = r.frames
    if isinstance(f, EncodedFrames):
        f = EncodedFrames(f.codec, f.frame_shape, f.dtype, tuple(f.chunks[int(k)] for k in keep))
    else:
        f = f[keep]
    return TaskResult(r.key, int(i), f, r.cpu_s)


@dataclass
class TaskResult:
    key: str
    first: int
    frames: Frames
    cpu_s: dict[str, float] = field(default_factory=dict)


def render_task(
    task: FrameTask,
    stream: StreamPlan,
    pointmap_res: int,
    threads: int,
    codec: ImageCodec | None = None,
    pointmap_clevel: int = POINTMAP_CLEVEL,
) -> TaskResult:
    """One task's frames: rgb (M, S, S, 3) uint8 or pointmaps (M, P, P, 3) float16, compressed with ``codec``
    (and the pointmap codec at the dataset's ``pointmap_clevel``) when given."""
    if task.kind == "rgb":
        return _render_video(task, stream, threads, codec)
    return _render_pointmaps(task, stream, pointmap_res, pointmap_clevel if codec is not None else None)


def _render_video(task: FrameTask, s: StreamPlan, threads: int, codec: ImageCodec | None) -> TaskResult:
    cpu = {"decode": 0.0, "encode": 0.0}
    t0 = time.process_time()
    want = task.sources
    cw, ch, left, top = video.letterbox_geometry(s.video.width, s.video.height, s.res)
    canvas = np.zeros((s.res, s.res, 3), dtype=np.uint8)  # the black bars stay black: only the content changes
    c = codec.make() if codec is not None else None
    chunks: list[bytes] = []
    frames = np.zeros((want.size, s.res, s.res, 3), dtype=np.uint8) if c is None else None
    j = 0
    enc = 0.0
    frames_in = video.decode_range(s.video, int(want[0]), int(want[-1]), size=(cw, ch), threads=threads, wanted=want)
    for i, img in frames_in:  # only the frames a step shows are resized (not those between two steps)
        if i != want[j]:
            raise InputError(s.video.path, f"frame {int(want[j])} was not among the decoded frames")
        if c is not None:
            canvas[top : top + ch, left : left + cw] = img
            e0 = time.process_time()
            chunks.append(encode_rgb_frame(canvas, c))
            enc += time.process_time() - e0
        else:
            frames[j, top : top + ch, left : left + cw] = img  # type: ignore[index]
        j += 1
        if j == want.size:
            break
    if j != want.size:  # a frame whose decoded presentation time is not the demuxed one
        raise InputError(s.video.path, f"frame {int(want[j])} was not among the decoded frames")
    cpu["decode"] = time.process_time() - t0 - enc
    cpu["encode"] = enc
    if c is None:
        return TaskResult(task.key, task.first, frames, cpu)  # type: ignore[arg-type]
    out = EncodedFrames(dict(c.get_config()), (s.res, s.res, 3), "uint8", tuple(chunks))
    return TaskResult(task.key, task.first, out, cpu)


def _render_pointmaps(task: FrameTask, s: StreamPlan, res: int, clevel: int | None) -> TaskResult:
    if s.depth_path is None or s.depth_hw is None or s.K_depth is None:
        raise ValueError(f"{task.key}: the stream has no depth")
    t0 = time.process_time()
    h, w = s.depth_hw
    depth = np.memmap(s.depth_path, dtype="<f2", mode="r").reshape(-1, h, w)
    K = intrinsics(s.K_depth, w, h)
    pm = np.empty((task.sources.size, res, res, 3), dtype=np.float16)
    for j, d in enumerate(task.sources):
        pm[j] = pointmap_square(np.asarray(depth[int(d)]), K, res)
    del depth
    t1 = time.process_time()
    out: Frames = encode_frames(pm, "pointmap", pointmap_codec(clevel)) if clevel is not None else pm
    return TaskResult(task.key, task.first, out, {"pointmap": t1 - t0, "encode": time.process_time() - t1})


def _take(parts: list[Frames], n: int, template: Frames) -> tuple[Frames, list[Frames]]:
    """The first ``n`` frames of the consecutive ``parts`` as one block (none: ``template[0:0]``), and what is
    left of them."""
    if n == 0:
        return _slice(template, 0, 0), parts
    got: list[Frames] = []
    while n > 0:
        p = parts[0]
        if len(p) <= n:
            got.append(parts.pop(0))
            n -= len(p)
        else:
            got.append(_slice(p, 0, n))
            parts[0] = _slice(p, n, len(p))
            n = 0
    if len(got) == 1:
        return got[0], parts
    if isinstance(got[0], EncodedFrames):
        e = got[0]
        return EncodedFrames(e.codec, e.frame_shape, e.dtype, tuple(c for g in got for c in g.chunks)), parts  # type: ignore[union-attr]
    return np.concatenate(got, axis=0), parts  # type: ignore[arg-type]


def _slice(p: Frames, a: int, b: int) -> Frames:
    if isinstance(p, EncodedFrames):
        return EncodedFrames(p.codec, p.frame_shape, p.dtype, p.chunks[a:b])
    return p[a:b]


class Assembler:
    """Collects the tasks' frames (in any order) and hands out step ranges whose frames have all arrived:
    ``ready_steps()`` -> the first step not yet coverable, ``take(a, b)`` -> ({key: the frames first shown in
    steps a..b-1}, {key: their frame index})."""

    def __init__(self, streams: list[StreamPlan]) -> None:
        self.numbers: dict[str, np.ndarray] = {}
        for s in streams:
            self.numbers[f"rgb/{s.camera}"] = frame_numbers(s.frame_for_step)
            if s.depth_for_step is not None:
                self.numbers[f"pointmap/{s.camera}"] = frame_numbers(s.depth_for_step)
        self.n = min(v.size for v in self.numbers.values())
        self._pending: dict[str, dict[int, Frames]] = {k: {} for k in self.numbers}
        self._ready: dict[str, list[Frames]] = {k: [] for k in self.numbers}
        self._arrived = dict.fromkeys(self.numbers, 0)  # frames received as a contiguous prefix
        self._given = dict.fromkeys(self.numbers, 0)  # frames handed out by take()
        self._template: dict[str, Frames] = {}

    def add(self, r: TaskResult) -> None:
        pend = self._pending[r.key]
        pend[r.first] = r.frames
        empty = _slice(r.frames, 0, 0)
        self._template[r.key] = empty.copy() if isinstance(empty, np.ndarray) else empty  # no view of the frames
        while self._arrived[r.key] in pend:
            f = pend.pop(self._arrived[r.key])
            self._ready[r.key].append(f)
            self._arrived[r.key] += len(f)

    def ready_steps(self) -> int:
        """Steps [0, b) have every frame they show."""
        return min(int(np.searchsorted(v, self._arrived[k], side="left")) for k, v in self.numbers.items())

    def take(self, a: int, b: int) -> tuple[dict[str, Frames], dict[str, np.ndarray]]:
        frames: dict[str, Frames] = {}
        index: dict[str, np.ndarray] = {}
        for k, v in self.numbers.items():
            n_new = int(v[b - 1]) + 1 - self._given[k]
            frames[k], self._ready[k] = _take(self._ready[k], n_new, self._template[k])
            self._given[k] += n_new
            index[k] = v[a:b]
        return frames, index

    def given(self, key: str) -> int:
        """Frames of ``key`` handed out by ``take`` so far."""
        return self._given[key]

    def held_frames(self) -> int:
        """Frames received and not yet handed out (the memory the look-ahead costs)."""
        return sum(self._arrived[k] - self._given[k] for k in self.numbers) + sum(
            len(f) for p in self._pending.values() for f in p.values()
        )


__all__ = [
    "Assembler",
    "FrameTask",
    "TaskResult",
    "distinct_sources",
    "frame_numbers",
    "frame_tasks",
    "gop_runs",
    "render_task",
    "select",
    "speculative_runs",
]
