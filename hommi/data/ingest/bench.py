"""``make bench-ingest``: ingest throughput on a generated 3-phone recording (1920x1440 @ 60 Hz H.264 main video per
phone, 640x480 ultrawide at 10 Hz, 256x192 depth), against decoding the same three videos alone in the same run.

Each worker count (``--workers``, default 1 and the CPU count) is measured in ``--rounds`` rounds (default 3);
a round times decoding the videos alone (both shapes below) and the ingest (each ``encode_in``), back to back,
in alternating order (odd rounds reversed), so a load that drifts during the run touches both sides alike; each
ratio is taken within a round and the line reports the median over rounds with its spread. Before the first
round the forkserver is started and its imports waited for (untimed): no timed pool pays them.

Two JSON lines per worker count, one per ``encode_in``: ``writer`` (the single writer process compresses every
frame: the same-run baseline) then ``workers`` (the default):
``{"bench": "ingest", "workers", "encode_in", "speedup_vs_writer_encoding", "cpu_s" (per stage), "duration_s",
"realtime_factor" (recording s / ingest wall s),
"decode_only_realtime_factor" (recording s / wall s to decode the three main videos, one process per video,
``workers`` at a time, no conversion), "ratio" (ingest / decode-only, the median of the rounds' ratios),
"ratio_min" / "ratio_max" / "ratio_rounds" (their spread), "decode_only_gop_realtime_factor" / "ratio_gop" (the
same against decoding in the ingest's own shape: every frame as whole-GOP tasks of ``chunk_s``, interleaved
across the videos, on a pool of ``workers``; with 3 videos on 2 workers the per-video shape leaves a core idle
for its last third, this one does not), "frames_per_s" (main-video frames ingested per wall second),
"episode_s", "ingest_cpu_s" (process CPU s of every process: the workers' stages and the whole of this
process, "parent_cpu_s": discovery, fingerprints, probes, the pool, the writer), "decode_only_cpu_s",
"ingest_cpu_per_recording_s" / "decode_only_cpu_per_recording_s" (CPU s per recording s: what bounds the rate
on any number of cores), "cpu_ratio" (decode-only CPU / ingest CPU: the ratio a schedule that kept every core
busy in both would reach; median over rounds, and "cpu_ratio_rounds"), "cores_busy" / "decode_only_cores_busy"
(CPU s / wall s), "loadavg_1m" (the machine's load before the first round: other processes' share of the
cores; "loadavg_1m_rounds" before each), "pointmap_clevel" (the dataset's Blosc zstd level,
``--pointmap-clevel``), "dataset_mb" / "pointmap_mb" (stored bytes: all / the head pointmaps), ...}``. Every
time and CPU field is the median over rounds. The recording is written with x264 ``superfast`` (CABAC, no
B-frames). Goal: ratio >= 0.8, and ingest >= 1x real time on 4 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import forkserver
from pathlib import Path

from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.frames import speculative_runs
from hommi.data.ingest.run import MAX_CHUNK_S, ingest, mp_context
from hommi.data.iphone import synthetic as syn
from hommi.data.iphone import video
from hommi.data.store import POINTMAP_CODEC_ATTR, read_json_attrs

MODES = ("writer", "workers")  # the single-writer compression first: the same-run baseline


def _decode_all(info: video.VideoInfo, threads: int) -> tuple[int, float]:
    return _decode_run(info, 0, info.n_frames - 1, threads)


def _decode_run(info: video.VideoInfo, first: int, last: int, threads: int) -> tuple[int, float]:
    t0 = time.process_time()
    n = sum(1 for _ in video.decoded_range(info, first, last, threads=threads))
    return n, time.process_time() - t0


def _mb(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6


def decode_only(infos: list[video.VideoInfo], workers: int, threads: int) -> tuple[float, int, float]:
    """(wall s, frames, CPU s of the decoding processes) to decode the videos, one process per video (opened
    and decoded as the ingest's tasks do: ``video.decoded_range``)."""
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp_context()) as pool:
        got = list(pool.map(_decode_all, infos, [threads] * len(infos)))
    return time.perf_counter() - t0, sum(n for n, _ in got), sum(c for _, c in got)


