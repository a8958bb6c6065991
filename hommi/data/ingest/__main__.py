"""``python -m hommi.data.ingest SRC OUT``: iPhUMI export folder (or a robot run's ``.mcap``) -> dataset, plus a
session report. Exit status 0 when every demonstration was written, replaced (its inputs or the config changed),
skipped or rejected by QA; 1 when any had an input error (named with its file in the report and on stderr) or is
stale (changed, with ``--keep-changed``); 2 when the dataset cannot be written at all (named on stderr: e.g. asked
for a pointmap level other than the dataset's, or another process is writing it)."""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import yaml

from hommi.data.episode import DatasetError
from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.report import write_report
from hommi.data.ingest.run import ingest


def _set(d: dict, key: str, value: str) -> None:
    parts = key.split(".")
    for p in parts[:-1]:
        d = d.setdefault(p, {})
    d[parts[-1]] = yaml.safe_load(value)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m hommi.data.ingest", description=__doc__)
    ap.add_argument("src", type=Path, help="iPhUMI export folder (searched recursively) or a robot run .mcap")
    ap.add_argument("out", type=Path, help="dataset (.zarr directory, or .zarr.zip: committed once at the end)")
    ap.add_argument("--config", type=Path, help="YAML file with IngestConfig fields")
    ap.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config field (e.g. qa.max_speed_m_s=4)",
    )
    ap.add_argument(
        "--keep-changed",
        action="store_true",
        help="leave episodes whose inputs or config changed as they are and report them as stale "
        "(default: re-ingest and replace them; = --set replace_changed=false)",
    )
    ap.add_argument("--report", type=Path, help="report folder (default: <out>.report)")
    ap.add_argument("--no-plots", action="store_true")
    ap.add_argument("--print-config", action="store_true")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(message)s")
    raw = (yaml.safe_load(a.config.read_text()) if a.config else {}) or {}
    for kv in a.set:
        k, _, v = kv.partition("=")
        _set(raw, k, v)
    if a.keep_changed:
        raw["replace_changed"] = False
    cfg = IngestConfig.model_validate(raw)
    if a.print_config:
        print(json.dumps(cfg.model_dump(mode="json"), indent=2))
        return 0
    try:
        res = ingest(a.src, a.out, cfg, progress=not a.quiet)
    except DatasetError as e:  # the dataset as a whole: its pointmap level, another writer holding it
        print(f"error: {e}", file=sys.stderr)
        return 2
    report = write_report(res, a.report or Path(f"{a.out}.report"), plots=not a.no_plots)
    summary = {
        "dataset": str(a.out),
        "report": str(report),
        "written": res.count("written"),
        "replaced": res.count("replaced"),
        "skipped": res.count("skipped"),
        "rejected": res.count("rejected"),
        "errors": res.count("error"),
        "stale": res.count("stale"),
        "wall_s": round(res.wall_s, 2),
    }
    for e in res.episodes:
        if e.status in ("error", "stale", "rejected", "replaced"):
            print(f"{e.status}: {e.name}: {'; '.join(e.reasons)}", file=sys.stderr)
    print(json.dumps(summary))
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
