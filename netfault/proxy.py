"""The fault-injecting TCP proxy (asyncio, on its own thread, so tests and tools drive it synchronously).

Each accepted connection is paired with a new connection to ``upstream``; bytes are forwarded in both directions
through a per-direction queue, each read stamped with its delivery time:

- latency: ``latency_ms`` plus uniform jitter in ``[-jitter_ms, +jitter_ms]`` (seeded), one way, per direction;
  delivery times never decrease, so a TCP stream is never reordered (jitter shows up as bunching, as on a real
  link with in-order delivery);
- bandwidth: with ``bandwidth_kbps`` a read of n bytes occupies the link for ``8 n / bandwidth`` after the
  previous one (per direction);
- stall: nothing is delivered until the stall ends (data stays buffered, connections stay open);
- partition: a stall that also holds new connections (accepted, but not connected upstream until it ends) and
  holds closes (a FIN does not cross a partition either); when it ends, what is still queued is delivered;
- reset: every open connection is closed with a TCP RST on both sides (SO_LINGER 0), at once or armed to cut the
  next read of at least ``min_read`` bytes after its first half (a reset in the middle of a message).

Counters (``counters()``) say what happened: connections, bytes, resets, partitions, stalls, applied delays.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
import socket
import struct
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

Direction = Literal["up", "down", "both"]
_EOF = object()
_RESET = object()


class LinkFaults(BaseModel):
    """Standing impairments of the link (each direction)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    latency_ms: float = Field(default=0.0, ge=0, description="one-way added delay")
    jitter_ms: float = Field(default=0.0, ge=0, description="uniform +- around latency_ms (clipped at 0)")
    bandwidth_kbps: float = Field(default=0.0, ge=0, description="per-direction cap in kbit/s; 0 = unlimited")


@dataclass
class _ResetArm:
    direction: Direction
    min_read: int


@dataclass
class _Conn:
    cid: int
    client: asyncio.StreamWriter
    upstream: asyncio.StreamWriter | None = None
    tasks: list[asyncio.Task[None]] = field(default_factory=list)
    closed: bool = False


class _Pipe:
    """One direction of one connection: reader -> timed queue -> writer."""

    def __init__(self, proxy: FaultProxy, conn: _Conn, direction: str, src: asyncio.StreamReader) -> None:
        self.proxy = proxy
        self.conn = conn
        self.direction = direction
        self.src = src
        self.queue: deque[tuple[float, object]] = deque()
        self.ready = asyncio.Event()
        self.space = asyncio.Event()
        self.space.set()
        self.buffered = 0
        self.last_at = 0.0
        self.link_free = 0.0

    async def read_loop(self) -> None:
        p = self.proxy
        try:
            while True:
                data = await self.src.read(1 << 16)
                if not data:
                    self._put(self._deliver_at(0), _EOF)
                    return
                arm = p._reset_arm
                if arm is not None and arm.direction in (self.direction, "both") and len(data) >= arm.min_read:
                    p._reset_arm = None
                    half = len(data) // 2
                    self._put(self._deliver_at(half), data[:half])
                    self._put(self.last_at, _RESET)
                    p._count("resets_mid_read")
                    return
                self._put(self._deliver_at(len(data)), data)
                while self.buffered > p.max_buffer_bytes:
                    self.space.clear()
                    await self.space.wait()
        except (ConnectionError, OSError):
            self._put(self._deliver_at(0), _EOF)

    def _deliver_at(self, n: int) -> float:
        p = self.proxy
        now = time.monotonic()
        f = p.faults
        lat = f.latency_ms / 1e3
        if f.jitter_ms:
            lat += p._rng.uniform(-f.jitter_ms, f.jitter_ms) / 1e3
        at = max(now + max(0.0, lat), self.last_at)
        if f.bandwidth_kbps and n:
            at = max(at, self.link_free) + 8.0 * n / (f.bandwidth_kbps * 1e3)
            self.link_free = at
        self.last_at = at
        if n:
            p._delays_ms.append((at - now) * 1e3)
        return at

    def _put(self, at: float, item: object) -> None:
        self.queue.append((at, item))
        if isinstance(item, bytes):
            self.buffered += len(item)
        self.ready.set()

    async def write_loop(self, dst: asyncio.StreamWriter) -> None:
        p = self.proxy
        while True:
            while not self.queue:
                self.ready.clear()
                await self.ready.wait()
            at, item = self.queue[0]
            delay = at - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            await p._wait_unblocked()
            self.queue.popleft()
            if item is _EOF:
                p._close(self.conn, reason=f"eof_{self.direction}")
                return
            if item is _RESET:
                p._rst(self.conn)
                return
            assert isinstance(item, bytes)
            self.buffered -= len(item)
            if self.buffered <= p.max_buffer_bytes:
                self.space.set()
            try:
                dst.write(item)
                await dst.drain()
            except (ConnectionError, OSError):
                p._close(self.conn, reason="write_error")
                return
            p._count(f"bytes_{self.direction}", len(item))


