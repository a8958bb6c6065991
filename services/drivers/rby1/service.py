"""The RB-Y1 driver service: ``Rby1Driver`` on zenoh (the same keys and messages as the sim).

Publishes ``RobotState`` on ``state/robot`` from the SDK's state stream (``rate_hz``, >= 100 Hz), consumes
``RobotCommand`` on ``robot/command``, ticks the command stream at ``rate_hz`` (SDK calls run on a worker
thread, never on the event loop), and answers ``reset/rby1`` queries (the explicit reset after a fault; the
reply is the driver's Health). Health state: ``starting`` (bring-up, ramp), ``ready``, ``holding``, ``fault``.
On shutdown the ordered stop runs (stream, control, control manager, grippers, link).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from typing import Any

import zenoh

from common.keys import Stream
from common.schemas import RobotCommand, RobotState
from common.service import Runtime, reply_with
from services.drivers.rby1.config import Rby1DriverConfig
from services.drivers.rby1.driver import BringUpError, Rby1Driver, SdkSample
from services.drivers.rby1.kinematics import Kinematics
from services.drivers.rby1.sdk import import_sdk

log = logging.getLogger("hommi.rby1")
NAME = "rby1"


def _health_state(driver: Rby1Driver) -> str:
    if driver.phase == "fault":
        return "fault"
    if driver.phase in ("down", "ramping"):
        return "starting"
    return "holding" if driver.mode == "hold" else "ready"


async def run(rt: Runtime, cfg: Rby1DriverConfig, *, rby: Any = None) -> None:
    """``rby``: the SDK module (tests pass a fake); default ``import rby1_sdk``."""
    sdk = import_sdk() if rby is None else rby
    kin = await asyncio.to_thread(Kinematics, cfg.mjcf)
    driver = Rby1Driver(cfg, sdk, kin, rt.clock.now_ns)
    rt.counters = driver.counters  # one dict: the driver's counters are the service's
    out = rt.publisher("state", rt.keys.robot_state, RobotState, Stream.STATE)
    rt.subscribe("command", rt.keys.robot_command, RobotCommand, Stream.COMMAND, on_message=driver.on_command)
    loop = asyncio.get_running_loop()
    seq = [0]

    def publish(sample: SdkSample) -> None:
        seq[0] += 1
        out.put(driver.state_message(sample, seq[0]))

    driver.listener = lambda s: loop.call_soon_threadsafe(publish, s)
    resets: asyncio.Queue[zenoh.Query] = asyncio.Queue()
    queryable = rt.session.declare_queryable(
        rt.keys.reset(NAME), lambda q: loop.call_soon_threadsafe(resets.put_nowait, q)
    )
    reported = ""

    async def serve_resets() -> None:
        while True:
            query = await resets.get()
            try:
                await asyncio.to_thread(driver.reset)
            except BringUpError as e:
                rt.error(f"reset refused: {e}")
            rt.state = _health_state(driver)  # the reply tells the outcome, not the state of the last tick
            reply_with(query, rt.health)

    reset_task = asyncio.create_task(serve_resets())
    try:
        try:
            await asyncio.to_thread(driver.bring_up)
        except BringUpError as e:
            rt.state = "fault"
            rt.error(str(e))
            raise
        async for _ in rt.clock.ticker(cfg.period_ns):
            await asyncio.to_thread(driver.tick)
            rt.state = _health_state(driver)
            if driver.fault_reason and driver.fault_reason != reported:
                reported = driver.fault_reason
                rt.error(f"fault: {driver.fault_reason}")
            elif not driver.fault_reason:
                reported = ""
    finally:
        reset_task.cancel()
        with contextlib.suppress(Exception):
            queryable.undeclare()
        driver.stop()  # blocking on purpose: the ordered stop must finish even while being cancelled
