"""The viz service: a ``LiveViewer`` on the service runtime (health, liveliness, clean stop).

It prints the viewer's address on stderr (``viz: open http://HOST:9090/?url=...``), then draws until stopped.
Stopping flushes the rerun stream (an ``.rrd`` given by ``save`` gets its footer).
"""

from __future__ import annotations

import asyncio
import logging
import os
import sys

from common.service import Runtime
from services.viz.config import VizConfig

log = logging.getLogger("hommi.viz")


async def run(rt: Runtime, cfg: VizConfig) -> None:
    from services.viz.live import LiveViewer  # rerun is imported only when the viewer runs

    if cfg.nice:
        os.nice(cfg.nice)
    viewer = LiveViewer(rt, cfg)
    addr = viewer.start()
    try:
        print(
            f"viz: open {addr.url}\nviz: on this machine {addr.local_url}\nviz: native viewer: rerun {addr.grpc}",
            file=sys.stderr,
            flush=True,
        )
        log.info("viewer serving", extra={"url": addr.url, "grpc": addr.grpc})
        rt.add_health_metrics(viewer.metrics)
        await asyncio.to_thread(viewer.ready.wait)
        if viewer.failed is not None:
            raise viewer.failed
        rt.state = "ready"
        await asyncio.Event().wait()
    finally:
        viewer.stop()
