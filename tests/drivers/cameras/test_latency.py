"""Latency measurement: a blinking stimulus against the robot clock is found in the frames and the known
latency is recovered (stated: within 2 ms at 20 Hz with 40 toggles)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from common.calibration import CameraTiming
from common.errors import HommiError
from services.drivers.cameras.latency import estimate_latency, measure
from services.drivers.cameras.reader import CameraReader
from services.drivers.cameras.source import UvcSource
from services.drivers.cameras.timing import FrameTimer
from services.drivers.cameras.uvc import UvcCamera
from tests.drivers.cameras.fakes import FakeClock, FakeVideoCapture

MS = 1_000_000


def _simulated(latency_ms: float, n: int, seed: int) -> tuple[list, list]:
    """Frames every 50 ms (5 ms exposure) of a stimulus toggled at random times; brightness integrates the
    stimulus over the exposure; stamps = mid-exposure + latency + 0.3 ms jitter."""
    rng = np.random.default_rng(seed)
    toggles, t, on = [], 200 * MS, False
    for _ in range(n):
        t += int(rng.uniform(350, 650) * MS)
        on = not on
        toggles.append((t, on))
    frames = []
    for k in range(int(t / (50 * MS)) + 20):
        m = 10 * MS + k * 50 * MS
        lo, hi = m - 2.5 * MS, m + 2.5 * MS
        lit = 0.0
        state = False
        edges = [(0, False), *toggles, (10**18, False)]
        for (s0, st), (s1, _) in itertools.pairwise(edges):
            overlap = max(0.0, min(hi, s1) - max(lo, s0))
            lit += overlap * st
            state = st if s0 <= m else state
        b = 20 + 200 * lit / (5 * MS)
        frames.append((int(m + latency_ms * MS + rng.normal(0, 0.3 * MS)), b))
    return toggles, frames


@pytest.mark.parametrize("latency_ms", [35.0, -2.5])
def test_estimate_recovers_a_known_latency(latency_ms: float) -> None:
    toggles, frames = _simulated(latency_ms, 40, 0)
    est = estimate_latency(toggles, frames)
    assert est.samples == 40 and abs(est.period_ms - 50) < 0.5
    assert abs(est.latency_ms - latency_ms) < 2.0, est
    assert est.min_ms >= latency_ms - 1.0


def test_estimate_refuses_a_roi_without_the_stimulus() -> None:
    toggles, frames = _simulated(35.0, 20, 1)
    with pytest.raises(HommiError, match="barely changes"):
        estimate_latency(toggles, [(t, 50.0) for t, _ in frames])


class FakeLed:
    """The stimulus as the fake camera sees it: lit or not at a robot time."""

    def __init__(self, clock: FakeClock) -> None:
        self.clock = clock
        self.changes: list[tuple[int, bool]] = [(0, False)]

    def set(self, on: bool) -> None:
        self.changes.append((self.clock.now_ns(), on))

    def close(self) -> None:
        pass

    def lit_at(self, t: int) -> bool:
        return [on for s, on in self.changes if s <= t][-1]


def test_measure_through_a_uvc_camera_finds_its_transfer_latency() -> None:
    """End to end with the tool's loop: a FakeVideoCapture 30 ms late, stamped on receive."""
    clock = FakeClock()
    led = FakeLed(clock)

    def render(t: int) -> np.ndarray:
        return np.full((48, 64, 3), 230 if led.lit_at(t) else 20, np.uint8)

    cam = UvcCamera(
        "wrist_left",
        UvcSource(device="/dev/fake0", width=64, height=48),
        rate_hz=20.0,
        now_ns=clock.now_ns,
        capture_factory=lambda d: FakeVideoCapture(clock, render, transfer_ns=30 * MS),
    )
    reader = CameraReader(cam, FrameTimer(CameraTiming(stamp="receive", latency_ms=0.0)), now_ns=clock.now_ns)
    est = measure(
        reader,
        led,
        clock.now_ns,
        toggles=40,
        rng=np.random.default_rng(3),
        roi=(16, 16, 32, 32),
        period_s=0.05,
        sleep=lambda s: clock.advance(round(s * 1e9)),
    )
    assert est.samples >= 38
    assert abs(est.latency_ms - 30.0) < 2.0, est
