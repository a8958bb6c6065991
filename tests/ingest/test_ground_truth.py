"""Ingest recovers the synthetic session's ground truth (poses, widths, look-at, clock offsets, pixel / point
correspondence). Stated tolerances: the paper measured ARKit at 5 mm / 0.8 deg; the pipeline must add far less."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from hommi.data.iphone import synthetic as syn
from hommi.data.store import Dataset

from .conftest import DURATION_S, START

POS_MAX_MM = 2.0  # the clock-offset residual (~2 ms) times the hands' speed (<0.7 m/s) dominates
ROT_MAX_DEG = 0.1
WIDTH_P50_MM, WIDTH_MAX_MM = 0.5, 4.0  # 16 mm tags at 10 cm in a 640x480 H.264 ultrawide, 10 Hz -> 60 Hz
LOOK_AT_P50_MM = 2.0
CLOCK_MAX_ERR_MS = 3.0


def _rot_err_deg(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return np.degrees(Rotation.from_matrix(np.einsum("nji,njk->nik", A[:, :3, :3], B[:, :3, :3])).magnitude())


def test_written_with_all_keys(ingested) -> None:
    res, out = ingested
    assert [e.status for e in res.episodes] == ["written"], [e.reasons for e in res.episodes]
    ds = Dataset(out)
    assert ds.n_episodes == 1 and ds.step_rate_hz == 60.0
    ep = ds.episode(0)
    assert ep.meta.origin == "human" and ep.meta.source_files
    assert {k: v.shape[1:] for k, v in ep.steps.rgb.items()} == {
        "head": (512, 512, 3),
        "wrist_left": (224, 224, 3),
        "wrist_right": (224, 224, 3),
    }
    assert ep.steps.pointmaps["head"].shape[1:] == (256, 256, 3)
    n = len(ep)
    assert abs(n / 60.0 - (DURATION_S - 0.11)) < 0.05  # the span all three phones cover (right starts 0.11 s late)


def test_poses_widths_look_at(ingested, session_src: syn.SessionTruth) -> None:
    _, out = ingested
    s = Dataset(out).episode(0).steps
    tt = s.timestamps_ns * 1e-9 - START.timestamp()  # the head phone (reference, offset 0) keeps true time
    m = syn.Motion(DURATION_S)
    for k, (side, T) in enumerate((("left", s.T_left), ("right", s.T_right))):
        G = m.tcp(tt, side)
        dp = np.linalg.norm(T[:, :3, 3] - G[:, :3, 3], axis=1) * 1e3
        assert dp.max() < POS_MAX_MM, (side, dp.max())
        assert _rot_err_deg(T, G).max() < ROT_MAX_DEG
        dw = np.abs(s.widths[:, k] - m.width(tt, side)) * 1e3
        assert np.median(dw) < WIDTH_P50_MM and dw.max() < WIDTH_MAX_MM, (side, np.median(dw), dw.max())
    H = m.head(tt)
    assert np.linalg.norm(s.T_head_camera[:, :3, 3] - H[:, :3, 3], axis=1).max() < 0.5e-3
    assert _rot_err_deg(s.T_head_camera, H).max() < 0.01
    L = np.stack([syn.look_at_truth(h) for h in H])
    dl = np.linalg.norm(s.look_at - L, axis=1) * 1e3
    assert np.median(dl) < LOOK_AT_P50_MM, np.median(dl)


def test_missing_tag_filled_by_the_line(ingested) -> None:
    # the left gripper's left tag is hidden in ultrawide frames 30..89 (every 6th is a frame): widths come from the line
    res, _ = ingested
    kinds = res.episodes[0].plan.info["sides"]["left"]["width_kinds"]
    assert kinds["right_only"] >= 8 and kinds["both"] > 0


def test_clock_offsets_estimated_and_corrected(ingested, session_src: syn.SessionTruth) -> None:
    res, _ = ingested
    est = {c.side: c for c in res.episodes[0].plan.clock}
    for side in ("left", "right"):
        truth = session_src.devices[side].clock_offset_s
        assert est[side].applied and abs(est[side].offset_s - truth) * 1e3 < CLOCK_MAX_ERR_MS, (side, est[side], truth)


def test_rgb_pixels_and_points_correspond(ingested) -> None:
    # the blue box: its pixels in the letterboxed 512^2 head RGB must coincide with its points in the pointmap
    _, out = ingested
    s = Dataset(out).episode(0).steps
    for k in (0, len(s) // 2, len(s) - 1):
        rgb = s.rgb["head"][k].astype(int)
        blue = (rgb[..., 2] > 150) & (rgb[..., 0] < 90) & (rgb[..., 1] < 110)
        pm = s.pointmaps["head"][k].astype(np.float64)
        T = s.T_head_camera[k]
        pw = pm @ T[:3, :3].T + T[:3, 3]
        inside = np.all((pw > syn.BOX_MIN - 0.004) & (pw < syn.BOX_MAX + 0.004), axis=-1) & (pm[..., 2] > 0)
        inside512 = np.repeat(np.repeat(inside, 2, 0), 2, 1)  # 256 -> 512 (the authors' nearest 2x)
        iou = (blue & inside512).sum() / max(1, (blue | inside512).sum())
        assert iou > 0.85, (k, iou)
        # letterbox: 64 black rows top and bottom in the RGB, 32 empty rows in the pointmap
        assert rgb[:60].max() == 0 and rgb[-60:].max() == 0 and np.all(pm[:32] == 0) and np.all(pm[-32:] == 0)


def test_dataset_feeds_the_training_set(ingested) -> None:
    """The ingested human episode goes through the learning side's loader (issue 11) into model inputs."""
    from hommi.config import get_config
    from hommi.data.sampler import SamplerConfig
    from hommi.data.samples import TrainingSet

    _, out = ingested
    cfg = get_config("tiny").model
    ts = TrainingSet([str(out)], cfg, SamplerConfig(val_ratio=0.0))
    assert len(ts.split.train) > 0
    sample = ts.sample(ts.split.train, 0)
    assert all(np.all(np.isfinite(v)) for v in sample.values() if np.issubdtype(np.asarray(v).dtype, np.floating))


