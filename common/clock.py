"""The one robot time base (monotonic ns) and the lockstep mode that follows the sim.

- ``WallClock``: ``time.monotonic_ns()`` on the robot host. Periodic loops keep an absolute schedule and count
  overruns.
- ``LockstepClock``: time is whatever the sim published last on the clock key (``Clock`` messages). A
  participant gets every tick in order, does its work for the ticks that are due, and acknowledges each tick
  (``ClockAck``) so the sim can step; the loop is then deterministic however slow the machine is.

Services never read the wall clock directly; they ask the runtime's clock.
"""

from __future__ import annotations

import asyncio
import time
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Protocol

from common.errors import TopicTimeout
from common.schemas import Clock as ClockMsg


async def wait_set(event: asyncio.Event, timeout_s: float) -> None:
    """Wait until ``event`` is set or ``timeout_s`` has passed, whichever comes first; the caller re-checks its
    condition and its deadline. A timer that sets the event, where ``asyncio.wait_for`` would wrap the wait in a
    new task every call: ~10 instead of ~27 us CPU per wake-up (uvloop, 2-core VM), every lockstep tick."""
    if event.is_set():
        return
    timer = asyncio.get_running_loop().call_later(timeout_s, event.set)
    try:
        await event.wait()
    finally:
        timer.cancel()


@dataclass(frozen=True)
class Tick:
    """A periodic loop iteration: scheduled time ``t_ns``, and how late it started (wall mode)."""

    t_ns: int
    index: int
    late_ns: int = 0
    overrun: bool = False
    #: lockstep: the Clock's seqs (last seq per key published before this tick); empty in wall mode
    seqs: dict[str, int] = field(default_factory=dict)
    #: lockstep: the sim's episode (``Clock.episode``); 0 in wall mode
    episode: int = 0


class Clock(Protocol):
    lockstep: bool

    def now_ns(self) -> int: ...

    async def sleep_until(self, t_ns: int) -> None: ...

    def ticker(self, period_ns: int) -> Ticker: ...


class Ticker(Protocol):
    def __aiter__(self) -> Ticker: ...

    async def __anext__(self) -> Tick: ...


class WallClock:
    """Robot clock on a real host: monotonic nanoseconds."""

    lockstep = False

    def __init__(self, now: Callable[[], int] = time.monotonic_ns) -> None:
        self._now = now

    def now_ns(self) -> int:
        return self._now()

    async def sleep_until(self, t_ns: int) -> None:
        """Sleep until ``t_ns``; a time already past still yields to the event loop once. A loop that runs behind
        its schedule (every tick overrunning on a loaded host) otherwise never yields: signals (Ctrl-C), incoming
        messages and every other task wait until it catches up."""
        dt = (t_ns - self._now()) / 1e9
        await asyncio.sleep(dt if dt > 0 else 0)

    def ticker(self, period_ns: int) -> WallTicker:
        return WallTicker(self, period_ns)


