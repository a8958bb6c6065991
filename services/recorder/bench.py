"""Recorder benchmark: CPU per MB written and the highest sustained rate of three camera streams, each against a
baseline measured in the same run. One JSON object per line on stdout.

    python -m services.recorder.bench [--mb 120] [--seconds 2] [--rates 30,90,180,360,540,720,1080]

1. ``record_write``: the recorder's writer path (envelope parse, MCAP chunking, flush per chunk) on encoded
   CameraFrames of the three cameras (head 512x512 RGB, wrists 224x224 RGB; random pixels, so compression is a
   worst case) vs the baseline: writing the same bytes to a file with ``f.write`` and the same flushes.
2. ``record_rate``: a router process, the recorder CLI as a child, and this process publishing the three streams at
   ``r`` frame sets per second (each stream at ``r`` Hz) for ``--seconds``; the recorder's CPU time comes from the
   kernel (``wait4`` at exit minus ``/proc`` at the first sample: start-up excluded, drain and close included).
   Sustained = every published sample recorded, none dropped, the publisher on schedule; a publisher that misses
   its schedule (90 %) twice ends the ladder as ``limited_by: publisher`` (the recorder was not the limit). The
   baseline is a null subscriber (``--null-sink``: copies each payload out, counts bytes, writes nothing).
   Files go to the system temp directory (on this machine the root disk, page cache; ``--fsync`` is not used).
3. The default deployment's stream mix. Its source: ``--from run.mcap`` (e.g. a ``make record`` of ``make up``),
   or else a recording this bench makes first: ``deploy/lockstep.yaml`` (``deploy/sim.yaml``'s scene, cameras and
   policy; lockstep, so every configured stream is produced at its configured rate whatever this machine's load)
   for ``--deployment-s`` seconds of sim time, recorded by the recorder CLI. Rates are per second of robot time
   (the messages' publish times); ``clock/**`` (lockstep only) is left out.

   - ``record_deployment``: the traffic written again through the writer with the default storage (compact +
     zstd) and with the old default (raw payloads, no compression) as the baseline, in the same run: file MB and
     writer CPU per second of robot time, the ratios, whether reading the compact file back gives the recorded
     bytes, and the stored MB/s per topic.
   - ``record_zstd``: the chunks of that compact file compressed again with the default (level -10, chunk-wide
     window), the previous default (-3), the library's old default (``zstandard.compress``: level 3, 2 MB window)
     and alternatives.
   - ``record_deployment_live``: a router, the recorder CLI as a child, and this process publishing the traffic
     at its robot-time schedule (1x): the recorder's cores (kernel CPU time, start-up excluded, drain and close
     included; p50/p99 over 1 s windows from ``/proc``), its file's MB per second of robot time, drops.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from common import codec
from common.config import read_yaml
from common.keys import Keys
from common.schemas import CameraFrame, Intrinsics
from recording.writer import ZSTD_LEVEL, Received, RecordingWriter, zstd_compressor

KEYS = Keys("rby1")
CAMS = (("head", 512), ("wrist_left", 224), ("wrist_right", 224))
REPO = Path(__file__).resolve().parents[2]
MB = 1e6


def frame_sets(n: int, seed: int = 0) -> list[list[tuple[str, bytes]]]:
    """``n`` sets of (key, encoded CameraFrame) for the three cameras, random pixels."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        s = []
        for cam, px in CAMS:
            f = CameraFrame(
                camera_id=cam,
                seq=i,
                capture_ns=i * 50_000_000,
                receive_ns=i * 50_000_000 + 30_000_000,
                encoding="rgb8",
                intrinsics=Intrinsics(width=px, height=px, fx=px / 2, fy=px / 2, cx=px / 2, cy=px / 2),
                T_base_camera=np.array([0.1, 0.0, 1.2, 1.0, 0.0, 0.0, 0.0]),
                data=rng.integers(0, 256, (px, px, 3), dtype=np.uint8),
            )
            s.append((KEYS.camera(cam, "rgb"), codec.encode(f)))
        out.append(s)
    return out


