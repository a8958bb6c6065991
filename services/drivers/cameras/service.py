"""Zenoh wiring of the camera driver: the sim's camera keys and messages, health, robot state for poses.

Publishes ``CameraFrame`` on ``sensors/camera/<cam>/{rgb,depth,pointmap}`` exactly like ``services.sim``
(same keys, QoS, encodings, letterboxed training views), subscribes to ``state/robot`` for the camera poses.
Health: per camera up/down, frames, drops, timeouts, disconnects, reconnects, clock resyncs; per output
published/skipped/no-pose counts, processing and capture-to-publish latency percentiles. ``state`` is
``ready`` while every camera delivers, ``fault`` while any is down (it keeps reconnecting).
"""

from __future__ import annotations

import asyncio
import contextlib

from common.calibration import load_calibration
from common.keys import Stream
from common.schemas import CameraFrame, RobotState
from common.service import Outbox, Runtime
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.pipeline import CameraPipeline, SourceFactory


async def run(rt: Runtime, cfg: CamerasConfig, *, source_factory: SourceFactory | None = None) -> None:
    calib = load_calibration(cfg.calibration)
    if calib.robot_id != cfg.robot_id:
        raise ValueError(f"calibration {cfg.calibration} is for robot {calib.robot_id!r}, this is {cfg.robot_id!r}")
    outs: dict[tuple[str, str], Outbox[CameraFrame]] = {}
    for cam, kinds in cfg.streams.items():
        for kind in kinds:
            outs[(cam, kind)] = rt.publisher(f"{cam}_{kind}", rt.keys.camera(cam, kind), CameraFrame, Stream.CAMERA)
    loop = rt.loop

    def publish(kind: str, f: CameraFrame) -> None:  # worker thread -> event loop
        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(outs[(f.camera_id, kind)].put, f)

    def error(text: str) -> None:
        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(rt.error, text)

    pipe = CameraPipeline(
        cfg, calib, now_ns=rt.clock.now_ns, on_frame=publish, on_error=error, source_factory=source_factory
    )
    rt.subscribe("state", rt.keys.robot_state, RobotState, Stream.STATE, on_message=pipe.add_state)
    rt.add_health_metrics(pipe.metrics)
    pipe.start()
    try:
        async for _ in rt.clock.ticker(round(cfg.health_period_s * 1e9)):
            rt.counters.update(pipe.counters())
            rt.state = "ready" if pipe.all_open else "fault"
    finally:
        await asyncio.to_thread(pipe.stop)