class FaultProxy:
    """A TCP proxy ``listen`` -> ``upstream`` with live and scripted faults (see the module docstring)."""

    def __init__(
        self,
        upstream: tuple[str, int],
        listen: tuple[str, int] = ("127.0.0.1", 0),
        *,
        faults: LinkFaults | None = None,
        seed: int = 0,
        max_buffer_bytes: int = 64 << 20,
    ) -> None:
        self.upstream = upstream
        self.listen = listen
        self.faults = faults or LinkFaults()
        self.max_buffer_bytes = max_buffer_bytes
        self._rng = random.Random(seed)
        self._blocked_until = 0.0  # stall or partition
        self._partition_until = 0.0
        self._reset_arm: _ResetArm | None = None
        self._conns: dict[int, _Conn] = {}
        self._next_cid = 0
        self._counters: dict[str, int] = {}
        self._delays_ms: deque[float] = deque(maxlen=20000)
        self._lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._started = threading.Event()
        self._stop: asyncio.Event | None = None
        self._error: BaseException | None = None
        self.port = 0

    # ------------------------------------------------------------------------------------------ lifecycle
    def start(self) -> FaultProxy:
        self._thread = threading.Thread(target=self._thread_main, name="netfault", daemon=True)
        self._thread.start()
        self._started.wait(10)
        if self._error is not None:
            raise self._error
        return self

    def stop(self) -> None:
        if self._loop is not None and self._stop is not None:
            with contextlib.suppress(RuntimeError):
                self._loop.call_soon_threadsafe(self._stop.set)
        if self._thread is not None:
            self._thread.join(5)

    def __enter__(self) -> FaultProxy:
        return self.start()

    def __exit__(self, *_: object) -> None:
        self.stop()

    def _thread_main(self) -> None:
        try:
            asyncio.run(self._serve())
        except BaseException as e:  # surfaced by start()
            self._error = e
            self._started.set()

    async def _serve(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._stop = asyncio.Event()
        server = await asyncio.start_server(self._on_client, self.listen[0], self.listen[1])
        self.port = int(server.sockets[0].getsockname()[1])
        self._started.set()
        async with server:
            await self._stop.wait()
            server.close()
            for c in list(self._conns.values()):
                self._close(c, reason="proxy_stopped")

    # ------------------------------------------------------------------------------------------ control (any thread)
    def set(self, faults: LinkFaults) -> None:
        """Replace the standing impairments (applies to bytes read from now on)."""
        self.faults = faults
        self._count("changes")

    def stall(self, duration_s: float) -> None:
        """Deliver nothing for ``duration_s`` (connections stay open, data is buffered)."""
        self._blocked_until = max(self._blocked_until, time.monotonic() + duration_s)
        self._count("stalls")

    def partition(self, duration_s: float) -> None:
        """Nothing crosses for ``duration_s``: no bytes, no closes, no new connections."""
        until = time.monotonic() + duration_s
        self._blocked_until = max(self._blocked_until, until)
        self._partition_until = max(self._partition_until, until)
        self._count("partitions")

    def heal(self) -> None:
        """End a stall or partition now."""
        self._blocked_until = self._partition_until = 0.0
        self._count("heals")

    def reset(self, *, min_read: int | None = None, direction: Direction = "both") -> None:
        """RST every open connection now, or (``min_read``) the first time a read of at least that many bytes
        crosses in ``direction``: its first half is delivered, then both sides get a RST."""
        if min_read is None:
            self._call(self._reset_all)
        else:
            self._reset_arm = _ResetArm(direction, min_read)
            self._count("resets_armed")

    @property
    def partitioned(self) -> bool:
        return time.monotonic() < self._partition_until

    def counters(self) -> dict[str, float]:
        with self._lock:
            out: dict[str, float] = dict(self._counters)
        out["connections_open"] = len(self._conns)
        d = sorted(self._delays_ms)
        if d:
            out["delay_ms_p50"] = round(d[len(d) // 2], 3)
            out["delay_ms_p99"] = round(d[min(len(d) - 1, int(0.99 * len(d)))], 3)
            out["delay_ms_max"] = round(d[-1], 3)
        return out

    # ------------------------------------------------------------------------------------------ internals
    def _call(self, fn, *args) -> None:  # type: ignore[no-untyped-def]
        if self._loop is None:
            raise RuntimeError("proxy not started")
        if threading.current_thread() is self._thread:
            fn(*args)
        else:
            self._loop.call_soon_threadsafe(fn, *args)

    def _count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self._counters[name] = self._counters.get(name, 0) + n

    async def _wait_unblocked(self) -> None:
        while True:
            left = self._blocked_until - time.monotonic()
            if left <= 0:
                return
            await asyncio.sleep(min(left, 0.05))

    async def _on_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._count("connections_accepted")
        if self.partitioned:
            self._count("connects_held")  # a SYN does not cross a partition either: connect when it ends
        while (left := self._partition_until - time.monotonic()) > 0:
            await asyncio.sleep(min(left, 0.05))
        cid = self._next_cid
        self._next_cid += 1
        conn = _Conn(cid, writer)
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.upstream)
        except OSError:
            self._count("upstream_refused")
            self._abort(writer)
            return
        conn.upstream = up_writer
        self._conns[cid] = conn
        self._count("connections")
        up = _Pipe(self, conn, "up", reader)
        down = _Pipe(self, conn, "down", up_reader)
        conn.tasks = [
            asyncio.create_task(up.read_loop()),
            asyncio.create_task(up.write_loop(up_writer)),
            asyncio.create_task(down.read_loop()),
            asyncio.create_task(down.write_loop(writer)),
        ]
        with contextlib.suppress(asyncio.CancelledError):  # the proxy stopping
            await asyncio.gather(*conn.tasks, return_exceptions=True)
        self._close(conn, reason="done")

    def _reset_all(self) -> None:
        for c in list(self._conns.values()):
            self._rst(c)
        self._count("resets_now")

    @staticmethod
    def _abort(w: asyncio.StreamWriter, rst: bool = False) -> None:
        if rst:
            sock = w.get_extra_info("socket")
            if sock is not None:
                with contextlib.suppress(OSError):
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
        with contextlib.suppress(Exception):
            w.transport.abort()

    def _rst(self, conn: _Conn) -> None:
        if conn.closed:
            return
        self._count("connections_reset")
        self._abort(conn.client, rst=True)
        if conn.upstream is not None:
            self._abort(conn.upstream, rst=True)
        self._close(conn, reason="reset")

    def _close(self, conn: _Conn, reason: str) -> None:
        if conn.closed:
            return
        conn.closed = True
        self._count(f"closed_{reason}")
        for w in (conn.client, conn.upstream):
            if w is not None:
                with contextlib.suppress(Exception):
                    w.close()
        for t in conn.tasks:
            if t is not asyncio.current_task():
                t.cancel()
        self._conns.pop(conn.cid, None)