# ---------------------------------------------------------------------------------------------- 1. write path
def _write_mcap(sets: list[list[tuple[str, bytes]]], n: int, path: Path, compression: str) -> tuple[float, float]:
    w = RecordingWriter(path, compression=compression)  # type: ignore[arg-type]
    c0, t0 = time.process_time(), time.perf_counter()
    for i in range(n):
        for key, payload in sets[i % len(sets)]:
            w.add(Received(key, payload, i, "application/msgpack"))
    w.close()
    return time.process_time() - c0, time.perf_counter() - t0


def _write_raw(sets: list[list[tuple[str, bytes]]], n: int, path: Path, flush_bytes: int) -> tuple[float, float]:
    """The baseline: the same bytes with ``f.write``, flushed as often as the recorder ends chunks."""
    c0, t0 = time.process_time(), time.perf_counter()
    pending = 0
    with open(path, "wb") as f:
        for i in range(n):
            for _, payload in sets[i % len(sets)]:
                f.write(payload)
                pending += len(payload)
                if pending >= flush_bytes:
                    f.flush()
                    pending = 0
    return time.process_time() - c0, time.perf_counter() - t0


def bench_write(
    sets: list[list[tuple[str, bytes]]], total_mb: float, tmp: Path, compression: str, repeats: int = 3
) -> dict[str, Any]:
    """Median over ``repeats`` of (baseline, recorder) pairs, interleaved so both see the same page-cache state."""
    set_bytes = sum(len(p) for _, p in sets[0])
    n = max(1, int(total_mb * MB / set_bytes / repeats))
    payload_mb = n * set_bytes / MB
    rec, raw, size = [], [], 0
    for _ in range(repeats):
        raw.append(_write_raw(sets, n, tmp / "raw.bin", 4 << 20))
        (tmp / "raw.bin").unlink()
        rec.append(_write_mcap(sets, n, tmp / "w.mcap", compression))
        size = (tmp / "w.mcap").stat().st_size
        (tmp / "w.mcap").unlink()
    cpu, wall = (float(np.median([r[i] for r in rec])) for i in (0, 1))
    raw_cpu, raw_wall = (float(np.median([r[i] for r in raw])) for i in (0, 1))
    return {
        "bench": "record_write",
        "compression": compression,
        "payload_mb": round(payload_mb, 1),
        "file_mb": round(size / MB, 1),
        "repeats": repeats,
        "cpu_ms_per_mb": round(cpu / payload_mb * 1e3, 3),
        "wall_ms_per_mb": round(wall / payload_mb * 1e3, 3),
        "baseline_raw_write_cpu_ms_per_mb": round(raw_cpu / payload_mb * 1e3, 3),
        "baseline_raw_write_wall_ms_per_mb": round(raw_wall / payload_mb * 1e3, 3),
        "overhead_cpu_ms_per_mb": round((cpu - raw_cpu) / payload_mb * 1e3, 3),
        "frame_sets_per_s_one_core": round(n / cpu, 1) if cpu > 0 else None,
    }


# ---------------------------------------------------------------------------------------------- 3. deployment mix
_RECORD = [sys.executable, "-m", "services.recorder.record"]