def test_task_labels_become_the_episode_task(copy_src, tmp_path) -> None:
    import json

    from hommi.data.ingest.config import IngestConfig
    from hommi.data.ingest.run import ingest

    src = copy_src()
    p = next(src.rglob("*_demonstration_head.json"))
    d = json.loads(p.read_text())
    d["taskNames"] = ["fold the towel", "fold the towel"]
    p.write_text(json.dumps(d))
    out = tmp_path / "t.zarr"
    res = ingest(src, out, IngestConfig(workers=1), progress=False)
    assert [e.status for e in res.episodes] == ["written"]
    assert Dataset(out).episodes[0].meta.task == "fold the towel"


def test_compressing_in_the_workers_stores_the_same_bytes(ingested, session_src: syn.SessionTruth, tmp_path) -> None:
    """encode_in='workers' (the default: the writer only stores bytes) and 'writer' (the old data flow) write
    the same dataset: every decoded frame and pose identical."""
    from hommi.data.ingest.config import IngestConfig
    from hommi.data.ingest.run import ingest

    _, out = ingested  # encode_in="workers", 2 workers
    base = tmp_path / "writer.zarr"
    res = ingest(session_src.root, base, IngestConfig(workers=1, encode_in="writer"), progress=False)
    assert [e.status for e in res.episodes] == ["written"]
    a, b = Dataset(out).episode(0), Dataset(base).episode(0)
    assert len(a) == len(b)
    for cam in a.steps.rgb:
        np.testing.assert_array_equal(np.asarray(a.steps.rgb[cam]), np.asarray(b.steps.rgb[cam]))
    np.testing.assert_array_equal(np.asarray(a.steps.pointmaps["head"]), np.asarray(b.steps.pointmaps["head"]))
    np.testing.assert_array_equal(a.steps.T_left, b.steps.T_left)


def test_task_split_and_speculation_store_the_same_files(ingested, session_src: syn.SessionTruth, tmp_path) -> None:
    """Many small frame tasks finishing in any order, some started before the plan (2 workers, chunk_s 0.25),
    write the same files, byte for byte, as the session fixture (2 workers, chunk_s 2) and one process that
    compresses in the writer; only the run settings in the episode's ingest_config differ."""
    import json

    from hommi.data.ingest.config import RUN_FIELDS, IngestConfig
    from hommi.data.ingest.run import ingest

    _, ref = ingested
    outs = []
    for cfg in (IngestConfig(workers=2, chunk_s=0.25), IngestConfig(workers=1, encode_in="writer", chunk_s=0.5)):
        out = tmp_path / f"w{cfg.workers}.zarr"
        assert [e.status for e in ingest(session_src.root, out, cfg, progress=False).episodes] == ["written"]
        outs.append(out)

    def files(root: Path) -> dict[str, bytes]:
        got = {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}
        attrs = json.loads(got.pop(".zattrs"))
        for e in attrs["episodes"]:
            for k in RUN_FIELDS:
                e["ingest_config"].pop(k, None)
        return got | {".zattrs": json.dumps(attrs, sort_keys=True).encode()}

    want = files(ref)
    assert len(want) > 100
    for out in outs:
        assert files(out) == want


