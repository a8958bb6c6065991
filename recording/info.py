"""Summarise a recording: topics, message counts, rates, gaps, time span, metadata.

    python -m recording.info run.mcap [--json]

Per topic: schema, count, bytes (as received, and as stored before chunk compression), mean rate (count - 1 over
the first-to-last span of log times), the largest gap between two consecutive arrivals (log time) and when it
started, and the robot-time span (publish times). The
file's robot-time span only counts schemas that carry a stamp, so a lockstep run's sim time is not mixed with the
host's receive times. Reads the file sequentially: a truncated file is summarised up to its last whole chunk.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from common.errors import HommiError
from recording.reader import RecordingReader
from recording.stamps import TIME_FIELD

_HOMMI_FIELDS = ("project_version", "git_commit", "robot_id", "key", "host", "started_utc", "deploy_file")


@dataclass
class _Topic:
    schema: str
    count: int = 0
    bytes: int = 0
    stored: int = 0
    first_log: int = 0
    last_log: int = 0
    first_pub: int = 0
    last_pub: int = 0
    max_gap: int = 0
    max_gap_at: int = 0
    out_of_order: int = 0

    def add(self, log_time: int, publish_time: int, n: int, stored: int) -> None:
        if self.count == 0:
            self.first_log = self.last_log = log_time
            self.first_pub = self.last_pub = publish_time
        else:
            gap = log_time - self.last_log
            if gap < 0:
                self.out_of_order += 1
            elif gap > self.max_gap:
                self.max_gap, self.max_gap_at = gap, self.last_log
            self.first_log = min(self.first_log, log_time)
            self.last_log = max(self.last_log, log_time)
            self.first_pub = min(self.first_pub, publish_time)
            self.last_pub = max(self.last_pub, publish_time)
        self.count += 1
        self.bytes += n
        self.stored += stored


def summarize(path: str | Path) -> dict[str, Any]:
    reader = RecordingReader(path)
    topics: dict[str, _Topic] = {}
    for m in reader.messages():
        t = topics.get(m.topic)
        if t is None:
            t = topics[m.topic] = _Topic(m.schema)
        t.add(m.log_time, m.publish_time, m.size, m.stored_bytes)
    start = min((t.first_log for t in topics.values()), default=0)
    end = max((t.last_log for t in topics.values()), default=0)
    stamped = [t for t in topics.values() if t.schema in TIME_FIELD]  # others carry the receive time
    pub_start = min((t.first_pub for t in stamped), default=0)
    pub_end = max((t.last_pub for t in stamped), default=0)
    meta = reader.metadata
    out: dict[str, Any] = {
        "file": str(reader.path),
        "file_bytes": reader.path.stat().st_size,
        "complete": reader.complete,
        "truncated": reader.truncated,
        "error": reader.error,
        "messages": sum(t.count for t in topics.values()),
        "payload_bytes": sum(t.bytes for t in topics.values()),
        "stored_bytes": sum(t.stored for t in topics.values()),
        "start_ns": start,
        "end_ns": end,
        "duration_s": round((end - start) / 1e9, 6),
        "robot_time": {"start_ns": pub_start, "end_ns": pub_end, "duration_s": round((pub_end - pub_start) / 1e9, 6)},
        "recording": {k: meta.get("hommi", {}).get(k, "") for k in _HOMMI_FIELDS},
        "model_id": meta.get("policy_meta", {}).get("model_id", ""),
        "recorder_stats": {k: _loads(v) for k, v in meta.get("recorder_stats", {}).items() if k != "topics"},
        "topics": {},
    }
    for name in sorted(topics):
        t = topics[name]
        span = (t.last_log - t.first_log) / 1e9
        out["topics"][name] = {
            "schema": t.schema,
            "count": t.count,
            "bytes": t.bytes,
            "stored_bytes": t.stored,
            "rate_hz": round((t.count - 1) / span, 3) if span > 0 else 0.0,
            "max_gap_ms": round(t.max_gap / 1e6, 3),
            "max_gap_at_s": round((t.max_gap_at - start) / 1e9, 3) if t.count > 1 else 0.0,
            "first_s": round((t.first_log - start) / 1e9, 6),
            "last_s": round((t.last_log - start) / 1e9, 6),
            "robot_span_s": round((t.last_pub - t.first_pub) / 1e9, 6),
            "out_of_order": t.out_of_order,
        }
    return out


def _loads(v: str) -> Any:
    try:
        return json.loads(v)
    except ValueError:
        return v


def format_table(s: dict[str, Any]) -> str:
    state = "complete" if s["complete"] else ("TRUNCATED: " + s["error"] if s["truncated"] else "no footer")
    rec = s["recording"]
    lines = [
        f"file      {s['file']}  ({s['file_bytes'] / 1e6:.2f} MB, {state})",
        f"messages  {s['messages']}  ({s['payload_bytes'] / 1e6:.2f} MB payload, {s['stored_bytes'] / 1e6:.2f} MB "
        f"stored) over {s['duration_s']:.3f} s "
        f"(robot time {s['robot_time']['duration_s']:.3f} s)",
        f"recorded  robot={rec['robot_id']} key={rec['key']} version={rec['project_version']} "
        f"commit={rec['git_commit'][:12]} model={s['model_id'] or '-'}",
    ]
    stats = s["recorder_stats"]
    if stats:
        lines.append(
            f"recorder  received={stats.get('received')} written={stats.get('written')} dropped={stats.get('dropped')}"
        )
    width = max((len(k) for k in s["topics"]), default=5)
    lines.append(f"{'topic':<{width}}  {'schema':<17} {'count':>7} {'MB':>8} {'Hz':>8} {'max gap ms':>11} {'at s':>8}")
    for name, t in s["topics"].items():
        lines.append(
            f"{name:<{width}}  {t['schema'] or '?':<17} {t['count']:>7} {t['bytes'] / 1e6:>8.2f} {t['rate_hz']:>8.2f} "
            f"{t['max_gap_ms']:>11.1f} {t['max_gap_at_s']:>8.3f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m recording.info", description=__doc__.split("\n\n")[0])
    ap.add_argument("file", help="the MCAP recording")
    ap.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    args = ap.parse_args(argv)
    try:
        s = summarize(args.file)
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps(s) if args.json else format_table(s))


if __name__ == "__main__":
    main()
