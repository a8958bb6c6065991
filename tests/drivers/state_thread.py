"""The SDK's state thread for service tests: the newest FakeRobot publishes one state every 10 ms."""

from __future__ import annotations

import threading

from tests.drivers import fake_rby1_sdk as fake


class FakeStateThread:
    """Emits the latest fake robot's state every 10 ms while running (``close`` stops and joins it)."""

    def __init__(self) -> None:
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self.stop.wait(0.01):
            if fake.ROBOTS and fake.ROBOTS[-1].state_cb is not None:
                fake.ROBOTS[-1].emit(0.01)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(1.0)
