"""``python -m netfault --listen 127.0.0.1:7448 --upstream 127.0.0.1:7447 [--script faults.yaml] [--latency-ms 50
--jitter-ms 20 --bandwidth-kbps 0] [--duration S]``: run the proxy (Ctrl-C stops it); prints its counters as one
JSON line every ``--report-s`` seconds and at exit."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time

import yaml

from netfault.proxy import FaultProxy, LinkFaults
from netfault.script import FaultScript, run_script


def _addr(text: str) -> tuple[str, int]:
    host, _, port = text.rpartition(":")
    return host or "127.0.0.1", int(port)


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m netfault", description=(__doc__ or "").split(":")[0])
    ap.add_argument("--listen", default="127.0.0.1:0", help="host:port to accept on")
    ap.add_argument("--upstream", required=True, help="host:port to forward to")
    ap.add_argument("--script", help="YAML/JSON fault timeline (netfault.script)")
    ap.add_argument("--latency-ms", type=float, default=0.0)
    ap.add_argument("--jitter-ms", type=float, default=0.0)
    ap.add_argument("--bandwidth-kbps", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: until Ctrl-C)")
    ap.add_argument("--report-s", type=float, default=0.0, help="print counters every this many seconds")
    args = ap.parse_args(argv)
    script = None
    if args.script:
        with open(args.script) as f:
            try:
                script = FaultScript.model_validate(yaml.safe_load(f))
            except Exception as e:
                print(f"error: {args.script}: {e}", file=sys.stderr)
                sys.exit(2)
    faults = LinkFaults(latency_ms=args.latency_ms, jitter_ms=args.jitter_ms, bandwidth_kbps=args.bandwidth_kbps)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with FaultProxy(_addr(args.upstream), _addr(args.listen), faults=faults, seed=args.seed) as fp:
        print(json.dumps({"event": "listening", "port": fp.port, "upstream": args.upstream}), flush=True)
        if script is not None:
            threading.Thread(target=run_script, args=(fp, script, stop, args.duration or None), daemon=True).start()
        t0 = time.monotonic()
        next_report = t0 + args.report_s
        while not stop.wait(0.1):
            now = time.monotonic()
            if args.duration and now - t0 >= args.duration:
                break
            if args.report_s and now >= next_report:
                print(json.dumps({"event": "counters", **fp.counters()}), flush=True)
                next_report += args.report_s
        print(json.dumps({"event": "stopped", **fp.counters()}), flush=True)


if __name__ == "__main__":
    main()