class WallTicker:
    """Absolute-schedule ticks; a tick that starts more than one period late is an overrun and the schedule
    skips ahead instead of bursting."""

    def __init__(self, clock: WallClock, period_ns: int) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns}")
        self.clock = clock
        self.period_ns = period_ns
        self._next = (clock.now_ns() // period_ns + 1) * period_ns
        self._index = 0
        self.overruns = 0

    def __aiter__(self) -> WallTicker:
        return self

    async def __anext__(self) -> Tick:
        await self.clock.sleep_until(self._next)
        now = self.clock.now_ns()
        late = now - self._next
        overrun = late > self.period_ns
        t = self._next
        if overrun:
            self.overruns += 1
            self._next = (now // self.period_ns + 1) * self.period_ns
        else:
            self._next += self.period_ns
        tick = Tick(t, self._index, late, overrun)
        self._index += 1
        return tick


class LockstepClock:
    """Follows the sim's ``Clock`` messages (fed by ``on_clock`` from the runtime's subscriber).

    ``ack`` is called with every tick once the participant is done with it; ``catch_up`` waits until the
    inputs the sim published before the tick have arrived (``Clock.seqs``). ``timeout_s`` bounds the silence of
    the clock master, not the time between two steps: while it waits for someone else (a participant still
    loading its model at start-up) it re-publishes its tick, and every copy counts as a sign of life. Before the
    first tick arrives the wait is ``startup_timeout_s`` (the master itself may still be starting).
    """

    lockstep = True

    def __init__(
        self,
        ack: Callable[[ClockMsg], None] | None = None,
        catch_up: Callable[[dict[str, int]], Awaitable[None]] | None = None,
        timeout_s: float = 10.0,
        startup_timeout_s: float | None = None,
    ) -> None:
        self._t_ns = 0
        self._started = False
        self._queue: deque[ClockMsg] = deque()
        self._event = asyncio.Event()
        self._ack = ack
        self._catch_up = catch_up
        self.timeout_s = timeout_s
        self.startup_timeout_s = timeout_s if startup_timeout_s is None else startup_timeout_s
        self._heard_any = False
        self._tickers: list[LockstepTicker] = []
        self._last_step = -1
        self._acked_last = False
        self._heard = time.monotonic()

    def now_ns(self) -> int:
        return self._t_ns

    @property
    def started(self) -> bool:
        return self._started

    def on_clock(self, msg: ClockMsg) -> None:
        """Deliver a tick (event-loop thread). The sim re-publishes a tick until it is acknowledged, so
        ticks at or before the last one seen are acknowledged again and otherwise ignored."""
        self._heard = time.monotonic()
        self._heard_any = True
        if msg.step <= self._last_step:
            if msg.step == self._last_step and self._acked_last:
                self.ack(msg)
            self._event.set()  # a sign of life for next_msg's timeout
            return
        self._last_step = msg.step
        self._acked_last = False
        self._queue.append(msg)
        self._event.set()

    async def next_msg(self) -> ClockMsg:
        waiting_since = time.monotonic()
        while not self._queue:
            self._event.clear()
            limit = self.timeout_s if self._heard_any else self.startup_timeout_s  # the master may still start
            left = max(self._heard, waiting_since) + limit - time.monotonic()
            if left <= 0:
                raise TopicTimeout(f"no lockstep clock tick for {limit} s")
            await wait_set(self._event, left)
        msg = self._queue.popleft()
        if self._catch_up is not None and msg.seqs:
            await self._catch_up(msg.seqs)
        self._t_ns = msg.t_ns
        self._started = True
        return msg

    def ack(self, msg: ClockMsg) -> None:
        if msg.step == self._last_step:
            self._acked_last = True
        if self._ack is not None:
            self._ack(msg)

    async def sleep_until(self, t_ns: int) -> None:
        # Only valid for a service without its own ticker: consume and ack ticks until time passes t_ns.
        while self._t_ns < t_ns:
            msg = await self.next_msg()
            self.ack(msg)

    def ticker(self, period_ns: int) -> LockstepTicker:
        t = LockstepTicker(self, period_ns)
        self._tickers.append(t)
        if len(self._tickers) > 1:
            raise RuntimeError("a lockstep participant drives one ticker (it owns the clock acknowledgements)")
        return t


class LockstepTicker:
    """Yields the ticks whose time reached the next due time; acknowledges every clock message, the ones
    that were due only once the loop body finished (on the next ``__anext__``).

    The first clock message is a handshake: it is acknowledged at once and yields no tick. A participant
    declares all its subscriptions before its ticker runs, so once the clock master has every participant's
    acknowledgement of its first tick, everyone listens to everyone; anything a participant publishes for
    another from the next tick on reaches it, and the seqs the next Clocks name always arrive. (Without it, a
    target the bridge published in the first tick could be published before the WBC had subscribed: lost, yet
    named in the next Clock, so the WBC timed out; seen under CPU load.)
    """

    def __init__(self, clock: LockstepClock, period_ns: int) -> None:
        if period_ns <= 0:
            raise ValueError(f"period_ns must be > 0, got {period_ns}")
        self.clock = clock
        self.period_ns = period_ns
        self._next: int | None = None
        self._pending: ClockMsg | None = None
        self._index = 0
        self.overruns = 0
        self._joined = False

    def __aiter__(self) -> LockstepTicker:
        return self

    def close(self) -> None:
        if self._pending is not None:
            self.clock.ack(self._pending)
            self._pending = None

    async def __anext__(self) -> Tick:
        self.close()
        while True:
            msg = await self.clock.next_msg()
            if not self._joined:  # the handshake tick (class docstring)
                self._joined = True
                self.clock.ack(msg)
                continue
            if self._next is None:
                self._next = -(-msg.t_ns // self.period_ns) * self.period_ns
            if msg.t_ns >= self._next:
                t = self._next
                self._next = (msg.t_ns // self.period_ns + 1) * self.period_ns
                self._pending = msg
                tick = Tick(t, self._index, msg.t_ns - t, False, dict(msg.seqs), msg.episode)
                self._index += 1
                return tick
            self.clock.ack(msg)