def make_deployment_recording(tmp: Path, sim_s: float) -> Path:
    """Record ``sim_s`` seconds of ``deploy/lockstep.yaml`` on a free port with the recorder CLI (see above)."""
    port = _free_port()
    cfg = read_yaml(REPO / "deploy" / "lockstep.yaml")
    cfg["common"]["zenoh"]["connect"] = [f"tcp/127.0.0.1:{port}"]
    cfg["router"]["listen"] = [f"tcp/127.0.0.1:{port}"]
    conf = tmp / "deployment.yaml"
    conf.write_text(yaml.safe_dump(cfg))
    out = tmp / "deployment.mcap"
    env = {**_env(), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    with _router(port):
        rec = subprocess.Popen(
            [*_RECORD, "--config", str(conf), "--out", str(out), "--set", "log_level=warning"],
            cwd=REPO,
            env=env,
            stdout=subprocess.DEVNULL,
        )
        try:
            with _session(port) as s:
                _wait_token(s, "recorder", rec)  # type: ignore[arg-type]
            launch = [sys.executable, "-m", "deploy.launch", "--config", str(conf), "--duration", str(sim_s)]
            r = subprocess.run(
                [*launch, "--external-router"],
                check=False,
                cwd=REPO,
                env=env,
                capture_output=True,
                text=True,
                timeout=900,
            )
            if r.returncode != 0:
                raise SystemExit(f"the deployment run failed (rc {r.returncode}):\n{r.stderr[-2000:]}")
        finally:
            rec.send_signal(signal.SIGINT)
            try:
                rec.wait(60)
            except subprocess.TimeoutExpired:
                rec.kill()
                rec.wait()
    return out


def deployment_messages(src: Path) -> tuple[list[tuple[Received, int]], float]:
    """The recording's messages but ``clock/**`` as (sample, publish time), and its robot-time span (s): the
    publish times of ``state/robot`` (every deployment has it), else of every message."""
    from recording.reader import RecordingReader

    clock = KEYS.clock
    msgs = [
        (Received(m.topic, m.data, m.log_time, "application/msgpack"), m.publish_time)
        for m in RecordingReader(src).messages()
        if m.topic != clock and not m.topic.startswith(clock + "/")
    ]
    if len(msgs) < 2:
        raise SystemExit(f"{src}: fewer than two messages")
    state = [t for m, t in msgs if m.key == KEYS.robot_state] or [t for _, t in msgs]
    return msgs, (max(state) - min(state)) / 1e9


def bench_from_file(src: Path, tmp: Path, repeats: int = 3) -> dict[str, Any]:
    from recording.reader import RecordingReader

    pairs, span_s = deployment_messages(src)
    msgs = [m for m, _ in pairs]
    payload = sum(len(m.payload) for m in msgs)

    def write(compact: bool, compression: str) -> tuple[float, int, dict[str, int]]:
        out = tmp / f"dep-{compact}-{compression}.mcap"
        c0 = time.process_time()
        w = RecordingWriter(out, compact=compact, compression=compression)  # type: ignore[arg-type]
        for m in msgs:
            w.add(m)
        w.close()
        return time.process_time() - c0, out.stat().st_size, {}

    ours, base = [], []
    for _ in range(repeats):
        base.append(write(False, "none"))
        ours.append(write(True, "zstd"))
    stored: dict[str, int] = {}
    hz: dict[str, int] = {}
    back = RecordingReader(tmp / "dep-True-zstd.mcap").messages()
    identical = True
    for a, b in zip(back, msgs, strict=True):
        identical = identical and a.data == b.payload
        short = a.topic.removeprefix(KEYS.prefix + "/")
        stored[short] = stored.get(short, 0) + a.stored_bytes
        hz[short] = hz.get(short, 0) + 1
    cpu, size = float(np.median([o[0] for o in ours])), ours[-1][1]
    bcpu, bsize = float(np.median([b[0] for b in base])), base[-1][1]
    return {
        "bench": "record_deployment",
        "source": str(src),
        "robot_s": round(span_s, 2),
        "messages": len(msgs),
        "payload_mb_per_s": round(payload / MB / span_s, 1),
        "ours": f"compact + zstd level {ZSTD_LEVEL}, chunk-wide window (default)",
        "ours_file_mb_per_s": round(size / MB / span_s, 2),
        "ours_writer_cores": round(cpu / span_s, 3),
        "baseline": "raw payloads, no compression (the old default)",
        "baseline_file_mb_per_s": round(bsize / MB / span_s, 2),
        "baseline_writer_cores": round(bcpu / span_s, 3),
        "size_ratio": round(bsize / size, 2),
        "cpu_ratio": round(cpu / bcpu, 2) if bcpu > 0 else None,
        "byte_identical": identical,
        "repeats": repeats,
        "topic_hz": {k: round(v / span_s, 1) for k, v in sorted(hz.items())},
        "topic_stored_mb_per_s": {
            k: round(v / MB / span_s, 3) for k, v in sorted(stored.items(), key=lambda kv: -kv[1])
        },
    }


def bench_zstd(compact_file: Path, span_s: float, repeats: int = 3) -> dict[str, Any]:
    """The chunks of ``compact_file`` compressed again with each candidate (median CPU of ``repeats``)."""
    import lz4.frame
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    chunks: list[bytes] = []
    with open(compact_file, "rb") as f:
        for rec in StreamReader(f, emit_chunks=True).records:
            if isinstance(rec, Chunk):
                raw = rec.data
                if rec.compression == "zstd":
                    raw = zstandard.decompress(rec.data, max_output_size=rec.uncompressed_size)
                elif rec.compression == "lz4":
                    raw = lz4.frame.decompress(rec.data)
                chunks.append(raw)
    chunk_bytes = 4 << 20
    cands: dict[str, Any] = {
        f"zstd {ZSTD_LEVEL}, chunk-wide window (default)": zstd_compressor(ZSTD_LEVEL, chunk_bytes).compress,  # type: ignore[attr-defined]
        "zstd -3, chunk-wide window (the previous default)": zstd_compressor(-3, chunk_bytes).compress,  # type: ignore[attr-defined]
        "zstandard.compress (level 3, 2 MB window; the old default)": zstandard.compress,
        "zstd 3, chunk-wide window": zstd_compressor(3, chunk_bytes).compress,  # type: ignore[attr-defined]
        "zstd 2, chunk-wide window": zstd_compressor(2, chunk_bytes).compress,  # type: ignore[attr-defined]
        "lz4": lz4.frame.compress,
    }
    cpu: dict[str, list[float]] = {k: [] for k in cands}
    size: dict[str, int] = {}
    for _ in range(repeats):
        for name, fn in cands.items():
            c0 = time.process_time()
            size[name] = sum(len(fn(c)) for c in chunks)
            cpu[name].append(time.process_time() - c0)
    mb_in = sum(len(c) for c in chunks) / MB
    return {
        "bench": "record_zstd",
        "source": str(compact_file.name),
        "chunks": len(chunks),
        "chunk_input_mb_per_s": round(mb_in / span_s, 2),
        "file_mb_per_s": {k: round(v / MB / span_s, 2) for k, v in size.items()},
        "compress_cores": {k: round(float(np.median(v)) / span_s, 4) for k, v in cpu.items()},
        "compress_ms_per_mb_in": {k: round(float(np.median(v)) / mb_in * 1e3, 3) for k, v in cpu.items()},
        "repeats": repeats,
    }


def _schedule(pairs: list[tuple[Received, int]]) -> list[tuple[Received, int]]:
    """(sample, when to publish it) in time order: its publish time where that lies in the recording's robot-time
    span (``state/robot``, 1 s margin), else the time of the message before it in file order (a message without a
    stamp has its receive time as publish time, another clock than a lockstep run's sim time)."""
    state = [t for m, t in pairs if m.key == KEYS.robot_state] or [t for _, t in pairs]
    lo, hi = min(state) - 1_000_000_000, max(state) + 1_000_000_000
    out, last = [], lo
    for m, t in pairs:
        if lo <= t <= hi:
            last = t
        out.append((m, last))
    return sorted(out, key=lambda p: p[1])


def bench_deployment_live(
    pairs: list[tuple[Received, int]], span_s: float, tmp: Path, sets: tuple[str, ...] = ()
) -> dict[str, Any]:
    """Publish the traffic at its robot-time schedule into the recorder CLI (through a router); ``sets``: extra
    ``--set`` overrides of the recorder (e.g. ``compression=lz4``)."""
    import zenoh

    out = tmp / "live.mcap"
    pairs = _schedule(pairs)
    port = _free_port()
    connect = f"zenoh.connect=['tcp/127.0.0.1:{port}']"
    args = ["-m", "services.recorder.record", "--out", str(out), "--set", connect, "--set", "log_level=warning"]
    for kv in sets:
        args += ["--set", kv]
    with _router(port):
        p = subprocess.Popen([sys.executable, *args], cwd=REPO, env=_env(), stdout=subprocess.PIPE, text=True)
        try:
            with _session(port) as s:
                _wait_token(s, "recorder", p)
                pubs = {
                    k: s.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK)
                    for k in {m.key for m, _ in pairs}
                }
                time.sleep(0.5)  # let the declarations settle
                c_start = _proc_cpu_s(p.pid)
                t0, pub0 = time.monotonic(), pairs[0][1]
                samples: list[tuple[float, float]] = [(t0, c_start)]
                late = 0
                for m, t in pairs:
                    due = t0 + (t - pub0) / 1e9
                    now = time.monotonic()
                    if due > now:
                        time.sleep(due - now)
                    elif now - due > 0.1:
                        late += 1
                    pubs[m.key].put(m.payload)
                    if time.monotonic() - samples[-1][0] >= 1.0:
                        samples.append((time.monotonic(), _proc_cpu_s(p.pid)))
                elapsed = time.monotonic() - t0
                for pub in pubs.values():
                    pub.undeclare()
                time.sleep(0.3)
            p.send_signal(signal.SIGINT)
            _, status, ru = os.wait4(p.pid, 0)
            p.returncode = os.waitstatus_to_exitcode(status)
            stdout = p.stdout.read() if p.stdout else ""
        finally:
            if p.poll() is None:
                p.kill()
                p.wait()
    res = json.loads(stdout.strip().splitlines()[-1])
    cpu = ru.ru_utime + ru.ru_stime - c_start
    per_s = [(c1 - c0) / (t1 - t0) for (t0, c0), (t1, c1) in itertools.pairwise(samples) if t1 > t0]
    size = int(res["file_bytes"])
    if out.exists():
        out.unlink()
    return {
        "bench": "record_deployment_live",
        "recorder_sets": list(sets),
        "robot_s": round(span_s, 2),
        "published": len(pairs),
        "received": int(res["received"]),
        "written": int(res["written"]),
        "dropped": int(res["dropped"]),
        "publish_wall_s": round(elapsed, 2),
        "published_late_100ms": late,
        "file_mb_per_s": round(size / MB / span_s, 2),
        "recorder_cores": round(cpu / elapsed, 3),
        "recorder_cores_p50": round(float(np.percentile(per_s, 50)), 3) if per_s else None,
        "recorder_cores_p99": round(float(np.percentile(per_s, 99)), 3) if per_s else None,
        "load_avg_1m": round(os.getloadavg()[0], 2),
    }