def decode_only_gop(
    infos: list[video.VideoInfo], workers: int, threads: int, cfg: IngestConfig
) -> tuple[float, int, float]:
    """The same in the ingest's task shape: every frame as whole-GOP runs of ``cfg.chunk_s`` (at most
    ``MAX_CHUNK_S``), interleaved across the videos (``frames.speculative_runs``), on a pool of ``workers``."""
    n_task = max(1, round(cfg.chunk_s * cfg.fps))
    runs = speculative_runs({str(i): v for i, v in enumerate(infos)}, n_task, max(n_task, round(MAX_CHUNK_S * cfg.fps)))
    by_cam = {str(i): v for i, v in enumerate(infos)}
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp_context()) as pool:
        futs = [
            pool.submit(_decode_run, by_cam[t.camera], int(t.sources[0]), int(t.sources[-1]), threads) for t in runs
        ]
        got = [f.result() for f in futs]
    return time.perf_counter() - t0, sum(n for n, _ in got), sum(c for _, c in got)


def _warm_forkserver() -> None:
    """Start the forkserver and wait until it has imported ``WORKER_MODULES`` (~0.6 CPU-s, ~1 s wall), so that no
    timed side pays it: ``forkserver.ensure_running`` returns before the preload is done, and the first pool's
    first fork waited for it (round 0's first side, decode-only: its ratio was ~10 % too high)."""
    mp_context()
    forkserver.ensure_running()
    with ProcessPoolExecutor(max_workers=1, mp_context=mp_context()) as pool:
        pool.submit(os.getpid).result()


