"""Faults scripted in time: a list of steps, each at a time (seconds from the start) doing one thing.

    steps:
      - {at_s: 0,  action: set, latency_ms: 50, jitter_ms: 20}
      - {at_s: 10, action: partition, duration_s: 2}
      - {at_s: 20, action: reset, min_read: 4000, direction: up}
      - {at_s: 30, action: set}                    # back to a clean link
    repeat_s: 40                                   # optional: run the steps again every 40 s

``run_script`` applies the steps to a ``FaultProxy`` on the calling thread until the script ends or ``stop``
is set, and returns what it applied (``(t_s, step)`` pairs) so a caller can count and report the faults.
"""

from __future__ import annotations

import threading
import time
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from netfault.proxy import Direction, FaultProxy, LinkFaults


class Step(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    at_s: float = Field(ge=0)
    action: Literal["set", "stall", "partition", "heal", "reset"]
    latency_ms: float = Field(default=0.0, ge=0)
    jitter_ms: float = Field(default=0.0, ge=0)
    bandwidth_kbps: float = Field(default=0.0, ge=0)
    duration_s: float = Field(default=0.0, ge=0)
    min_read: int | None = Field(default=None, gt=0)
    direction: Direction = "both"

    @model_validator(mode="after")
    def _check(self) -> Step:
        if self.action in ("stall", "partition") and self.duration_s <= 0:
            raise ValueError(f"{self.action} at {self.at_s} s needs duration_s > 0")
        return self

    def apply(self, proxy: FaultProxy) -> None:
        if self.action == "set":
            proxy.set(
                LinkFaults(latency_ms=self.latency_ms, jitter_ms=self.jitter_ms, bandwidth_kbps=self.bandwidth_kbps)
            )
        elif self.action == "stall":
            proxy.stall(self.duration_s)
        elif self.action == "partition":
            proxy.partition(self.duration_s)
        elif self.action == "heal":
            proxy.heal()
        else:
            proxy.reset(min_read=self.min_read, direction=self.direction)


class FaultScript(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")

    steps: list[Step]
    repeat_s: float | None = Field(default=None, gt=0, description="run the steps again every repeat_s")

    @model_validator(mode="after")
    def _check(self) -> FaultScript:
        if self.repeat_s is not None and any(s.at_s >= self.repeat_s for s in self.steps):
            raise ValueError("every step's at_s must be < repeat_s")
        return self


def run_script(
    proxy: FaultProxy, script: FaultScript, stop: threading.Event | None = None, duration_s: float | None = None
) -> list[tuple[float, Step]]:
    stop = stop or threading.Event()
    t0 = time.monotonic()
    applied: list[tuple[float, Step]] = []
    steps = sorted(script.steps, key=lambda s: s.at_s)
    cycle = 0
    while True:
        base = cycle * (script.repeat_s or 0.0)
        for st in steps:
            at = base + st.at_s
            if duration_s is not None and at > duration_s:
                return applied
            if stop.wait(max(0.0, t0 + at - time.monotonic())):
                return applied
            st.apply(proxy)
            applied.append((round(time.monotonic() - t0, 3), st))
        if script.repeat_s is None:
            return applied
        cycle += 1