# ---------------------------------------------------------------------------------------------- 2. live rate
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _env() -> dict[str, str]:
    e = dict(os.environ)
    e["PYTHONPATH"] = str(REPO) + os.pathsep + e.get("PYTHONPATH", "")
    return e


@contextlib.contextmanager
def _router(port: int) -> Iterator[None]:
    p = subprocess.Popen(
        [sys.executable, "-m", "deploy.router", "--set", f"listen=tcp/127.0.0.1:{port}"],
        cwd=REPO,
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 10
        while True:
            with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.2):
                break
            if time.monotonic() > deadline:
                raise RuntimeError("router did not start")
            time.sleep(0.05)
        yield
    finally:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _session(port: int):  # type: ignore[no-untyped-def]
    import zenoh

    from common.config import ZenohConfig
    from common.service import zenoh_config

    return zenoh.open(zenoh_config(ZenohConfig(mode="client", connect=[f"tcp/127.0.0.1:{port}"])))


def _wait_token(s: Any, name: str, p: subprocess.Popen[str], timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not any(r.ok is not None for r in s.liveliness().get(KEYS.live(name), timeout=0.5)):
        if p.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"{name} did not start (rc {p.poll()})")


def _publish(s: Any, sets: list[list[tuple[str, bytes]]], rate_hz: float, seconds: float) -> tuple[int, float]:
    import zenoh

    pubs = {k: s.declare_publisher(k, congestion_control=zenoh.CongestionControl.BLOCK) for k, _ in sets[0]}
    n = int(rate_hz * seconds)
    t0 = time.monotonic()
    sent = 0
    for i in range(n):
        due = t0 + i / rate_hz
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        for key, payload in sets[i % len(sets)]:
            pubs[key].put(payload)
            sent += 1
    elapsed = time.monotonic() - t0
    for p in pubs.values():
        p.undeclare()
    return sent, elapsed