def _median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=10.0, help="recording length (s)")
    ap.add_argument(
        "--workers", type=int, nargs="*", default=None, help="worker counts to measure (default: 1 and the CPU count)"
    )
    ap.add_argument("--rounds", type=int, default=3, help="alternated rounds per worker count (medians, spread)")
    ap.add_argument(
        "--encode-in",
        nargs="+",
        choices=MODES,
        default=list(MODES),
        help="ingest modes to measure (default both; without writer there is no speedup_vs_writer_encoding)",
    )
    ap.add_argument("--size", type=int, nargs=2, default=(1920, 1440), metavar=("W", "H"))
    ap.add_argument("--keep", type=Path, help="keep the recording and datasets here")
    ap.add_argument(
        "--pointmap-clevel",
        type=int,
        default=None,
        help="the datasets' pointmap Blosc zstd level (default: the config's)",
    )
    a = ap.parse_args(argv)
    if a.rounds < 1:
        ap.error("--rounds must be >= 1")
    cpus = os.cpu_count() or 1
    counts = a.workers or sorted({1, cpus})
    tmp = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="bench_ingest_"))
    try:
        src = tmp / "src"
        t0 = time.perf_counter()
        if not src.exists():
            syn.write_session(
                src, duration_s=a.duration, main_size=tuple(a.size), content="texture", crf=23, preset="superfast"
            )
        gen_s = time.perf_counter() - t0
        videos = sorted(str(p) for p in src.rglob("*_demonstration_*_rgb.mp4"))
        infos = [video.probe(p) for p in videos]
        mb = sum(Path(p).stat().st_size for p in videos) / 1e6
        _warm_forkserver()
        for w in counts:
            threads = max(1, cpus // w)
            modes = [m for m in MODES if m in a.encode_in]
            rounds = [_round(k, src, tmp, w, threads, infos, a.pointmap_clevel, modes) for k in range(a.rounds)]
            for mode in modes:
                print(json.dumps(_row(rounds, mode, w, cpus, threads, a.size, mb, gen_s)), flush=True)
    finally:
        if not a.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


def _round(
    k: int,
    src: Path,
    tmp: Path,
    w: int,
    threads: int,
    infos: list[video.VideoInfo],
    clevel: int | None,
    modes: list[str],
) -> dict:
    """One round: decode-only (both shapes) and the ingest in each mode, reversed on odd rounds."""
    r: dict = {"load": os.getloadavg()[0]}
    order = ["decode", "decode_gop", *modes]
    for step in order if k % 2 == 0 else order[::-1]:
        if step == "decode":
            r["decode"] = decode_only(infos, w, threads)
        elif step == "decode_gop":
            r["decode_gop"] = decode_only_gop(infos, w, threads, IngestConfig())
        else:
            cfg = IngestConfig(workers=w, encode_in=step, pointmap_clevel=clevel)
            out = tmp / f"ds_w{w}_{step}.zarr"
            shutil.rmtree(out, ignore_errors=True)
            t1, c1 = time.perf_counter(), time.process_time()
            res = ingest(src, out, cfg, progress=False)
            wall, parent = time.perf_counter() - t1, time.process_time() - c1
            e = res.episodes[0]
            if e.status != "written":
                raise SystemExit(f"bench recording was not written: {e.status} {e.reasons}")
            workers = sum(v for k, v in e.cpu_s.items() if k != "write")  # "write" is this process's
            r[step] = {"wall": wall, "episode": e, "out": out, "fps": cfg.fps, "parent": parent}
            r[step]["cpu"] = workers + parent
    return r


def _row(
    rounds: list[dict], mode: str, w: int, cpus: int, threads: int, size: tuple[int, int], mb: float, gen_s: float
) -> dict:
    med = _median
    last = rounds[-1][mode]
    e, out = last["episode"], last["out"]
    dur = e.steps / last["fps"]
    ing_s = [r[mode]["wall"] for r in rounds]
    ing_cpu = [r[mode]["cpu"] for r in rounds]
    dec_s = [r["decode"][0] for r in rounds]
    dec_cpu = [r["decode"][2] for r in rounds]
    gop_s = [r["decode_gop"][0] for r in rounds]
    gop_cpu = [r["decode_gop"][2] for r in rounds]
    ratio = [d / i for d, i in zip(dec_s, ing_s, strict=True)]
    ratio_gop = [d / i for d, i in zip(gop_s, ing_s, strict=True)]
    cpu_ratio = [d / i for d, i in zip(dec_cpu, ing_cpu, strict=True)]
    stages = sorted({k for r in rounds for k in r[mode]["episode"].cpu_s})
    n_dec = rounds[-1]["decode"][1]
    level = read_json_attrs(out)[POINTMAP_CODEC_ATTR]["clevel"]
    return {
        "bench": "ingest",
        "workers": w,
        "encode_in": mode,
        "cpus": cpus,
        "decode_threads": threads,
        "rounds": len(rounds),
        "duration_s": round(dur, 3),
        "main_video": f"{size[0]}x{size[1]}@60 h264 x3",
        "video_mb": round(mb, 1),
        "realtime_factor": round(med([dur / s for s in ing_s]), 3),
        "decode_only_realtime_factor": round(med([dur / s for s in dec_s]), 3),
        "ratio": round(med(ratio), 3),
        "ratio_min": round(min(ratio), 3),
        "ratio_max": round(max(ratio), 3),
        "ratio_rounds": [round(x, 3) for x in ratio],
        "decode_only_gop_realtime_factor": round(med([dur / s for s in gop_s]), 3),
        "ratio_gop": round(med(ratio_gop), 3),
        "ratio_gop_min": round(min(ratio_gop), 3),
        "ratio_gop_max": round(max(ratio_gop), 3),
        "speedup_vs_writer_encoding": round(med([r["writer"]["wall"] / r[mode]["wall"] for r in rounds]), 3)
        if "writer" in rounds[0]
        else None,
        "frames_per_s": round(med([3 * e.steps / s for s in ing_s]), 1),
        "decode_only_frames_per_s": round(med([n_dec / s for s in dec_s]), 1),
        "ingest_wall_s": round(med(ing_s), 2),
        "decode_wall_s": round(med(dec_s), 2),
        "decode_gop_wall_s": round(med(gop_s), 2),
        "episode_s": round(med([r[mode]["episode"].seconds for r in rounds]), 2),
        "cpu_s": {k: round(med([r[mode]["episode"].cpu_s.get(k, 0.0) for r in rounds]), 2) for k in stages},
        "ingest_cpu_s": round(med(ing_cpu), 2),
        "parent_cpu_s": round(med([r[mode]["parent"] for r in rounds]), 2),
        "decode_only_cpu_s": round(med(dec_cpu), 2),
        "decode_only_gop_cpu_s": round(med(gop_cpu), 2),
        "ingest_cpu_per_recording_s": round(med(ing_cpu) / dur, 3),
        "decode_only_cpu_per_recording_s": round(med(dec_cpu) / dur, 3),
        "cpu_ratio": round(med(cpu_ratio), 3),
        "cpu_ratio_rounds": [round(x, 3) for x in cpu_ratio],
        "cores_busy": round(med([c / s for c, s in zip(ing_cpu, ing_s, strict=True)]), 2),
        "decode_only_cores_busy": round(med([c / s for c, s in zip(dec_cpu, dec_s, strict=True)]), 2),
        "decode_only_gop_cores_busy": round(med([c / s for c, s in zip(gop_cpu, gop_s, strict=True)]), 2),
        "loadavg_1m": round(rounds[0]["load"], 2),
        "loadavg_1m_rounds": [round(r["load"], 2) for r in rounds],
        "pointmap_clevel": level,
        "dataset_mb": round(_mb(out), 2),
        "pointmap_mb": round(_mb(out / "data" / "pointmap_head"), 2),
        "generate_s": round(gen_s, 1),
    }


if __name__ == "__main__":
    raise SystemExit(main())
