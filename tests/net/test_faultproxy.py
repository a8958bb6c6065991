"""The fault proxy on plain TCP (no zenoh): latency and jitter bounds with in-order bytes, bandwidth cap, stall,
partition (bytes, closes and new connections held), resets (now, and in the middle of a read), scripts."""

from __future__ import annotations

import socket
import threading
import time

import pytest

from netfault import FaultProxy, FaultScript, LinkFaults, Step
from netfault.script import run_script


class Sink:
    """A TCP server that records (arrival time, bytes) per connection, and when each connection was accepted."""

    def __init__(self) -> None:
        self.srv = socket.create_server(("127.0.0.1", 0))
        self.port = self.srv.getsockname()[1]
        self.accepted: list[float] = []
        self.chunks: list[list[tuple[float, bytes]]] = []
        self.errors: list[str] = []
        self.conns: list[socket.socket] = []
        threading.Thread(target=self._accept, daemon=True).start()

    def _accept(self) -> None:
        while True:
            try:
                c, _ = self.srv.accept()
            except OSError:
                return
            self.accepted.append(time.monotonic())
            self.conns.append(c)
            rec: list[tuple[float, bytes]] = []
            self.chunks.append(rec)
            threading.Thread(target=self._read, args=(c, rec), daemon=True).start()

    def _read(self, c: socket.socket, rec: list[tuple[float, bytes]]) -> None:
        try:
            while data := c.recv(1 << 16):
                rec.append((time.monotonic(), data))
        except OSError as e:
            self.errors.append(type(e).__name__)

    def data(self, i: int = 0) -> bytes:
        return b"".join(d for _, d in self.chunks[i]) if i < len(self.chunks) else b""

    def close(self) -> None:
        self.srv.close()
        for c in self.conns:
            c.close()


@pytest.fixture
def sink():  # type: ignore[no-untyped-def]
    s = Sink()
    yield s
    s.close()


def _wait(pred, timeout: float = 5.0) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < deadline, "condition not met"
        time.sleep(0.005)


