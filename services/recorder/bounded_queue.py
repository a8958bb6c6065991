"""A queue bounded in messages and bytes between zenoh's callback threads and the writer thread.

``put`` never blocks (a zenoh callback must not): when either bound would be exceeded the new item is dropped and
counted per key, so memory never grows past ``max_bytes`` (plus one item) however slow the disk is.
"""

from __future__ import annotations

import threading
from collections import deque

from recording.writer import Received


class BoundedQueue:
    def __init__(self, max_messages: int, max_bytes: int) -> None:
        if max_messages < 1 or max_bytes < 1:
            raise ValueError(f"bounds must be >= 1, got max_messages={max_messages} max_bytes={max_bytes}")
        self.max_messages = max_messages
        self.max_bytes = max_bytes
        self._items: deque[Received] = deque()
        self._bytes = 0
        self._cond = threading.Condition()
        self.put_count = 0
        self.dropped = 0
        self.dropped_by_key: dict[str, int] = {}
        self.peak_bytes = 0
        self.peak_messages = 0

    def put(self, item: Received) -> bool:
        """Enqueue without blocking; False (and counted) if the queue is full."""
        n = len(item.payload)
        with self._cond:
            if len(self._items) >= self.max_messages or (self._items and self._bytes + n > self.max_bytes):
                self._count_drop(item.key)
                return False
            self._items.append(item)
            self._bytes += n
            self.put_count += 1
            self.peak_bytes = max(self.peak_bytes, self._bytes)
            self.peak_messages = max(self.peak_messages, len(self._items))
            self._cond.notify()
            return True

    def drop(self, key: str) -> None:
        """Count a sample that was never offered (e.g. the writer failed)."""
        with self._cond:
            self._count_drop(key)

    def _count_drop(self, key: str) -> None:
        self.dropped += 1
        self.dropped_by_key[key] = self.dropped_by_key.get(key, 0) + 1

    @property
    def received(self) -> int:
        """Every sample offered: queued + dropped."""
        return self.put_count + self.dropped

    def get(self, timeout: float | None) -> Received | None:
        """The oldest item, waiting up to ``timeout`` seconds; None on timeout."""
        with self._cond:
            if not self._items and not self._cond.wait_for(lambda: bool(self._items), timeout):
                return None
            item = self._items.popleft()
            self._bytes -= len(item.payload)
            return item

    def wake(self) -> None:
        with self._cond:
            self._cond.notify_all()

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)

    @property
    def bytes(self) -> int:
        with self._cond:
            return self._bytes
