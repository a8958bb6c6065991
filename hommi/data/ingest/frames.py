"""Decode (and compress) one chunk of steps of an episode, in the ingest's worker processes.

Every camera's frames at the plan's per-step frame indices, letterboxed like the authors
(``video.letterbox_geometry``; resize in the decoder), and the head pointmaps from depth. Each distinct frame
is produced once: a step that shows the same video (or depth) frame as the step before refers to it through
the dataset's frame index (``Steps.frame_index``), so a dropped video frame or a repeated depth frame costs no
decode, no encode and no storage. With ``codec`` the frames are compressed here, with the dataset's codec
(``frame_codec.EncodedFrames``), so the single writer process only stores bytes and the ingest scales with the
workers; without it the writer compresses them (``IngestConfig.encode_in = "writer"``, the benchmark's
baseline). The process CPU time of each stage comes back with the frames (``make bench-ingest``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from hommi.data.frame_codec import POINTMAP_CODEC, EncodedFrames, ImageCodec, encode_frames
from hommi.data.ingest.head_geometry import intrinsics, pointmap_square
from hommi.data.ingest.human import StreamPlan
from hommi.data.iphone import video


@dataclass
class Chunk:
    """One chunk's new frames (arrays, or compressed), their frame index, and the CPU seconds per stage."""

    rgb: dict[str, np.ndarray | EncodedFrames]
    pointmaps: dict[str, np.ndarray | EncodedFrames]
    frame_index: dict[str, np.ndarray]  # 'rgb/<cam>', 'pointmap/head' -> (b-a,) episode-local frame numbers
    cpu_s: dict[str, float] = field(default_factory=dict)


def frame_numbers(source_for_step: np.ndarray) -> np.ndarray:
    """Episode-local frame numbers (0, 1, ...) of a non-decreasing per-step source-frame index: steps that show
    the same source frame share a number."""
    src = np.asarray(source_for_step, dtype=np.int64)
    if src.size > 1 and np.any(np.diff(src) < 0):
        raise ValueError("the per-step frame index goes backwards (the plan's latest-frame lookup is broken)")
    return np.r_[0, np.cumsum(np.diff(src) != 0)].astype(np.int64) if src.size else src


def new_frames(source_for_step: np.ndarray, a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
    """(episode-local frame numbers of steps [a, b), the source frames of the numbers first shown in them,
    increasing): the frames earlier chunks showed are not produced again."""
    src = np.asarray(source_for_step, dtype=np.int64)
    numbers = frame_numbers(src)
    first = int(numbers[a - 1]) + 1 if a > 0 else 0
    new = np.arange(first, int(numbers[b - 1]) + 1)
    return numbers[a:b], src[np.searchsorted(numbers, new)]


def render_chunk(
    streams: list[StreamPlan], a: int, b: int, pointmap_res: int, threads: int, codec: ImageCodec | None = None
) -> Chunk:
    """Steps ``a..b-1``: rgb {camera: (M, S, S, 3) uint8} and pointmaps {'head': (M', P, P, 3) float16} of the
    frames first shown in them (compressed with ``codec`` and the pointmap codec when given)."""
    out = Chunk({}, {}, {}, {"decode": 0.0, "pointmap": 0.0, "encode": 0.0})
    rgb_codec = codec.make() if codec is not None else None
    for s in streams:
        t0 = time.process_time()
        numbers, want = new_frames(s.frame_for_step, a, b)
        cw, ch, left, top = video.letterbox_geometry(s.video.width, s.video.height, s.res)
        frames = np.zeros((len(want), s.res, s.res, 3), dtype=np.uint8)
        if want.size:
            slot = {int(v): j for j, v in enumerate(want)}
            for i, img in video.decode_range(s.video, int(want[0]), int(want[-1]), size=(cw, ch), threads=threads):
                j = slot.get(i)
                if j is not None:
                    frames[j, top : top + ch, left : left + cw] = img
        out.frame_index[f"rgb/{s.camera}"] = numbers
        t1 = time.process_time()
        out.cpu_s["decode"] += t1 - t0
        out.rgb[s.camera] = frames if rgb_codec is None else encode_frames(frames, "rgb", rgb_codec)
        out.cpu_s["encode"] += time.process_time() - t1
        if (
            s.depth_path is not None
            and s.depth_hw is not None
            and s.depth_for_step is not None
            and s.K_depth is not None
        ):
            t2 = time.process_time()
            h, w = s.depth_hw
            depth = np.memmap(s.depth_path, dtype="<f2", mode="r").reshape(-1, h, w)
            K = intrinsics(s.K_depth, w, h)
            dnum, dwant = new_frames(s.depth_for_step, a, b)
            pm = np.empty((dwant.size, pointmap_res, pointmap_res, 3), dtype=np.float16)
            for j, d in enumerate(dwant):
                pm[j] = pointmap_square(np.asarray(depth[int(d)]), K, pointmap_res)
            del depth
            out.frame_index["pointmap/head"] = dnum
            t3 = time.process_time()
            out.cpu_s["pointmap"] += t3 - t2
            out.pointmaps["head"] = pm if codec is None else encode_frames(pm, "pointmap", POINTMAP_CODEC)
            out.cpu_s["encode"] += time.process_time() - t3
    return out


__all__ = ["Chunk", "frame_numbers", "new_frames", "render_chunk"]
