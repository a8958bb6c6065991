"""The recorder: a zenoh client that writes every sample of a key expression to MCAP.

    python -m services.recorder.record --config deploy/sim.yaml [--out run.mcap] [--key EXPR] [--duration S]

zenoh callback (copy the payload, stamp ``time.monotonic_ns()``) -> ``BoundedQueue`` (never blocks, drops are
counted per key) -> one writer thread -> ``RecordingWriter`` (chunked, flushed per chunk). File metadata:
``hommi`` (project version, git commit, host, the resolved recorder config, the deployment file), ``policy_meta``
(the policy server's ``policy/meta`` answer, fetched whenever its liveliness token appears; the reply is also
recorded as a message on ``policy/meta``) and, on a clean stop, ``recorder_stats`` (received, written, dropped).
The recorder declares ``live/recorder`` once it is subscribed and answers ``health/recorder``. SIGINT/SIGTERM
stop it cleanly: undeclare, close the zenoh session, drain the queue, write the summary. A SIGKILL loses at most
the chunk in progress. The last stdout line is a JSON summary.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as dt
import json
import logging
import signal
import sys
import threading
import time
from collections import deque
from pathlib import Path
from typing import Any

import zenoh

from common import codec
from common.config import load_config
from common.errors import DecodeError, HommiError
from common.keys import Keys
from common.logging import setup_logging
from common.schemas import Health, PolicyMeta
from common.service import ENCODING, reply_with, zenoh_config
from recording.provenance import provenance
from recording.writer import Received, RecordingWriter
from services.recorder.bounded_queue import BoundedQueue
from services.recorder.config import RecorderConfig
from services.recorder.keysel import resolve_key

NAME = "recorder"
log = logging.getLogger("hommi.recorder")


def default_out(robot_id: str) -> str:
    return f"rec-{robot_id}-{dt.datetime.now(dt.UTC).strftime('%Y%m%dT%H%M%SZ')}.mcap"


class Recorder:
    """Records ``cfg.key`` from an open zenoh ``session`` into ``path`` until ``stop()``."""

    def __init__(
        self,
        cfg: RecorderConfig,
        session: zenoh.Session,
        path: str | Path,
        *,
        file_meta: dict[str, str] | None = None,
    ) -> None:
        self.cfg = cfg
        self.session = session
        self.keys = Keys(cfg.robot_id)
        self.key = resolve_key(self.keys, cfg.key) if cfg.key else self.keys.all
        self.queue = BoundedQueue(cfg.queue_max_messages, cfg.queue_max_bytes)
        self.writer = RecordingWriter(
            path,
            chunk_bytes=cfg.chunk_bytes,
            chunk_max_s=cfg.chunk_max_s,
            compression=cfg.compression,
            zstd_level=cfg.zstd_level,
            compact=cfg.compact,
            fsync=cfg.fsync,
        )
        self.path = self.writer.path
        meta = {**provenance(), "robot_id": cfg.robot_id, "key": self.key, "recorder_config": cfg.model_dump_json()}
        self.writer.add_metadata("hommi", {**meta, **(file_meta or {})})
        self.failed = ""
        self.model_id = ""
        self.started = time.monotonic()
        self._control: deque[tuple[str, Any]] = deque()  # metadata and meta messages: never dropped
        self._stop = threading.Event()
        self._meta_wanted = threading.Event()
        self._thread = threading.Thread(target=self._write_loop, name="recorder-writer", daemon=True)
        self._meta_thread = threading.Thread(target=self._meta_loop, name="recorder-meta", daemon=True)
        self._decls: list[Any] = []
        self._token: Any = None

    # ------------------------------------------------------------------------------------------ zenoh side
    def start(self) -> None:
        self._thread.start()
        self._meta_thread.start()
        self._decls.append(self.session.declare_subscriber(self.key, self._on_sample))
        live = self.keys.live(self.cfg.policy_service)
        self._decls.append(self.session.liveliness().declare_subscriber(live, self._on_live, history=True))
        self._decls.append(self.session.declare_queryable(self.keys.health(NAME), self._on_health))
        self._token = self.session.liveliness().declare_token(self.keys.live(NAME))
        log.info("recording", extra={"key": self.key, "out": str(self.path)})

    def _on_sample(self, sample: zenoh.Sample) -> None:
        t = time.monotonic_ns()
        key = str(sample.key_expr)
        if self.failed:
            self.queue.drop(key)
            return
        self.queue.put(Received(key, sample.payload.to_bytes(), t, str(sample.encoding)))

    def _on_live(self, sample: zenoh.Sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._meta_wanted.set()  # the query runs on its own thread: never call zenoh from a callback

    def _meta_loop(self) -> None:
        while not self._stop.is_set():
            if not self._meta_wanted.wait(0.2):
                continue
            self._meta_wanted.clear()
            with contextlib.suppress(Exception):  # a session closing under us ends the loop
                self._fetch_meta()

    def _fetch_meta(self) -> None:
        for reply in self.session.get(self.keys.policy_meta, timeout=self.cfg.meta_timeout_s):
            if reply.ok is None:
                continue
            payload = reply.ok.payload.to_bytes()
            try:
                meta = codec.decode(payload, PolicyMeta)
            except DecodeError as e:
                log.warning("bad policy meta", extra={"error": str(e)})
                continue
            t = time.monotonic_ns()
            self._control.append(("message", Received(self.keys.policy_meta, payload, t, ENCODING)))
            record = {"model_id": meta.model_id, "backend": meta.backend, "json": meta.model_dump_json()}
            self._control.append(("metadata", ("policy_meta", record)))
            self.model_id = meta.model_id
            self.queue.wake()
            log.info("policy meta", extra={"model_id": meta.model_id})
            return

    def _on_health(self, query: zenoh.Query) -> None:
        reply_with(query, self.health)

    # ------------------------------------------------------------------------------------------ writer side
    def _write_loop(self) -> None:
        w = self.writer
        wait = min(0.1, self.cfg.chunk_max_s)
        try:
            while True:
                stopping = self._stop.is_set()
                while self._control:
                    kind, arg = self._control.popleft()
                    if kind == "message":
                        w.add(arg)
                    else:
                        w.add_metadata(*arg)
                item = self.queue.get(0.0 if stopping else wait)
                if item is not None:
                    w.add(item)
                elif stopping:
                    break
                if w.due():
                    w.end_chunk()
        except Exception as e:  # disk full, I/O error: stop accepting, report, exit non-zero
            self.failed = f"{type(e).__name__}: {e}"
            log.error("writer failed", extra={"error": self.failed})

    # ------------------------------------------------------------------------------------------ lifecycle
    def stop(self) -> dict[str, Any]:
        """Undeclare everything, drain the queue, close the file; returns the summary."""
        if self._token is not None:
            with contextlib.suppress(Exception):
                self._token.undeclare()
            self._token = None
        for d in self._decls:
            with contextlib.suppress(Exception):
                d.undeclare()
        self._decls.clear()
        self._stop.set()
        if self._meta_thread.ident is not None:  # first: what it fetched still goes to the file
            self._meta_thread.join(2 * self.cfg.meta_timeout_s)
        self.queue.wake()
        if self._thread.ident is not None:
            self._thread.join()
        summary = self.summary()
        if not self.failed:
            try:
                self.writer.add_metadata("recorder_stats", {k: json.dumps(v) for k, v in summary.items()})
            except OSError as e:
                self.failed = f"{type(e).__name__}: {e}"
        try:
            self.writer.close()
        except OSError as e:
            self.failed = self.failed or f"{type(e).__name__}: {e}"
        summary = self.summary()
        return summary

    def summary(self) -> dict[str, Any]:
        w, q = self.writer, self.queue
        return {
            "out": str(self.path),
            "key": self.key,
            "duration_s": round(time.monotonic() - self.started, 3),
            "received": q.received,
            "written": w.messages,
            "dropped": q.dropped,
            "dropped_by_key": dict(q.dropped_by_key),
            "undecodable": w.undecodable,
            "payload_bytes": w.payload_bytes,
            "stored_bytes": w.stored_bytes,
            "compact": w.compact_stats,
            "file_bytes": w.file_bytes if not w.closed else self.path.stat().st_size,
            "chunks": w.chunks,
            "queue_peak_bytes": q.peak_bytes,
            "queue_peak_messages": q.peak_messages,
            "topics": dict(sorted(w.by_topic.items())),
            "model_id": self.model_id,
            "error": self.failed,
        }

    def health(self) -> Health:
        q, w = self.queue, self.writer
        return Health(
            service=NAME,
            state="fault" if self.failed else "ready",
            uptime_s=time.monotonic() - self.started,
            t_ns=time.monotonic_ns(),
            counters={
                "received": q.received,
                "written": w.messages,
                "dropped": q.dropped,
                "undecodable": w.undecodable,
                "chunks": w.chunks,
            },
            metrics={"queue_bytes": float(q.bytes), "queue_messages": float(len(q)), "file_mb": w.file_bytes / 1e6},
            errors=[self.failed] if self.failed else [],
        )


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m services.recorder.record", description=__doc__.split("\n\n")[0])
    ap.add_argument("--config", help="YAML deployment or recorder config (its 'common' + 'recorder' sections)")
    ap.add_argument("--out", help="output MCAP file (default ./rec-<robot>-<UTC time>.mcap)")
    ap.add_argument("--key", help="key expression to record (default every key of the robot)")
    ap.add_argument("--duration", type=float, help="stop after this many seconds")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    ap.add_argument("--print-config", action="store_true", help="print the resolved config as JSON and exit")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = _parse(argv)
    sets = list(args.set)
    for flag, field in ((args.out, "out"), (args.key, "key"), (args.duration, "duration_s")):
        if flag is not None:
            sets.append(f"{field}={json.dumps(flag)}")
    try:
        cfg = load_config(RecorderConfig, NAME, args.config, sets)
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    if args.print_config:
        print(cfg.model_dump_json(indent=2))
        return
    setup_logging(NAME, cfg.log_level)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    file_meta = {}
    if args.config:
        file_meta = {"deploy_file": str(args.config), "deploy_yaml": Path(args.config).read_text()}
    out = cfg.out or default_out(cfg.robot_id)
    try:
        session = zenoh.open(zenoh_config(cfg.zenoh))
    except Exception as e:
        print(f"error: cannot open the zenoh session ({cfg.zenoh.connect}): {e}", file=sys.stderr)
        sys.exit(1)
    try:
        summary = _record(cfg, session, out, file_meta, stop)
    except (HommiError, OSError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    finally:
        session.close()
    log.info("recorder stopped", extra={"written": summary["written"], "dropped": summary["dropped"]})
    print(json.dumps(summary), flush=True)
    sys.exit(1 if summary["error"] else 0)


def _record(
    cfg: RecorderConfig, session: zenoh.Session, out: str, file_meta: dict[str, str], stop: threading.Event
) -> dict[str, Any]:
    rec = Recorder(cfg, session, out, file_meta=file_meta)
    try:
        rec.start()
        deadline = None if cfg.duration_s is None else time.monotonic() + cfg.duration_s
        while not stop.is_set() and not rec.failed:
            left = 0.2 if deadline is None else min(0.2, deadline - time.monotonic())
            if left <= 0:
                break
            stop.wait(left)
    finally:
        summary = rec.stop()
    return summary


if __name__ == "__main__":
    main()