def test_latency_with_jitter_stays_in_bounds_and_keeps_byte_order(sink: Sink) -> None:
    with FaultProxy(("127.0.0.1", sink.port), faults=LinkFaults(latency_ms=50, jitter_ms=20), seed=1) as fp:
        c = socket.create_connection(("127.0.0.1", fp.port))
        sent = []
        for i in range(60):
            msg = f"{i:04d}".encode()
            sent.append((time.monotonic(), msg))
            c.sendall(msg)
            time.sleep(0.01)
        _wait(lambda: len(sink.data()) == 240)
        assert sink.data() == b"".join(m for _, m in sent)  # nothing lost, nothing reordered
        k = fp.counters()
        c.close()
    # the proxy's own accounting: 30..70 ms each (in-order delivery can only push a read later, to <= 70 ms)
    assert 30.0 <= k["delay_ms_p50"] <= 70.0 and k["delay_ms_max"] <= 70.5
    # what the receiver saw: the first byte of each message no earlier than 30 ms after it was sent
    arrivals, pos = [], 0
    for t, d in sink.chunks[0]:
        for _ in range(len(d) // 4):
            arrivals.append(t)
        pos += len(d)
    lat = [(a - s) * 1e3 for a, (s, _) in zip(arrivals, sent, strict=True)]
    # never early; the upper bound only catches a proxy that holds data back (a receiver thread on a loaded
    # 2-core machine woke 170 ms late once at load 10: the proxy's own accounting above bounds the delay it adds)
    assert min(lat) >= 29.0 and max(lat) < 1000.0
    assert max(lat) - min(lat) > 15.0  # the jitter is really there


def test_bandwidth_cap_paces_bytes(sink: Sink) -> None:
    with FaultProxy(("127.0.0.1", sink.port), faults=LinkFaults(bandwidth_kbps=2000)) as fp:
        c = socket.create_connection(("127.0.0.1", fp.port))
        t0 = time.monotonic()
        c.sendall(b"x" * 100_000)  # 800 kbit at 2 Mbit/s: 0.4 s
        _wait(lambda: len(sink.data()) == 100_000)
        dt = sink.chunks[0][-1][0] - t0
        c.close()
    assert 0.35 <= dt <= 1.0, dt


def test_stall_holds_bytes_and_keeps_the_connection(sink: Sink) -> None:
    with FaultProxy(("127.0.0.1", sink.port)) as fp:
        c = socket.create_connection(("127.0.0.1", fp.port))
        c.sendall(b"a")
        _wait(lambda: sink.data() == b"a")
        t0 = time.monotonic()
        fp.stall(0.4)
        c.sendall(b"b")
        _wait(lambda: sink.data() == b"ab")
        assert sink.chunks[0][-1][0] - t0 >= 0.39
        assert fp.counters()["stalls"] == 1 and fp.counters()["connections_open"] == 1
        c.close()


def test_partition_holds_bytes_closes_and_new_connections(sink: Sink) -> None:
    with FaultProxy(("127.0.0.1", sink.port)) as fp:
        c1 = socket.create_connection(("127.0.0.1", fp.port))
        c1.sendall(b"1")
        _wait(lambda: sink.data(0) == b"1")
        t0 = time.monotonic()
        fp.partition(0.5)
        c1.sendall(b"2")
        c1.close()  # the FIN is held too
        c2 = socket.create_connection(("127.0.0.1", fp.port))  # accepted by the proxy, held before upstream
        c2.sendall(b"3")
        time.sleep(0.2)
        assert len(sink.accepted) == 1 and sink.data(0) == b"1"
        _wait(lambda: len(sink.accepted) == 2 and sink.data(1) == b"3")
        assert sink.accepted[1] - t0 >= 0.49
        assert sink.data(0) == b"12"
        k = fp.counters()
        assert k["partitions"] == 1 and k["connects_held"] == 1
        c2.close()


def test_reset_now_sends_rst_to_both_sides(sink: Sink) -> None:
    with FaultProxy(("127.0.0.1", sink.port)) as fp:
        c = socket.create_connection(("127.0.0.1", fp.port))
        c.sendall(b"x")
        _wait(lambda: sink.data() == b"x")
        fp.reset()
        with pytest.raises(ConnectionResetError):
            c.settimeout(2)
            c.recv(10)
        _wait(lambda: sink.errors == ["ConnectionResetError"])
        assert fp.counters()["connections_reset"] == 1
        c.close()


def test_armed_reset_cuts_a_message_in_the_middle(sink: Sink) -> None:
    with FaultProxy(("127.0.0.1", sink.port)) as fp:
        c = socket.create_connection(("127.0.0.1", fp.port))
        c.sendall(b"small")
        _wait(lambda: sink.data() == b"small")
        fp.reset(min_read=4000, direction="up")
        c.sendall(b"tiny")  # below min_read: passes
        _wait(lambda: sink.data() == b"smalltiny")
        c.sendall(b"M" * 8000)
        _wait(lambda: sink.errors == ["ConnectionResetError"])
        got = sink.data()
        assert got.startswith(b"smalltiny") and 0 < got.count(b"M") < 8000  # part of the message, not all
        k = fp.counters()
        assert k["resets_mid_read"] == 1 and k["connections_reset"] == 1
        c.close()


def test_script_applies_steps_in_time(sink: Sink) -> None:
    script = FaultScript(
        steps=[
            Step(at_s=0.0, action="set", latency_ms=30),
            Step(at_s=0.2, action="stall", duration_s=0.1),
            Step(at_s=0.3, action="set"),
        ]
    )
    with FaultProxy(("127.0.0.1", sink.port)) as fp:
        applied = run_script(fp, script)
        assert [round(t, 1) for t, _ in applied] == [0.0, 0.2, 0.3]
        assert fp.faults == LinkFaults() and fp.counters()["stalls"] == 1
    with pytest.raises(ValueError, match="duration_s"):
        Step(at_s=1, action="partition")
