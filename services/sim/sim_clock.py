"""The robot clock as the sim defines it (``common.clock.Clock`` protocol), installed as ``rt.clock``.

``now_ns()`` is the sim time of the current control step: in wall mode that time is anchored to
``time.monotonic_ns()`` and paced to it (so it agrees with the other services' host clock to within a control
step); in lockstep mode it is the time of the last published tick. ``sleep_until`` and ``ticker`` follow sim
time, whatever the mode.
"""

from __future__ import annotations

import asyncio

from common.clock import Tick


class SimClock:
    """Sim time, advanced by the sim service after every control step."""

    def __init__(self, t_ns: int, *, lockstep: bool) -> None:
        self.lockstep = lockstep
        self._t_ns = t_ns
        self._changed = asyncio.Event()

    def now_ns(self) -> int:
        return self._t_ns

    def set(self, t_ns: int) -> None:
        self._t_ns = t_ns
        self._changed.set()
        self._changed = asyncio.Event()

    async def sleep_until(self, t_ns: int) -> None:
        while self._t_ns < t_ns:
            await self._changed.wait()

    def ticker(self, period_ns: int) -> SimTicker:
        return SimTicker(self, period_ns)


class SimTicker:
    """Ticks on sim time: the first tick at the next multiple of ``period_ns``, then every period."""

    def __init__(self, clock: SimClock, period_ns: int) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns}")
        self.clock = clock
        self.period_ns = period_ns
        self._next = -(-clock.now_ns() // period_ns) * period_ns
        self._index = 0
        self.overruns = 0

    def __aiter__(self) -> SimTicker:
        return self

    async def __anext__(self) -> Tick:
        await self.clock.sleep_until(self._next)
        now = self.clock.now_ns()
        late = now - self._next
        overrun = late >= self.period_ns
        if overrun:
            self.overruns += 1
        t = self._next
        self._next = (now // self.period_ns + 1) * self.period_ns
        tick = Tick(t, self._index, late, overrun)
        self._index += 1
        return tick
