"""On the real RB-Y1M (``pytest -m hardware``; never in CI): bring-up, ramp to the nominal pose, a short hold,
ordered stop. Needs ``HOMMI_RBY1_ADDRESS`` (e.g. 192.168.30.1:50051), a clear workspace and the e-stop in reach."""

from __future__ import annotations

import os
import time

import pytest

from services.drivers.rby1.config import Rby1DriverConfig
from services.drivers.rby1.driver import Rby1Driver
from services.drivers.rby1.kinematics import Kinematics
from services.drivers.rby1.sdk import import_sdk

pytestmark = pytest.mark.hardware


def test_bring_up_ramp_hold_and_stop_on_the_robot() -> None:
    address = os.environ.get("HOMMI_RBY1_ADDRESS")
    if not address:
        pytest.fail("set HOMMI_RBY1_ADDRESS to the robot's gRPC address to run the hardware tests")
    cfg = Rby1DriverConfig(address=address, time_scale=0.3)
    d = Rby1Driver(cfg, import_sdk(), Kinematics(cfg.mjcf), time.monotonic_ns)
    try:
        d.bring_up()
        deadline = time.monotonic() + cfg.ramp.timeout_s + 5
        while d.phase == "ramping" and time.monotonic() < deadline:
            d.tick()
            time.sleep(cfg.period_s)
        assert d.phase == "running", d.fault_reason
        for _ in range(100):  # 1 s without commands: the watchdog holds the nominal pose
            d.tick()
            time.sleep(cfg.period_s)
        assert d.mode == "hold" and d.phase == "running"
    finally:
        d.stop()
