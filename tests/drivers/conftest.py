"""Driver fixtures: the fake rby1-sdk module, one kinematics model per session, a driver on a manual clock."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from services.drivers.rby1.config import Rby1DriverConfig
from services.drivers.rby1.driver import Rby1Driver
from services.drivers.rby1.kinematics import Kinematics
from tests.drivers import fake_rby1_sdk as fake

PERIOD_NS = 10_000_000


class ManualClock:
    """This host's robot clock, advanced by the test."""

    def __init__(self, t_ns: int = 5_000_000_000) -> None:
        self.t_ns = t_ns

    def __call__(self) -> int:
        return self.t_ns

    def advance(self, dt_ns: int = PERIOD_NS) -> None:
        self.t_ns += dt_ns


@pytest.fixture(scope="session")
def kinematics(mjcf_path: Path) -> Kinematics:
    return Kinematics(str(mjcf_path))


@pytest.fixture
def clock() -> ManualClock:
    return ManualClock()


DriverFactory = Callable[..., Rby1Driver]


@pytest.fixture
def make_driver(kinematics: Kinematics, clock: ManualClock) -> DriverFactory:
    def make(**cfg: Any) -> Rby1Driver:
        fake.ROBOTS.clear()
        fake.DynamixelBus.instances.clear()
        return Rby1Driver(Rby1DriverConfig(**cfg), fake, kinematics, clock, sleep=lambda s: None)  # type: ignore[arg-type]

    return make


def step(driver: Rby1Driver, clock: ManualClock, n: int = 1) -> None:
    """n periods: the robot publishes a state, the driver ticks."""
    robot = fake.ROBOTS[-1]
    for _ in range(n):
        clock.advance()
        robot.emit(0.01)
        driver.tick()


def running(driver: Rby1Driver, clock: ManualClock) -> fake.FakeRobot:
    """Bring up and ramp to the nominal pose."""
    driver.bring_up()
    for _ in range(2000):
        step(driver, clock)
        if driver.phase != "ramping":
            break
    assert driver.phase == "running", driver.fault_reason
    return fake.ROBOTS[-1]


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Hardware tests run only when asked for (``-m hardware``); any other selection (``make test``,
    ``-m "not integration"``) deselects them, so they never run by accident."""
    if "hardware" in (config.getoption("markexpr") or "") and "not hardware" not in config.getoption("markexpr"):
        return
    keep = [i for i in items if i.get_closest_marker("hardware") is None]
    if len(keep) != len(items):
        config.hook.pytest_deselected(items=[i for i in items if i.get_closest_marker("hardware") is not None])
        items[:] = keep
