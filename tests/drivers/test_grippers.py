"""Dynamixel grippers through the SDK's DynamixelBus (faked): homing, width calibration, errors."""

from __future__ import annotations

import numpy as np
import pytest

from services.drivers.rby1.config import GripperConfig
from services.drivers.rby1.grippers import Calibration, GripperError, Grippers
from tests.drivers import fake_rby1_sdk as fake


def homed(**cfg: object) -> tuple[Grippers, fake.DynamixelBus]:
    robot = fake.FakeRobot("x", "m")
    g = Grippers(fake, robot, GripperConfig(**cfg), sleep=lambda s: None)  # type: ignore[arg-type]
    g.open()
    g.home()
    return g, fake.DynamixelBus.instances[-1]


def test_homing_finds_both_end_stops_and_switches_to_current_limited_position_control() -> None:
    g, bus = homed()
    left, right = g.calibration
    assert (left.q_min, left.q_max) == pytest.approx((bus.lo[1], bus.hi[1]))
    assert (right.q_min, right.q_max) == pytest.approx((bus.lo[0], bus.hi[0]))
    assert bus.mode == {0: 5, 1: 5} and bus.torque == {0: 5.0, 1: 5.0}
    assert g.robot.flange_voltage == {"left": 12, "right": 12}


def test_width_calibration_round_trip_and_direction() -> None:
    """Default calibration: the homing minimum is open (0.1 m), the maximum closed (0 m), linear between."""
    g, bus = homed()
    g.command(np.array([0.1, 0.0]))
    assert bus.goal[1] == pytest.approx(bus.lo[1]) and bus.goal[0] == pytest.approx(bus.hi[0])
    g.command(np.array([0.025, 0.06]))
    np.testing.assert_allclose(g.widths(), (0.025, 0.06), atol=1e-12)


def test_piecewise_calibration() -> None:
    c = Calibration(0.0, 1.0, [(0.0, 0.1), (0.5, 0.07), (1.0, 0.0)])
    assert c.width_of(0.5) == pytest.approx(0.07) and c.width_of(0.75) == pytest.approx(0.035)
    assert c.q_of(0.035) == pytest.approx(0.75) and c.q_of(0.5) == pytest.approx(0.0)  # clipped to the range


def test_a_missing_or_stuck_gripper_is_an_error() -> None:
    robot = fake.FakeRobot("x", "m")
    g = Grippers(fake, robot, GripperConfig(), sleep=lambda s: None)  # type: ignore[arg-type]
    orig = fake.DynamixelBus.__init__

    def one_dead(self: fake.DynamixelBus, dev: str) -> None:
        orig(self, dev)
        self.alive = {0}

    fake.DynamixelBus.__init__ = one_dead  # type: ignore[method-assign]
    try:
        with pytest.raises(GripperError, match=r"ids \[1\] do not answer"):
            g.open()
    finally:
        fake.DynamixelBus.__init__ = orig  # type: ignore[method-assign]
    with pytest.raises(GripperError, match="range too small"):
        homed(min_range_rad=5.0)


def test_calibration_config_is_validated() -> None:
    with pytest.raises(ValueError, match="fractions must increase"):
        GripperConfig(calibration=[(0.5, 0.1), (0.2, 0.0)])
    with pytest.raises(ValueError, match="strictly monotonic"):
        GripperConfig(calibration=[(0.0, 0.1), (0.5, 0.1), (1.0, 0.0)])
