"""Capture times on the robot clock: device-clock mapping, latency correction, drop counting. No clocks are
read here; every function takes the times it needs, so the logic is tested with plain integers.

- ``DeviceClock`` maps a camera's timestamp counter onto the robot clock from latch samples (robot time read
  before and after latching the device counter; FLIR/SFNC ``TimestampLatch`` + ``TimestampLatchValue``). It fits
  offset and drift over a window of the tightest samples; a sample that disagrees with the fit by more than
  ``resync_ns`` (camera reset, counter jump) restarts the fit and counts a resync.
- ``FrameTimer``: ``capture_ns = stamp - latency``, the stamp being the mapped device time or the receive time
  (``common.calibration.CameraTiming``, measured with ``services.drivers.cameras.latency``). A device stamp
  is checked against the frame's receive time (it must come before it, by at most ``max_stamp_delay_ns``); a
  frame without a usable one (no stamp, a jump) is stamped ``receive - median transfer delay`` of the last
  good frames instead, counted and with its reason in ``fallback_reason`` (never silently); with no good
  frame seen yet there is nothing to fall back on and the frame stays untimed.
- ``DropCounter``: gaps in the device frame counter are dropped frames; a counter that goes back is a resync.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from common.calibration import CameraTiming
from services.drivers.cameras.frames import RawFrame


@dataclass(frozen=True)
class ClockSample:
    """Robot time just before and just after the camera latched its counter, and the latched value."""

    host_before_ns: int
    device_ns: int
    host_after_ns: int

    @property
    def rtt_ns(self) -> int:
        return self.host_after_ns - self.host_before_ns

    @property
    def offset_ns(self) -> int:
        return (self.host_before_ns + self.host_after_ns) // 2 - self.device_ns


class DeviceClock:
    """Device counter (ns) -> robot clock (ns)."""

    def __init__(self, window: int = 16, resync_ns: int = 1_000_000, max_rtt_ns: int = 5_000_000) -> None:
        self.window = window
        self.resync_ns = resync_ns
        self.max_rtt_ns = max_rtt_ns
        self._samples: deque[ClockSample] = deque(maxlen=window)
        self._ref_device = 0
        self._offset = 0.0
        self._drift = 0.0  # robot ns per device ns, minus 1
        self.resyncs = 0
        self.rejected = 0
        self.samples = 0

    @property
    def ready(self) -> bool:
        return bool(self._samples)

    def reset(self) -> None:
        self._samples.clear()
        self._offset = 0.0
        self._drift = 0.0

    def add(self, s: ClockSample) -> bool:
        """Add a latch sample; True if it forced a resync."""
        if s.rtt_ns < 0 or s.rtt_ns > self.max_rtt_ns:
            self.rejected += 1
            return False
        self.samples += 1
        resync = False
        if self._samples:
            last = self._samples[-1]
            mid = (s.host_before_ns + s.host_after_ns) // 2
            if s.device_ns <= last.device_ns or abs(self.to_robot(s.device_ns) - mid) > self.resync_ns:
                self.reset()
                self.resyncs += 1
                resync = True
        self._samples.append(s)
        self._fit()
        return resync

    def _fit(self) -> None:
        smp = list(self._samples)
        self._ref_device = smp[-1].device_ns
        if len(smp) < 3 or smp[-1].device_ns - smp[0].device_ns < 200_000_000:
            best = min(smp[-4:], key=lambda x: x.rtt_ns)
            self._offset, self._drift = float(best.offset_ns), 0.0
            return
        # weighted least squares of offset against device time; tight samples weigh more
        x = np.array([p.device_ns - self._ref_device for p in smp], dtype=np.float64)
        y = np.array([p.offset_ns for p in smp], dtype=np.float64)
        w = 1.0 / (1.0 + np.array([p.rtt_ns for p in smp], dtype=np.float64) / 1e4)
        A = np.stack([np.ones_like(x), x], axis=1) * w[:, None]
        (c0, c1), *_ = np.linalg.lstsq(A, y * w, rcond=None)
        self._offset, self._drift = float(c0), float(c1)

    def to_robot(self, device_ns: int) -> int:
        if not self._samples:
            raise RuntimeError("device clock not synchronised yet (no latch sample)")
        dx = device_ns - self._ref_device
        return int(device_ns + self._offset + self._drift * dx)


class FrameTimer:
    """``capture_ns`` of a raw frame: its stamp minus the camera's measured latency."""

    def __init__(
        self,
        timing: CameraTiming,
        clock: DeviceClock | None = None,
        *,
        max_stamp_delay_ns: int = 500_000_000,
        transfer_window: int = 32,
    ) -> None:
        if timing.stamp == "device" and clock is None:
            raise ValueError("device stamps need a DeviceClock")
        if max_stamp_delay_ns <= 0:
            raise ValueError(f"max_stamp_delay_ns must be > 0, got {max_stamp_delay_ns}")
        self.timing = timing
        self.clock = clock
        self.latency_ns = round(timing.latency_ms * 1e6)
        self.max_stamp_delay_ns = max_stamp_delay_ns
        self._delays: deque[int] = deque(maxlen=transfer_window)  # receive - mapped stamp of good frames
        #: why the last frame had no usable device stamp (None: it had one, or receive stamping)
        self.fallback_reason: str | None = None
        self.fallbacks = 0  # frames stamped on receive because their device stamp was unusable

    def _check(self, raw: RawFrame) -> tuple[int | None, str | None]:
        """(mapped device time, None) for a usable device stamp, else (None, why not)."""
        assert self.clock is not None
        if raw.device_ns is None:
            return None, "the frame carries no device timestamp"
        t = self.clock.to_robot(raw.device_ns)
        delay = raw.receive_ns - t
        if delay < 0:
            return None, f"device stamp {-delay / 1e6:.1f} ms after the frame was received"
        if delay > self.max_stamp_delay_ns:
            return None, (
                f"device stamp {delay / 1e6:.0f} ms before the frame was received "
                f"(max {self.max_stamp_delay_ns / 1e6:.0f} ms)"
            )
        return t, None

    def capture_ns(self, raw: RawFrame) -> int | None:
        """None when the frame cannot be timed (clock not synchronised yet; or no usable device stamp and no
        good frame yet whose transfer delay a receive-time fallback could use)."""
        self.fallback_reason = None
        if self.timing.stamp == "receive":
            return raw.receive_ns - self.latency_ns
        if self.clock is None or not self.clock.ready:
            return None
        t, why = self._check(raw)
        if t is not None:
            self._delays.append(raw.receive_ns - t)
            return t - self.latency_ns
        self.fallback_reason = why
        if not self._delays:
            return None
        self.fallbacks += 1
        return raw.receive_ns - int(np.median(self._delays)) - self.latency_ns


class DropCounter:
    """Counts frames lost between consecutive device frame ids."""

    def __init__(self) -> None:
        self.last: int | None = None
        self.dropped = 0
        self.resyncs = 0

    def observe(self, frame_id: int | None) -> int:
        """Frames missing before ``frame_id`` (0 if none or unknown)."""
        if frame_id is None:
            return 0
        gap = 0
        if self.last is not None:
            if frame_id <= self.last:
                self.resyncs += 1  # counter reset (camera restart, reconnect)
            else:
                gap = frame_id - self.last - 1
                self.dropped += gap
        self.last = frame_id
        return gap

    def restart(self) -> None:
        self.last = None
