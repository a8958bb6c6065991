"""One camera's reader: open, read, time, count; reopen it when it stops delivering.

``CameraReader.poll`` does one step and never sleeps beyond the source's read timeout, so tests drive it with
a fake clock; ``ReaderThread`` loops it. A failure to open (camera missing) or a lost camera (disconnected, or
no frame for ``stall_s``) puts the reader ``down``: it closes the source, reports the reason once per outage
(``on_error``), and retries every ``reconnect_s`` without touching any other camera. Counters: frames,
dropped (device frame-counter gaps), timeouts, disconnects, reconnects, open_failures, untimed (no clock sync
yet, or no usable device stamp and nothing to fall back on), non_monotonic (capture time not after the previous
one), clock_resyncs, stamp_fallbacks (device-timed frames stamped on receive because their device stamp was
unusable: ``timing.FrameTimer``). The first unusable device stamp of a run of them is reported (``on_error``)
with its reason; ``device_stamps`` is False while they last (a health flag).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Literal

from services.drivers.cameras.errors import CameraDisconnected, CameraError, CameraTimeout
from services.drivers.cameras.frames import TimedFrame
from services.drivers.cameras.source import FrameSource
from services.drivers.cameras.timing import DeviceClock, DropCounter, FrameTimer

log = logging.getLogger("hommi.cameras")
ReaderState = Literal["closed", "open", "down"]
COUNTERS = (
    "frames",
    "dropped",
    "timeouts",
    "disconnects",
    "reconnects",
    "open_failures",
    "untimed",
    "non_monotonic",
    "clock_resyncs",
    "stamp_fallbacks",
)


class CameraReader:
    def __init__(
        self,
        source: FrameSource,
        timer: FrameTimer,
        *,
        now_ns: Callable[[], int],
        read_timeout_s: float = 0.2,
        stall_s: float = 1.0,
        reconnect_s: float = 1.0,
        clock_sync_s: float = 1.0,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.source = source
        self.name = source.name
        self.timer = timer
        self.now_ns = now_ns
        self.read_timeout_s = read_timeout_s
        self.stall_ns = int(stall_s * 1e9)
        self.reconnect_ns = int(reconnect_s * 1e9)
        self.clock_sync_ns = int(clock_sync_s * 1e9)
        self.on_error = on_error or (log.error)
        self.state: ReaderState = "closed"
        self.counts = dict.fromkeys(COUNTERS, 0)
        self.last_error = ""
        self._drops = DropCounter()
        self._next_retry = 0
        self._next_clock = 0
        self._last_frame_ns = 0
        self._last_capture = -1
        self._seq = -1
        self._ever_open = False
        self._reported = False
        self._stamp_reported = False
        #: the last frame had a usable device stamp (None: receive-stamped camera, or no frame yet)
        self.device_stamps: bool | None = None

    @property
    def clock(self) -> DeviceClock | None:
        return self.timer.clock

    def resync_clock(self) -> None:
        """Forget the device clock mapping and latch again at the next poll (asked by the stereo pairer)."""
        if self.clock is not None:
            self.clock.reset()
            self.counts["clock_resyncs"] += 1
        self._next_clock = 0

    def fail(self, why: str, *, disconnect: bool) -> None:
        self.source.close()
        self.state = "down"
        self._next_retry = self.now_ns() + self.reconnect_ns
        if disconnect:
            self.counts["disconnects"] += 1
        self.last_error = why
        if not self._reported:
            self._reported = True
            self.on_error(why)

    def _open(self) -> bool:
        now = self.now_ns()
        if self.state == "down" and now < self._next_retry:
            return False
        try:
            self.source.open()
        except CameraError as e:
            self.counts["open_failures"] += 1
            self.fail(str(e), disconnect=False)
            return False
        if self._ever_open:
            self.counts["reconnects"] += 1
            log.info("camera reconnected", extra={"camera": self.name})
        self._ever_open = True
        self._reported = False
        self.state = "open"
        self._last_frame_ns = self.now_ns()
        self._drops.restart()
        if self.clock is not None:
            self.clock.reset()  # a reopened camera may have reset its counter
        self._next_clock = 0
        return True

    def _sync_clock(self) -> None:
        clk = self.clock
        now = self.now_ns()
        if clk is None or now < self._next_clock:
            return
        self._next_clock = now + self.clock_sync_ns
        sample = self.source.clock_sample()
        if sample is not None and clk.add(sample):
            self.counts["clock_resyncs"] += 1

    def poll(self) -> TimedFrame | None:
        """One step: (re)open if due, sync the device clock if due, read one frame and time it."""
        if self.state != "open" and not self._open():
            return None
        try:
            self._sync_clock()
            raw = self.source.read(self.read_timeout_s)
        except CameraTimeout:
            self.counts["timeouts"] += 1
            if self.now_ns() - self._last_frame_ns > self.stall_ns:
                self.fail(f"camera {self.name}: no frame for {self.stall_ns / 1e9:.1f} s", disconnect=True)
            return None
        except CameraDisconnected as e:
            self.fail(str(e), disconnect=True)
            return None
        self._last_frame_ns = raw.receive_ns
        self.counts["dropped"] += self._drops.observe(raw.frame_id)
        cap = self.timer.capture_ns(raw)
        self._note_stamp(cap)
        if cap is None:
            self.counts["untimed"] += 1
            return None
        if cap <= self._last_capture:
            self.counts["non_monotonic"] += 1
            return None
        self._last_capture = cap
        self._seq += 1
        self.counts["frames"] += 1
        return TimedFrame(self.name, self._seq, cap, raw)

    def _note_stamp(self, cap: int | None) -> None:
        if self.timer.timing.stamp != "device" or (cap is None and self.timer.fallback_reason is None):
            return  # receive stamps, or the clock is not synchronised yet
        why = self.timer.fallback_reason
        self.device_stamps = why is None
        if why is None:
            if self._stamp_reported:
                self._stamp_reported = False
                log.info("device timestamps usable again", extra={"camera": self.name})
            return
        if cap is not None:
            self.counts["stamp_fallbacks"] += 1
        if not self._stamp_reported:
            self._stamp_reported = True
            then = (
                "stamped on receive minus the transfer delay of the last good frames until they are usable again"
                if cap is not None
                else "frame dropped: no frame with a usable device stamp yet to fall back on (a camera without "
                "device timestamps needs timing.stamp 'receive', measured with services.drivers.cameras.latency)"
            )
            self.on_error(f"camera {self.name}: unusable device timestamp ({why}); {then}")

    def close(self) -> None:
        self.source.close()
        self.state = "closed"


class ReaderThread:
    """Runs ``reader.poll`` until stopped and hands each frame to ``on_frame`` (on this thread)."""

    def __init__(self, reader: CameraReader, on_frame: Callable[[TimedFrame], None]) -> None:
        self.reader = reader
        self.on_frame = on_frame
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"cam-{reader.name}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                f = self.reader.poll()
            except Exception as e:  # a bug must not kill the camera silently: report it, keep retrying
                self.reader.fail(f"camera {self.reader.name}: {type(e).__name__}: {e}", disconnect=True)
                f = None
            if f is not None:
                self.on_frame(f)
            elif self.reader.state == "down":
                self._stop.wait(0.05)

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)
        self.reader.close()