def trial(
    port: int, sets: list[list[tuple[str, bytes]]], rate_hz: float, seconds: float, sink: str, tmp: Path
) -> dict[str, Any]:
    out = tmp / "rate.mcap"
    connect = f"zenoh.connect=['tcp/127.0.0.1:{port}']"
    if sink == "recorder":
        args = ["-m", "services.recorder.record", "--out", str(out), "--key", "sensors/**", "--set", connect]
        args += ["--set", "log_level=warning"]
        token = "recorder"
    else:
        args = ["-m", "services.recorder.bench", "--null-sink", str(port)]
        token = "bench_sink"
    p = subprocess.Popen([sys.executable, *args], cwd=REPO, env=_env(), stdout=subprocess.PIPE, text=True)
    try:
        with _session(port) as s:
            _wait_token(s, token, p)
            time.sleep(0.2)  # let the subscriber's declaration reach the router (it precedes the token)
            startup_cpu = _proc_cpu_s(p.pid)
            sent, elapsed = _publish(s, sets, rate_hz, seconds)
            time.sleep(0.3)  # in-flight samples
        p.send_signal(signal.SIGINT)
        _, status, ru = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
        stdout = p.stdout.read() if p.stdout else ""
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    res = json.loads(stdout.strip().splitlines()[-1])
    cpu = ru.ru_utime + ru.ru_stime - startup_cpu  # from the first sample to the clean exit
    set_bytes = sum(len(b) for _, b in sets[0])
    mb = sent / len(sets[0]) * set_bytes / MB
    achieved = sent / len(sets[0]) / (elapsed + 1 / rate_hz)
    received, dropped = int(res["received"]), int(res.get("dropped", 0))
    if out.exists():
        out.unlink()
    return {
        "bench": "record_rate",
        "sink": sink,
        "target_hz": rate_hz,
        "achieved_hz": round(achieved, 1),
        "mb_per_s": round(mb / elapsed, 1),
        "published": sent,
        "received": received,
        "dropped": dropped,
        "cpu_s": round(cpu, 3),
        "cpu_ms_per_mb": round(cpu / mb * 1e3, 3) if mb else None,
        "sustained": received == sent and dropped == 0 and achieved >= 0.9 * rate_hz,
        "limited_by": "" if achieved >= 0.9 * rate_hz else "publisher",
    }