def test_tail_tasks_keep_both_workers_busy(session_src: syn.SessionTruth, tmp_path, monkeypatch) -> None:
    """Tasks run two at a time on 2 workers, to the end. Results waiting to be appended used to count against
    the look-ahead, which let one task run at a time whenever they waited for a step-limiting task (the whole
    tail: every result waits for the last pointmaps), and a worker that finished waited for the writer's
    append before it got the next task. Each task here takes a fixed 60 ms (its frames computed beforehand),
    so the schedule, not the machine, decides the overlap."""
    import threading
    import time
    from collections.abc import Callable
    from concurrent.futures import ThreadPoolExecutor

    from hommi.data.frame_codec import ImageCodec, pointmap_codec
    from hommi.data.ingest import run
    from hommi.data.ingest.config import IngestConfig
    from hommi.data.ingest.frames import FrameTask, TaskResult
    from hommi.data.ingest.human import plan_demonstration
    from hommi.data.iphone.discover import discover
    from hommi.data.store import DatasetWriter

    cfg = IngestConfig(workers=2, chunk_s=0.25)
    plan = plan_demonstration(discover(session_src.root).demonstrations[0], cfg, root=session_src.root)
    real = run.render_task
    cache: dict = {}
    spans: list[tuple[float, float]] = []
    lock = threading.Lock()

    def key(t: FrameTask) -> tuple:
        return (t.key, t.first, t.sources.tobytes())

    def precompute(t: FrameTask, *a: object) -> TaskResult:
        r = cache[key(t)] = real(t, *a)  # type: ignore[arg-type]
        return r

    def fixed(t: FrameTask, *a: object) -> TaskResult:
        t0 = time.perf_counter()
        time.sleep(0.06)
        with lock:
            spans.append((t0, time.perf_counter()))
        return cache[key(t)]

    def write(fn: Callable[..., TaskResult], name: str) -> int:
        monkeypatch.setattr(run, "render_task", fn)
        with (
            ThreadPoolExecutor(max_workers=2) as pool,
            DatasetWriter(
                tmp_path / name,
                step_rate_hz=cfg.fps,
                image_codec=ImageCodec(cfg.image_codec),
                pointmap_codec=pointmap_codec(2),
            ) as w,
        ):
            n = run.write_plan(w, plan, cfg, pool, None)  # type: ignore[arg-type]
            w.commit()
        return n

    assert write(precompute, "a.zarr") == plan.t.size
    assert write(fixed, "b.zarr") == plan.t.size
    assert len(spans) > 20
    spans.sort()
    alone = []
    for a, b in spans[:-1]:  # every task but the last ran while another one did, most of its time
        other = max((min(b, d) - max(a, c) for c, d in spans if (c, d) != (a, b)), default=0.0)
        if other < 0.5 * (b - a):
            alone.append(round(a - spans[0][0], 3))
    assert not alone, f"{len(alone)} of {len(spans)} tasks ran alone, starting at {alone} s"


def test_plan_uses_the_given_main_video_probes(session_src: syn.SessionTruth, monkeypatch) -> None:
    """The ingest probes each main video once (``run.probe_main_videos``, for the speculative tasks) and hands
    the probes to the plan, which does not probe those videos again (each probe costs ~110 CPU-ms of FFmpeg's
    probing decode at 1920x1440) and plans the same episode; a probe of another file is refused."""
    import dataclasses

    import pytest

    from hommi.data.ingest.config import IngestConfig
    from hommi.data.ingest.human import plan_demonstration
    from hommi.data.ingest.run import probe_main_videos
    from hommi.data.iphone import video
    from hommi.data.iphone.discover import discover

    cfg = IngestConfig(workers=2)
    d = discover(session_src.root).demonstrations[0]
    own = plan_demonstration(d, cfg, root=session_src.root)
    probed = probe_main_videos(d)
    assert probed is not None and set(probed) == {"left", "right", "head"}
    real, seen = video.probe, []
    monkeypatch.setattr(video, "probe", lambda p: seen.append(str(p)) or real(p))
    given = plan_demonstration(d, cfg, root=session_src.root, videos=probed)
    assert seen and not {info.path for info in probed.values()} & set(seen)  # the ultrawide videos only
    assert given.fingerprint == own.fingerprint and given.source_files == own.source_files
    np.testing.assert_array_equal(given.t, own.t)
    np.testing.assert_array_equal(given.T_left, own.T_left)
    np.testing.assert_array_equal(given.widths, own.widths)
    for a, b in zip(given.streams, own.streams, strict=True):
        assert dataclasses.asdict(a.video).keys() == dataclasses.asdict(b.video).keys()
        np.testing.assert_array_equal(a.video.pts, b.video.pts)
        assert a.video.reorder_depth == b.video.reorder_depth
        np.testing.assert_array_equal(a.frame_for_step, b.frame_for_step)
    with pytest.raises(ValueError, match="probe is of"):
        plan_demonstration(d, cfg, root=session_src.root, videos={**probed, "left": probed["right"]})
