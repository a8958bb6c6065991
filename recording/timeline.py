"""Time order for replay: a bounded reorder window over the file order, lockstep steps, wall schedules.

A recording is in arrival order; replay wants robot-time order (lockstep) or log-time order (timed). Messages
arrive at most a little out of order, so ``Reorderer`` reads ``lookahead_ns`` ahead and emits in time order with
bounded memory. A message later than that window is emitted at once and counted (``late``).
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Generic, TypeVar

T = TypeVar("T")


class Reorderer(Generic[T]):
    """Emit ``items`` in order of ``key(item)``, reading at most ``lookahead_ns`` of key time ahead."""

    def __init__(self, items: Iterable[T], key: Callable[[T], int], lookahead_ns: int) -> None:
        if lookahead_ns < 0:
            raise ValueError(f"lookahead_ns must be >= 0, got {lookahead_ns}")
        self._it: Iterator[T] = iter(items)
        self._key = key
        self.lookahead_ns = lookahead_ns
        self._heap: list[tuple[int, int, T]] = []
        self._order = itertools.count()
        self._frontier: int | None = None  # the largest key read so far
        self._emitted: int | None = None  # the largest key emitted so far
        self.exhausted = False
        self.late = 0
        self.peak = 0

    def _read_until(self, t: int) -> None:
        while not self.exhausted and (self._frontier is None or self._frontier <= t + self.lookahead_ns):
            try:
                item = next(self._it)
            except StopIteration:
                self.exhausted = True
                return
            k = self._key(item)
            heapq.heappush(self._heap, (k, next(self._order), item))
            self.peak = max(self.peak, len(self._heap))
            self._frontier = k if self._frontier is None else max(self._frontier, k)

    def pop_until(self, t: int) -> list[T]:
        """Every item with key <= ``t`` not emitted yet, in key order (late items included)."""
        self._read_until(t)
        out = []
        while self._heap and self._heap[0][0] <= t:
            k, _, item = heapq.heappop(self._heap)
            self._note(k)
            out.append(item)
        return out

    def pop_next(self) -> T | None:
        """The next item in key order, or None at the end."""
        if not self._heap:
            self._read_until(self._frontier if self._frontier is not None else 0)
        if not self._heap:
            return None
        self._read_until(self._heap[0][0])
        k, _, item = heapq.heappop(self._heap)
        self._note(k)
        return item

    def _note(self, k: int) -> None:
        if self._emitted is not None and k < self._emitted:
            self.late += 1
        self._emitted = k if self._emitted is None else max(self._emitted, k)

    @property
    def pending(self) -> int:
        return len(self._heap)


def wall_offsets_ns(log_times_ns: Iterable[int], speed: float) -> list[int]:
    """When (ns after the start) each message of a timed replay is due: ``(log_time - first) / speed``."""
    if speed <= 0:
        raise ValueError(f"speed must be > 0, got {speed}")
    out: list[int] = []
    first: int | None = None
    for t in log_times_ns:
        first = t if first is None else first
        out.append(round((t - first) / speed))
    return out


@dataclass(frozen=True)
class Step:
    step: int
    t_ns: int


@dataclass
class StepTimeline:
    """The control steps of a lockstep replay and where they came from."""

    steps: list[Step] = field(default_factory=list)
    source: str = ""

    @staticmethod
    def from_ticks(ticks: dict[int, int], source: str) -> StepTimeline:
        """Recorded ``step -> t_ns`` (duplicates already merged), in step order, times strictly increasing."""
        steps: list[Step] = []
        for s in sorted(ticks):
            if not steps or ticks[s] > steps[-1].t_ns:
                steps.append(Step(s, ticks[s]))
        return StepTimeline(steps, source)

    @staticmethod
    def from_times(times_ns: Iterable[int], source: str) -> StepTimeline:
        return StepTimeline([Step(i, t) for i, t in enumerate(sorted(set(times_ns)))], source)

    @staticmethod
    def grid(first_ns: int, last_ns: int, dt_ns: int) -> StepTimeline:
        """Every ``dt_ns`` from the first multiple of ``dt_ns`` at or after ``first_ns`` through ``last_ns``."""
        if dt_ns <= 0:
            raise ValueError(f"dt_ns must be > 0, got {dt_ns}")
        t0 = -(-first_ns // dt_ns) * dt_ns
        n = max(0, (last_ns - t0) // dt_ns + 1)
        return StepTimeline([Step(i, t0 + i * dt_ns) for i in range(n)], "grid")