def _proc_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a live process so far (Linux /proc; 0 elsewhere)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def bench_rate(
    sets: list[list[tuple[str, bytes]]], rates: list[float], seconds: float, tmp: Path
) -> Iterator[dict[str, Any]]:
    port = _free_port()
    best: dict[str, float] = {}
    limit: dict[str, str] = {}
    with _router(port):
        for sink in ("null", "recorder"):
            limit[sink] = "not reached (highest rate tried)"
            for r in rates:
                res = trial(port, sets, r, seconds, sink, tmp)
                if res["limited_by"]:  # the publisher missed its schedule (a shared machine): try once more
                    yield res
                    res = trial(port, sets, r, seconds, sink, tmp)
                yield res
                if not res["sustained"]:
                    limit[sink] = f"publisher could not keep {r} Hz" if res["limited_by"] else f"drops at {r} Hz"
                    break
                best[sink] = r
    set_mb = sum(len(b) for _, b in sets[0]) / MB
    yield {
        "bench": "record_rate_max",
        "streams": "head 512x512 rgb8 + 2 wrists 224x224 rgb8, each at the rate",
        "frame_set_mb": round(set_mb, 3),
        "recorder_max_sustained_hz": best.get("recorder", 0.0),
        "baseline_null_subscriber_max_hz": best.get("null", 0.0),
        "recorder_mb_per_s_at_max": round(best.get("recorder", 0.0) * set_mb, 1),
        "recorder_limit": limit.get("recorder", ""),
        "baseline_limit": limit.get("null", ""),
        "rates_tried": rates,
    }


