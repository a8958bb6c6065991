"""The ingest's frame tasks (``hommi.data.ingest.frames``): whole-GOP runs that never decode a frame twice, every
distinct frame in exactly one task, speculative runs cut to the shown frames, and the writer's reassembly in
step order whatever order the tasks finish in."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from hommi.data.frame_codec import EncodedFrames
from hommi.data.ingest.frames import (
    Assembler,
    TaskResult,
    distinct_sources,
    frame_tasks,
    gop_runs,
    select,
    speculative_runs,
    task_cost_ms,
)
from hommi.data.ingest.human import StreamPlan
from hommi.data.iphone.video import VideoInfo


def _info(n: int, gop: int, path: str = "v.mp4") -> VideoInfo:
    pts = np.arange(n, dtype=np.int64) * 100
    return VideoInfo(path, 64, 48, "h264", "mov", pts * 1e-4, pts, pts[::gop].copy(), 1e-4)


def _decoded_from(info: VideoInfo, first: int) -> int:
    """The frame decode_range starts decoding at (the keyframe at or before ``first``)."""
    k = np.searchsorted(info.key_pts, info.pts[first], side="right") - 1
    return int(np.searchsorted(info.pts, info.key_pts[k])) if k >= 0 else 0


@pytest.mark.parametrize("gop", [1, 7, 30, 1000])
def test_gop_runs_decode_each_frame_once(gop: int) -> None:
    info = _info(200, gop)
    rng = np.random.default_rng(gop)
    src = np.unique(rng.choice(200, 150, replace=False))  # dropped / unshown frames
    runs = gop_runs(info, src, min_frames=20, max_frames=60)
    assert runs[0][0] == 0 and runs[-1][1] == src.size
    assert all(b == c for (_, b), (c, _) in itertools.pairwise(runs))  # contiguous, in order
    decoded: list[int] = []
    for i, j in runs:
        assert 0 < j - i <= 2 * 60
        decoded += range(_decoded_from(info, int(src[i])), int(src[j - 1]) + 1)
    if gop <= 60:  # no GOP longer than max_frames: every frame decoded at most once
        assert len(decoded) == len(set(decoded))
    for i, j in runs[:-1]:  # every run but the last decodes at least min_frames where the GOPs allow
        assert int(src[j - 1]) - _decoded_from(info, int(src[i])) + 1 >= 20 or gop > 60


def _streams() -> list[StreamPlan]:
    steps = 90
    rng = np.random.default_rng(0)

    def per_step(n_frames: int) -> np.ndarray:  # non-decreasing, repeats (dropped frames), starts late
        return np.minimum(np.sort(rng.integers(3, n_frames, steps)), n_frames - 1)

    head = StreamPlan("head", _info(100, 16, "h.mp4"), per_step(100), 16)
    head.depth_for_step = np.sort(rng.integers(0, 40, steps))
    head.depth_path, head.depth_hw, head.K_depth = "d.raw", (3, 4), np.eye(3)
    return [StreamPlan("wrist_left", _info(95, 10, "l.mp4"), per_step(95), 8), head]


def _result(key: str, first: int, sources: np.ndarray) -> TaskResult:
    """A fake task result whose frames encode their source frame numbers."""
    return TaskResult(
        key, first, EncodedFrames({"id": "x"}, (1, 1, 3), "uint8", tuple(str(int(s)).encode() for s in sources))
    )


def _assemble(results: list[TaskResult], streams: list[StreamPlan], order: np.ndarray) -> dict[str, list[bytes]]:
    asm = Assembler(streams)
    a, got, idx = 0, {k: [] for k in asm.numbers}, {k: [] for k in asm.numbers}
    for k in order:
        asm.add(results[k])
        b = asm.ready_steps()
        if b > a:
            frames, index = asm.take(a, b)
            for key in frames:
                got[key] += list(frames[key].chunks)  # type: ignore[union-attr]
                idx[key] += index[key].tolist()
            a = b
    assert a == asm.n and asm.held_frames() == 0
    for key, v in asm.numbers.items():
        assert idx[key] == v.tolist()
    return got


def test_tasks_cover_every_shown_frame_once_and_reassemble_in_any_order() -> None:
    streams = _streams()
    tasks = frame_tasks(streams, 12, 40)
    assert [t.start_step for t in tasks] == sorted(t.start_step for t in tasks)
    ordered = frame_tasks(streams, 12, 40, tail=4)  # the last 4: largest first
    assert [(t.key, t.first) for t in ordered[:-4]] == [(t.key, t.first) for t in tasks[:-4]]
    cams = {s.camera: s for s in streams}
    costs = [task_cost_ms(t, cams[t.camera]) for t in ordered[-4:]]
    assert costs == sorted(costs, reverse=True)
    assert sorted((t.key, t.first) for t in ordered) == sorted((t.key, t.first) for t in tasks)
    results = [_result(t.key, t.first, t.sources) for t in tasks]
    want = {}
    for s in streams:
        want[f"rgb/{s.camera}"] = [str(int(x)).encode() for x in distinct_sources(s.frame_for_step)[1]]
    want["pointmap/head"] = [str(int(x)).encode() for x in distinct_sources(streams[1].depth_for_step)[1]]
    for seed in range(5):
        order = np.random.default_rng(seed).permutation(len(results)) if seed else np.arange(len(results))
        assert _assemble(results, streams, order) == want


def test_speculative_runs_cut_to_the_shown_frames() -> None:
    """Runs started before the plan (every frame from the start) + the rest from frame_tasks(covered=...)
    give exactly the frames the steps show."""
    streams = _streams()
    videos = {s.camera: s.video for s in streams}
    spec = speculative_runs(videos, 12, 40)
    assert [t.camera for t in spec[:2]] == ["wrist_left", "head"]  # interleaved in time
    spec = spec[:3]  # the plan came back after three tasks
    covered: dict[str, int] = {}
    results = []
    for t in spec:
        covered[t.camera] = int(t.sources[-1]) + 1
        shown = distinct_sources(next(s for s in streams if s.camera == t.camera).frame_for_step)[1]
        r = select(_result(t.key, 0, t.sources), t.sources, shown)
        if r is not None:
            results.append(r)
    results += [_result(t.key, t.first, t.sources) for t in frame_tasks(streams, 12, 40, covered=covered)]
    got = _assemble(results, streams, np.arange(len(results))[::-1])
    for s in streams:
        assert got[f"rgb/{s.camera}"] == [str(int(x)).encode() for x in distinct_sources(s.frame_for_step)[1]]
