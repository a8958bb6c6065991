"""Stereo pairing: left and right frames of the same exposure, matched by capture time (robot clock).

With a hardware trigger both cameras expose together and their mapped device times agree to well under a
millisecond; with software triggers the two commands go out back to back. Either way a pair is two frames
whose capture times differ by at most ``tolerance_ns``; the older frame of a mismatch is dropped (counted per
side). ``resync_after`` mismatches in a row (a camera's clock mapping went off, a trigger line came loose)
flush both queues and ask for a resync (``needs_resync``), which re-latches both device clocks.
"""

from __future__ import annotations

from collections import deque

from services.drivers.cameras.frames import TimedFrame


class StereoPairer:
    def __init__(self, tolerance_ns: int, *, resync_after: int = 10, max_queue: int = 4) -> None:
        if tolerance_ns <= 0:
            raise ValueError(f"tolerance_ns must be > 0, got {tolerance_ns}")
        self.tolerance_ns = tolerance_ns
        self.resync_after = resync_after
        self.max_queue = max_queue
        self._q: tuple[deque[TimedFrame], deque[TimedFrame]] = (deque(), deque())
        self.pairs = 0
        self.unpaired = [0, 0]
        self.resyncs = 0
        self._mismatch_run = 0
        self.needs_resync = False
        self.last_skew_ns = 0

    def push(self, side: int, f: TimedFrame) -> list[tuple[TimedFrame, TimedFrame]]:
        """Add a frame of ``side`` (0 = left, 1 = right); returns the pairs completed by it, oldest first."""
        q = self._q[side]
        q.append(f)
        while len(q) > self.max_queue:
            q.popleft()
            self.unpaired[side] += 1
        out = []
        ql, qr = self._q
        while ql and qr:
            a, b = ql[0], qr[0]
            d = a.capture_ns - b.capture_ns
            if abs(d) <= self.tolerance_ns:
                out.append((ql.popleft(), qr.popleft()))
                self.pairs += 1
                self._mismatch_run = 0
                self.last_skew_ns = d
                continue
            older = 0 if d < 0 else 1
            self._q[older].popleft()
            self.unpaired[older] += 1
            self._mismatch_run += 1
            if self._mismatch_run >= self.resync_after:
                self.resyncs += 1
                self._mismatch_run = 0
                ql.clear()
                qr.clear()
                self.needs_resync = True
        return out

    def take_resync(self) -> bool:
        r, self.needs_resync = self.needs_resync, False
        return r