# ---------------------------------------------------------------------------------------------- null sink
def null_sink(port: int) -> None:
    """Subscribe to the cameras, count samples and bytes, print JSON on SIGINT (the transport baseline)."""
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    count = [0, 0]
    lock = threading.Lock()

    def cb(sample: Any) -> None:
        n = len(sample.payload.to_bytes())  # the same copy the recorder makes
        with lock:
            count[0] += 1
            count[1] += n

    s = _session(port)
    sub = s.declare_subscriber(KEYS.cameras, cb)
    token = s.liveliness().declare_token(KEYS.live("bench_sink"))
    stop.wait()
    token.undeclare()
    sub.undeclare()
    s.close()
    print(json.dumps({"received": count[0], "bytes": count[1], "dropped": 0}), flush=True)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m services.recorder.bench", description=__doc__.split("\n\n")[0])
    ap.add_argument("--mb", type=float, default=120.0, help="payload MB for the write benchmark")
    ap.add_argument("--seconds", type=float, default=2.0, help="publishing time per rate trial")
    ap.add_argument("--rates", default="30,90,180,360,540,720,1080", help="frame-set rates to try (Hz), ascending")
    ap.add_argument("--skip-rate", action="store_true", help="only the write benchmark")
    ap.add_argument("--from", dest="src", type=Path, help="the deployment rows' source (default: record one)")
    ap.add_argument("--deployment-s", type=float, default=10.0, help="sim seconds of the deployment recording")
    ap.add_argument("--skip-deployment", action="store_true", help="no deployment rows")
    ap.add_argument("--null-sink", type=int, metavar="PORT", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.null_sink:
        null_sink(args.null_sink)
        return
    sets = frame_sets(4)
    with tempfile.TemporaryDirectory(prefix="hommi-bench-record-") as d:
        tmp = Path(d)
        if not args.skip_deployment:
            src = args.src if args.src is not None else make_deployment_recording(tmp, args.deployment_s)
            row = bench_from_file(src, tmp)
            print(json.dumps(row), flush=True)
            print(json.dumps(bench_zstd(tmp / "dep-True-zstd.mcap", row["robot_s"])), flush=True)
            pairs, span_s = deployment_messages(src)
            print(json.dumps(bench_deployment_live(pairs, span_s, tmp)), flush=True)
        for comp in ("none", "lz4", "zstd"):
            print(json.dumps(bench_write(sets, args.mb, tmp, comp)), flush=True)
        if not args.skip_rate:
            rates = [float(x) for x in args.rates.split(",") if x]
            for res in bench_rate(sets, rates, args.seconds, tmp):
                print(json.dumps(res), flush=True)


if __name__ == "__main__":
    main()
