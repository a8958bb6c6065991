"""``make bench-ingest``: ingest throughput on a generated 3-phone recording (1920x1440 @ 60 Hz H.264 main video per
phone, 640x480 ultrawide at 10 Hz, 256x192 depth), against decoding the same three videos alone in the same run.

Two JSON lines per worker count (``--workers``, default 1 and the CPU count), one per ``encode_in``: ``writer``
(the single writer process compresses every frame: the same-run baseline) then ``workers`` (the default):
``{"bench": "ingest", "workers", "encode_in", "speedup_vs_writer_encoding", "cpu_s" (per stage), "duration_s",
"realtime_factor" (recording s / ingest wall s),
"decode_only_realtime_factor" (recording s / wall s to decode the three main videos, one process per video,
``workers`` at a time, no conversion), "ratio" (ingest / decode-only), "frames_per_s" (main-video frames ingested
per wall second), "episode_s", "ingest_cpu_s" (the stages' process CPU s, every process), "decode_only_cpu_s",
"cpu_ratio" (decode-only CPU / ingest CPU: the ratio a schedule that kept every core busy in both would reach),
"cores_busy" / "decode_only_cores_busy" (CPU s / wall s), "loadavg_1m" (the machine's load before the
decode-only run: other processes' share of the cores), "pointmap_clevel" (the dataset's Blosc zstd level,
``--pointmap-clevel``), "dataset_mb" / "pointmap_mb" (stored bytes: all / the head pointmaps), ...}``. The
recording is written with x264 ``superfast`` (CABAC, no B-frames). Goal: ratio >= 0.8, and ingest >= 1x real
time on 4 cores.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import av

from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.run import ingest, mp_context
from hommi.data.iphone import synthetic as syn
from hommi.data.store import POINTMAP_CODEC_ATTR, read_json_attrs


def _decode_all(path: str, threads: int) -> tuple[int, float]:
    t0 = time.process_time()
    n = 0
    with av.open(path) as c:
        s = c.streams.video[0]
        if threads > 0:
            s.thread_type = "AUTO"
            s.thread_count = threads
        for _ in c.decode(s):
            n += 1
    return n, time.process_time() - t0


def _mb(path: Path) -> float:
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) / 1e6


def decode_only(paths: list[str], workers: int, threads: int) -> tuple[float, int, float]:
    """(wall s, frames, CPU s of the decoding processes) to decode ``paths``, one process per video."""
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers, mp_context=mp_context()) as pool:
        got = list(pool.map(_decode_all, paths, [threads] * len(paths)))
    return time.perf_counter() - t0, sum(n for n, _ in got), sum(c for _, c in got)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=10.0, help="recording length (s)")
    ap.add_argument(
        "--workers", type=int, nargs="*", default=None, help="worker counts to measure (default: 1 and the CPU count)"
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
        mb = sum(Path(p).stat().st_size for p in videos) / 1e6
        for w in counts:
            threads = max(1, cpus // w)
            load = os.getloadavg()[0]
            dec_s, n_dec, dec_cpu = decode_only(videos, w, threads)
            wall: dict[str, float] = {}
            for mode in ("writer", "workers"):  # the single-writer compression first: the same-run baseline
                cfg = IngestConfig(workers=w, encode_in=mode, pointmap_clevel=a.pointmap_clevel)
                out = tmp / f"ds_w{w}_{mode}.zarr"
                shutil.rmtree(out, ignore_errors=True)
                t1 = time.perf_counter()
                res = ingest(src, out, cfg, progress=False)
                ing_s = wall[mode] = time.perf_counter() - t1
                e = res.episodes[0]
                if e.status != "written":
                    raise SystemExit(f"bench recording was not written: {e.status} {e.reasons}")
                dur = e.steps / cfg.fps
                level = read_json_attrs(out)[POINTMAP_CODEC_ATTR]["clevel"]
                ing_cpu = sum(e.cpu_s.values())
                row = {
                    "bench": "ingest",
                    "workers": w,
                    "encode_in": mode,
                    "cpus": cpus,
                    "decode_threads": threads,
                    "duration_s": round(dur, 3),
                    "main_video": f"{a.size[0]}x{a.size[1]}@60 h264 x3",
                    "video_mb": round(mb, 1),
                    "realtime_factor": round(dur / ing_s, 3),
                    "decode_only_realtime_factor": round(dur / dec_s, 3),
                    "ratio": round(dec_s / ing_s, 3),
                    "speedup_vs_writer_encoding": round(wall["writer"] / ing_s, 3),
                    "frames_per_s": round(3 * e.steps / ing_s, 1),
                    "decode_only_frames_per_s": round(n_dec / dec_s, 1),
                    "ingest_wall_s": round(ing_s, 2),
                    "decode_wall_s": round(dec_s, 2),
                    "episode_s": round(e.seconds, 2),
                    "cpu_s": {k: round(v, 2) for k, v in e.cpu_s.items()},
                    "ingest_cpu_s": round(ing_cpu, 2),
                    "decode_only_cpu_s": round(dec_cpu, 2),
                    "cpu_ratio": round(dec_cpu / ing_cpu, 3),
                    "cores_busy": round(ing_cpu / ing_s, 2),
                    "decode_only_cores_busy": round(dec_cpu / dec_s, 2),
                    "loadavg_1m": round(load, 2),
                    "pointmap_clevel": level,
                    "dataset_mb": round(_mb(out), 2),
                    "pointmap_mb": round(_mb(out / "data" / "pointmap_head"), 2),
                    "generate_s": round(gen_s, 1),
                }
                print(json.dumps(row), flush=True)
    finally:
        if not a.keep:
            shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
