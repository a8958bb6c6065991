"""Latest-only mailboxes between zenoh's callback threads and the drawing thread (no rerun, no decoding).

A zenoh callback only swaps raw payload bytes into a ``Slot`` under a lock (microseconds), so however slowly the
viewer draws (a slow browser can stall rerun's logging), nothing upstream ever waits: older unread samples are
replaced and counted as dropped.
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class Sample:
    key: str
    payload: bytes


class Slot:
    """Keeps the newest ``depth`` samples of one subscription; older unread ones are dropped (counted)."""

    def __init__(self, name: str, depth: int = 1) -> None:
        if depth < 1:
            raise ValueError(f"slot {name!r}: depth must be >= 1, got {depth}")
        self.name = name
        self._items: deque[Sample] = deque(maxlen=depth)
        self._lock = threading.Lock()
        self.received = 0
        self.dropped = 0
        self.taken = 0

    def put(self, key: str, payload: bytes) -> None:
        with self._lock:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(Sample(key, payload))
            self.received += 1

    def take(self) -> list[Sample]:
        """Everything unread, oldest first."""
        with self._lock:
            out = list(self._items)
            self._items.clear()
        self.taken += len(out)
        return out
