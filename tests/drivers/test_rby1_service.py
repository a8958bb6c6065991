"""The RB-Y1 driver service over zenoh (in process, fake SDK): RobotState out on the sim's key, RobotCommand in
through the command stream, a fault reported in health, and the explicit reset query."""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any

import numpy as np
import pytest
import zenoh

from common import codec
from common.keys import Keys
from common.robot_model import COMMAND_JOINTS
from common.schemas import Health, RobotCommand, RobotState
from common.service import Runtime, query_health
from services.drivers.rby1.config import Rby1DriverConfig
from services.drivers.rby1.service import run
from tests.conftest import free_port
from tests.drivers import fake_rby1_sdk as fake
from tests.drivers.state_thread import FakeStateThread
from tests.harness import client_config, router, running, wait_for

pytestmark = pytest.mark.integration


async def test_driver_service_end_to_end(mjcf_path: Any) -> None:
    port = free_port()
    fake.ROBOTS.clear()
    cfg = Rby1DriverConfig(
        zenoh=client_config(port),
        mjcf=str(mjcf_path),
        state_timeout_s=1.0,  # a loaded CI machine may stall the emitter thread; the logic is tested elsewhere
        watchdog_s=1.0,
        ramp={"max_step_deg": 5.0},
        grippers={"enabled": False},
    )
    keys = Keys(cfg.robot_id)
    states: list[RobotState] = []
    lock = threading.Lock()

    def on_state(sample: zenoh.Sample) -> None:
        with lock:
            states.append(codec.decode(sample.payload.to_bytes(), RobotState))

    async def main(rt: Runtime, c: Rby1DriverConfig) -> None:
        await run(rt, c, rby=fake)

    emitter = FakeStateThread()
    try:
        with router(port) as r:
            sub = r.declare_subscriber(keys.robot_state, on_state)
            cmd_pub = r.declare_publisher(keys.robot_command)
            async with running("rby1", cfg, main):
                await wait_for(lambda: any(s.mode == "ok" for s in states), timeout=30.0)
                robot = fake.ROBOTS[-1]
                with lock:
                    last = states[-1]
                assert last.joint_names == COMMAND_JOINTS
                q = np.asarray(last.q) + 0.01
                cmd = RobotCommand(
                    seq=1,
                    stamp_ns=0,
                    joint_names=COMMAND_JOINTS,
                    q=q,
                    dq=np.zeros(len(q)),
                    base_velocity=np.zeros(3),
                    gripper_widths=np.zeros(2),
                )
                cmd_pub.put(codec.encode(cmd))
                await wait_for(lambda: np.allclose(robot.position[24:], q[-2:]), timeout=10.0)
                h = await asyncio.to_thread(query_health, r, keys, "rby1", 3.0)
                assert h is not None and h.state == "ready" and h.counters["commands_sent"] > 0
                robot.emo = fake.EMOState.State.Pressed
                await wait_for(lambda: states[-1].mode == "fault", timeout=10.0)
                h = await asyncio.to_thread(query_health, r, keys, "rby1", 3.0)
                assert h is not None and h.state == "fault" and any("e-stop" in e for e in h.errors)
                robot.emo = fake.EMOState.State.Released
                t_release = robot.t
                await wait_for(lambda: robot.t > t_release + 0.015, timeout=10.0)  # the driver saw it released
                replies = await asyncio.to_thread(lambda: list(r.get(keys.reset("rby1"), timeout=10.0)))
                reply = codec.decode(replies[0].ok.payload.to_bytes(), Health)
                assert reply.state in ("ready", "holding") and reply.counters["resets"] == 1  # the reset's outcome
                await wait_for(lambda: states[-1].mode in ("ok", "hold"), timeout=10.0)
                t0 = time.monotonic()
                n0 = len(states)
                await asyncio.sleep(1.0)
                rate = (len(states) - n0) / (time.monotonic() - t0)
                assert rate > 50  # ~100 Hz from the emitter thread; the rate itself is the SDK's (rate_hz)
            sub.undeclare()
    finally:
        emitter.close()
    assert robot.streams[0].cancelled and ("disconnect", ()) in robot.calls  # ordered stop on shutdown
