"""The base every service runs on.

One zenoh session per process; a liveliness token ``.../live/<service>``; a health queryable
``.../health/<service>``; typed inboxes that move decoded messages from zenoh's callback threads into asyncio
(``call_soon_threadsafe``) with drop/reject counters; typed publishers with the QoS of ``common.keys``; the
clock (wall or lockstep); uvloop; SIGINT/SIGTERM undeclare everything and close the session.

A service is ``async def run(rt: Runtime, cfg: MyConfig) -> None``; ``python -m services.<name>`` only calls
``main(...)`` here. Never fork after a session is open (zenoh's runtime does not survive it).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import gc
import logging
import os
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Awaitable, Callable
from typing import Any, Generic, NoReturn, TypeVar

import zenoh

from common import codec
from common.clock import Clock, LockstepClock, WallClock, wait_set
from common.config import ServiceConfig, ZenohConfig, load_config
from common.errors import ConfigError, DecodeError, HommiError, TopicTimeout
from common.keys import LOCKSTEP_QOS, QOS, Keys, QoS, Stream
from common.logging import setup_logging
from common.schemas import Clock as ClockMsg
from common.schemas import ClockAck, Health, Message, StreamHealth

M = TypeVar("M", bound=Message)
C = TypeVar("C", bound=ServiceConfig)
log = logging.getLogger("hommi.service")

_PRIORITY = {
    "real_time": zenoh.Priority.REAL_TIME,
    "interactive_high": zenoh.Priority.INTERACTIVE_HIGH,
    "interactive_low": zenoh.Priority.INTERACTIVE_LOW,
    "data_high": zenoh.Priority.DATA_HIGH,
    "data": zenoh.Priority.DATA,
    "data_low": zenoh.Priority.DATA_LOW,
}
_CONGESTION = {"drop": zenoh.CongestionControl.DROP, "block": zenoh.CongestionControl.BLOCK}
ENCODING = "application/msgpack"


def zenoh_config(z: ZenohConfig, service: str | None = None) -> zenoh.Config:
    """A zenoh ``Config`` from our typed section (scouting off unless asked). ``service`` names the process for
    ``{service}`` in the TLS certificate paths."""
    import json

    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps(z.mode))
    cfg.insert_json5("connect/endpoints", json.dumps(z.connect))
    if z.listen or z.mode == "router":
        cfg.insert_json5("listen/endpoints", json.dumps(z.listen))
    cfg.insert_json5("scouting/multicast/enabled", json.dumps(z.multicast_scouting))
    cfg.insert_json5("scouting/gossip/enabled", json.dumps(z.mode != "client"))
    cfg.insert_json5("transport/shared_memory/enabled", json.dumps(z.shared_memory))
    cfg.insert_json5("transport/link/tx/lease", json.dumps(z.lease_ms))
    cfg.insert_json5("transport/link/tx/keep_alive", json.dumps(4))
    for k, v in tls_settings(z, service).items():
        cfg.insert_json5(k, json.dumps(v))
    for k, v in z.extra.items():
        cfg.insert_json5(k, json.dumps(v))
    return cfg


def tls_settings(z: ZenohConfig, service: str | None = None) -> dict[str, Any]:
    """The zenoh config keys for mTLS (empty without ``z.tls``); checks endpoints and files first.

    Both sides send a certificate (``enable_mtls`` on the client too, or it never presents one) and only tls
    links are allowed (``transport/link/protocols``), so a plain-tcp endpoint fails at open instead of silently
    bypassing the ACL.
    """
    from pathlib import Path

    endpoints = [*z.connect, *z.listen]
    if z.tls is None:
        bad = [e for e in endpoints if e.startswith(("tls/", "quic/"))]
        if bad:
            raise ConfigError(f"endpoints {bad} need zenoh.tls (ca, cert, key); see deploy/robot.yaml")
        return {}
    plain = [e for e in endpoints if not e.startswith("tls/")]
    if plain:
        raise ConfigError(f"zenoh.tls is set but endpoints {plain} are not tls/...; mTLS needs every link on tls")
    t = z.tls.for_service(service)
    for what, path in (("ca", t.ca), ("cert", t.cert), ("key", t.key)):
        if not Path(path).is_file():
            raise ConfigError(f"zenoh.tls.{what}: {path!r} does not exist (make certs, or python -m deploy.certs)")
    tls: dict[str, Any] = {
        "root_ca_certificate": t.ca,
        "enable_mtls": True,
        "verify_name_on_connect": t.verify_name,
        "close_link_on_expiration": t.close_link_on_expiration,
    }
    if z.listen or z.mode == "router":
        tls |= {"listen_certificate": t.cert, "listen_private_key": t.key}
    if z.connect:
        tls |= {"connect_certificate": t.cert, "connect_private_key": t.key}
    return {"transport/link/tls": tls, "transport/link/protocols": ["tls"]}


def _seq_field(m: Message) -> int:
    return int(getattr(m, "seq", -1))


def _no_seq(m: Message) -> int:
    return -1


class Inbox(Generic[M]):
    """Decoded messages of one subscribed key, handed to the event loop.

    ``latest``: one slot, a newer message replaces an unread one (counted as dropped).
    ``fifo``: a queue of ``depth``; overflow drops the oldest (counted).
    Undecodable or invalid payloads are counted as rejected and never reach the service.

    ``on_thread``: ``on_message`` runs on zenoh's callback thread right after decoding and validation, without the
    hop into the event loop (a request path that hands work straight to a worker thread). The callback must be
    thread-safe and must not touch asyncio objects; such an inbox buffers nothing (``get`` is not for it).
    """

    def __init__(
        self,
        rt: Runtime,
        name: str,
        key: str,
        schema: type[M],
        qos: QoS,
        on_message: Callable[[M], None] | None = None,
        seq_of: Callable[[M], int] | None = None,
        on_thread: bool = False,
    ) -> None:
        if on_thread and on_message is None:
            raise ConfigError(f"inbox {name!r}: on_thread needs an on_message callback")
        self.rt = rt
        self.name = name
        self.key = key
        self.schema = schema
        self.qos = qos
        self.received = 0
        self.dropped = 0
        self.rejected = 0
        self.last_error = ""
        self.last_rx_ns: int | None = None
        self.last_seq = -1
        # decided once per schema: a getattr that misses on a pydantic model (Clock, ClockAck have no seq) goes
        # through BaseModel.__getattr__ and an AttributeError, ~17 us per message on the 2-core VM
        self._seq_of = seq_of or (_seq_field if "seq" in schema.model_fields else _no_seq)
        # With a callback the callback consumes every message; nothing is buffered (so nothing is "dropped").
        self._items: deque[M] = deque(maxlen=1 if qos.receiver == "latest" else qos.depth)
        self._buffer = on_message is None
        self._event = asyncio.Event()
        self._on_message = on_message
        self._on_thread = on_thread
        self._latest: M | None = None

    # zenoh callback thread ---------------------------------------------------------------------------
    def _callback(self, sample: zenoh.Sample) -> None:
        loop = self.rt.loop
        if loop.is_closed():
            return
        try:
            msg = self._decode(sample.payload.to_bytes())
        except DecodeError as e:
            loop.call_soon_threadsafe(self._reject, str(e))
            return
        except Exception as e:  # a bug in validation must not kill zenoh's thread
            loop.call_soon_threadsafe(self._reject, f"unexpected {type(e).__name__}: {e}")
            return
        if self._on_thread:
            self._deliver_here(msg)
            return
        with contextlib.suppress(RuntimeError):  # loop closed between the check and the call
            loop.call_soon_threadsafe(self._deliver, msg)

    def _decode(self, payload: bytes) -> Any:
        return codec.decode(payload, self.schema)

    def _deliver_here(self, msg: M) -> None:
        """``on_thread``: deliver on this (zenoh callback) thread; one thread per subscriber, so the plain counters
        below have one writer."""
        self.received += 1
        self.last_rx_ns = self.rt.clock.now_ns()
        self._latest = msg
        self.last_seq = max(self.last_seq, self._seq_of(msg))
        try:
            self._on_message(msg)  # type: ignore[misc]  # on_thread requires it (checked in __init__)
        except Exception as e:  # a bug in the service's callback must not kill zenoh's thread
            with contextlib.suppress(RuntimeError):
                self.rt.loop.call_soon_threadsafe(
                    self.rt.error, f"{self.name}: callback failed: {type(e).__name__}: {e}"
                )
        if self.rt.cfg.clock == "lockstep":  # lockstep catch-up waits on seqs (event loop)
            with contextlib.suppress(RuntimeError):
                self.rt.loop.call_soon_threadsafe(self.rt._notify_seq)

    # event-loop thread -------------------------------------------------------------------------------
    def _reject(self, err: str) -> None:
        self.rejected += 1
        if self.rejected <= 5 or self.rejected % 100 == 0:
            log.warning("rejected message", extra={"stream": self.name, "error": err, "count": self.rejected})
        self.last_error = err

    def _deliver(self, msg: M) -> None:
        self.received += 1
        self.last_rx_ns = self.rt.clock.now_ns()
        if self._buffer:
            if len(self._items) == self._items.maxlen:
                self.dropped += 1
            self._items.append(msg)
        self._latest = msg
        seq = self._seq_of(msg)
        self.last_seq = max(self.last_seq, seq)
        self._event.set()
        if self._on_message is not None:
            self._on_message(msg)
        self.rt._notify_seq()

    def inject(self, msg: M) -> None:
        """Deliver a message as if it came off the wire (tests, replay)."""
        self._deliver(msg)

    @property
    def latest(self) -> M | None:
        """The newest message ever received (not consumed by ``get``)."""
        return self._latest

    def take(self) -> M | None:
        """The oldest unread message, or None."""
        return self._items.popleft() if self._items else None

    def drain(self) -> list[M]:
        out = list(self._items)
        self._items.clear()
        return out

    async def get(self, timeout: float | None = None) -> M:
        while not self._items:
            self._event.clear()
            if timeout is None:
                await self._event.wait()
            else:
                try:
                    await asyncio.wait_for(self._event.wait(), timeout)
                except TimeoutError as e:
                    raise TopicTimeout(f"no message on {self.key} for {timeout} s") from e
        return self._items.popleft()

    def age_ms(self) -> float | None:
        if self.last_rx_ns is None:
            return None
        return (self.rt.clock.now_ns() - self.last_rx_ns) / 1e6

    def health(self) -> StreamHealth:
        return StreamHealth(
            key=self.key,
            schema_name=self.schema.SCHEMA,
            received=self.received,
            dropped=self.dropped,
            rejected=self.rejected,
            last_age_ms=self.age_ms(),
        )


class DeferredInbox(Inbox[Any]):
    """An inbox of ``codec.Deferred`` messages: on arrival only the envelope and the scalar ``fields`` are checked
    (``codec.defer``); the full validation runs when the service first calls ``get()`` on one, and a message that
    fails it then is counted as rejected here (``get`` runs on the event loop). For a high-rate stream whose
    messages are mostly never used; every message that is used is validated as in an ``Inbox``."""

    def __init__(self, rt: Runtime, name: str, key: str, schema: type[M], qos: QoS, fields: tuple[str, ...], **kw: Any):
        super().__init__(rt, name, key, schema, qos, **kw)
        self.fields = fields

    def _decode(self, payload: bytes) -> codec.Deferred[Any]:
        d = codec.defer(payload, self.schema, self.fields)
        d.on_error = self._reject
        return d


class Outbox(Generic[M]):
    """A declared publisher for one key and message type."""

    def __init__(self, rt: Runtime, name: str, key: str, schema: type[M], qos: QoS) -> None:
        self.rt = rt
        self.name = name
        self.key = key
        self.schema = schema
        self.qos = qos
        self.sent = 0
        self.bytes = 0
        self._pub = rt.session.declare_publisher(
            key,
            encoding=zenoh.Encoding(ENCODING).with_schema(f"{schema.SCHEMA}/{schema.VERSION}"),
            congestion_control=_CONGESTION[qos.congestion],
            priority=_PRIORITY[qos.priority],
            express=qos.express,
        )
        self.last_seq = -1
        self._last_payload: bytes | None = None
        self._has_seq = "seq" in schema.model_fields  # once per schema (a missing attribute costs an exception)

    def republish(self) -> None:
        """Send the last message again (lockstep: for a consumer that subscribed after it was sent)."""
        if self._last_payload is not None:
            self._pub.put(self._last_payload)

    def put(self, msg: M) -> int:
        if not isinstance(msg, self.schema):
            raise TypeError(f"{self.key} carries {self.schema.SCHEMA}, got {type(msg).__name__}")
        payload = codec.encode(msg)
        self._pub.put(payload)
        self._last_payload = payload
        self.sent += 1
        self.bytes += len(payload)
        if self._has_seq:
            seq = msg.seq  # type: ignore[attr-defined]  # the schema has the field
            if isinstance(seq, int):
                self.last_seq = seq
        return len(payload)

    @property
    def matched(self) -> bool:
        """Whether any subscriber (through the router too) listens to this key now."""
        return bool(self._pub.matching_status.matching)

    def put_bytes(self, payload: bytes) -> None:
        """Publish raw bytes (fuzzing, replay of recorded payloads)."""
        self._pub.put(payload)
        self.sent += 1

    def undeclare(self) -> None:
        with contextlib.suppress(Exception):
            self._pub.undeclare()


class Runtime:
    """Everything a service needs from the process: session, keys, clock, inboxes, health."""

    def __init__(
        self,
        name: str,
        cfg: ServiceConfig,
        session: zenoh.Session,
        loop: asyncio.AbstractEventLoop,
        *,
        clock_master: bool = False,
    ) -> None:
        self.name = name
        self.cfg = cfg
        self.session = session
        self.loop = loop
        self.keys = Keys(cfg.robot_id)
        self.qos = LOCKSTEP_QOS if cfg.clock == "lockstep" else QOS
        self.started_mono = time.monotonic()
        self.state: str = "starting"
        self.counters: dict[str, int] = {}
        self.metrics: dict[str, float] = {}
        self.errors: list[str] = []
        self.inboxes: dict[str, Inbox[Any]] = {}
        self.outboxes: dict[str, Outbox[Any]] = {}
        self._subs: list[Any] = []
        self._token: Any = None
        self._seq_event = asyncio.Event()
        self._extra_health: list[Callable[[], dict[str, float]]] = []
        self._acked_step = -1
        self._count_lock = threading.Lock()  # counters are bumped from worker and callback threads too
        self.clock: Clock
        self.clock_master = clock_master
        if clock_master:
            # The sim owns time: it replaces this with its own clock and publishes Clock messages itself.
            self.clock = WallClock()
        elif cfg.clock == "lockstep":
            self._ack_out = self.publisher("clock_ack", self.keys.clock_ack(name), ClockAck, Stream.CLOCK_ACK)
            lc = LockstepClock(
                ack=self._send_ack,
                catch_up=self.wait_for_seqs,
                timeout_s=cfg.lockstep_timeout_s,
                startup_timeout_s=cfg.lockstep_startup_timeout_s,
            )
            self.clock = lc
            self.subscribe("clock", self.keys.clock, ClockMsg, Stream.CLOCK, on_message=lc.on_clock)
        elif cfg.test_clock_offset_ms:
            off = int(cfg.test_clock_offset_ms * 1e6)
            self.clock = WallClock(lambda: time.monotonic_ns() + off)
        else:
            self.clock = WallClock()
        self._health_q = session.declare_queryable(self.keys.health(name), self._on_health_query)

    # ------------------------------------------------------------------------------------------ streams
    def subscribe(
        self,
        name: str,
        key: str,
        schema: type[M],
        stream: Stream,
        *,
        on_message: Callable[[M], None] | None = None,
        seq_of: Callable[[M], int] | None = None,
        qos: QoS | None = None,
        on_thread: bool = False,
    ) -> Inbox[M]:
        if name in self.inboxes:
            raise ConfigError(f"inbox {name!r} declared twice")
        inbox: Inbox[M] = Inbox(self, name, key, schema, qos or self.qos[stream], on_message, seq_of, on_thread)
        self._subs.append(self.session.declare_subscriber(key, inbox._callback))
        self.inboxes[name] = inbox
        return inbox

    def subscribe_deferred(
        self,
        name: str,
        key: str,
        schema: type[M],
        stream: Stream,
        fields: tuple[str, ...],
        *,
        on_message: Callable[[codec.Deferred[M]], None] | None = None,
    ) -> DeferredInbox:
        """Like ``subscribe``, but messages arrive as ``codec.Deferred`` (``DeferredInbox``): ``fields`` (ints >= 0
        or bools, e.g. ``("seq", "capture_ns")``) are read on arrival, the rest is validated on first use.
        A ``seq`` field, if listed, is the inbox's seq (lockstep catch-up)."""
        if name in self.inboxes:
            raise ConfigError(f"inbox {name!r} declared twice")
        seq_of = (lambda d: int(d.fields["seq"])) if "seq" in fields else (lambda d: -1)
        inbox = DeferredInbox(self, name, key, schema, self.qos[stream], fields, on_message=on_message, seq_of=seq_of)
        self._subs.append(self.session.declare_subscriber(key, inbox._callback))
        self.inboxes[name] = inbox
        return inbox

    def publisher(self, name: str, key: str, schema: type[M], stream: Stream) -> Outbox[M]:
        if name in self.outboxes:
            raise ConfigError(f"publisher {name!r} declared twice")
        out: Outbox[M] = Outbox(self, name, key, schema, self.qos[stream])
        self.outboxes[name] = out
        return out

    def _notify_seq(self) -> None:
        self._seq_event.set()

    async def wait_for_seqs(self, seqs: dict[str, int]) -> None:
        """Lockstep: wait until every subscribed key listed in ``seqs`` has delivered at least that seq."""
        wanted = [(ib, seqs[ib.key]) for ib in self.inboxes.values() if ib.key in seqs]
        deadline = time.monotonic() + self.cfg.lockstep_timeout_s
        while any(ib.last_seq < s for ib, s in wanted):
            self._seq_event.clear()
            left = deadline - time.monotonic()
            if left <= 0:
                missing = {ib.key: (ib.last_seq, s) for ib, s in wanted if ib.last_seq < s}
                raise TopicTimeout(f"lockstep inputs did not arrive: {missing}")
            await wait_set(self._seq_event, left)

    def _send_ack(self, msg: ClockMsg) -> None:
        if msg.step == self._acked_step:
            # The sim re-published this tick: someone has not acknowledged it, maybe a participant that subscribed
            # late and waits for a seq we sent before it listened (the bridge's first target, with a WBC slow to
            # start). Re-send our last messages, as the sim does for its own keys; consumers dedupe by seq.
            for o in self.outboxes.values():
                if o is not self._ack_out:
                    o.republish()
        self._acked_step = msg.step
        seqs = {o.key: o.last_seq for o in self.outboxes.values() if o.last_seq >= 0 and o is not self._ack_out}
        self._ack_out.put(ClockAck(service=self.name, t_ns=msg.t_ns, step=msg.step, seqs=seqs))

    # ------------------------------------------------------------------------------------------ health
    def count(self, name: str, n: int = 1) -> None:
        """Bump a health counter (any thread)."""
        with self._count_lock:
            self.counters[name] = self.counters.get(name, 0) + n

    def error(self, text: str) -> None:
        """Record a service error (shows in health, fails ``make up``)."""
        self.count("errors")
        if len(self.errors) < 50:
            self.errors.append(text)
        log.error(text)

    def add_health_metrics(self, fn: Callable[[], dict[str, float]]) -> None:
        self._extra_health.append(fn)

    def health(self) -> Health:
        metrics = dict(self.metrics)
        for fn in self._extra_health:
            try:
                metrics.update(fn())
            except Exception as e:  # health must answer even if a metric breaks
                metrics["health_metric_error"] = 1.0
                log.warning("health metric failed", extra={"error": str(e)})
        return Health(
            service=self.name,
            state=self.state,  # type: ignore[arg-type]
            uptime_s=time.monotonic() - self.started_mono,
            t_ns=self.clock.now_ns(),
            streams={n: ib.health() for n, ib in list(self.inboxes.items())},
            counters=self._counters_copy(),
            metrics=metrics,
            errors=list(self.errors),
        )

    def _counters_copy(self) -> dict[str, int]:
        with self._count_lock:
            return dict(self.counters)

    def _on_health_query(self, query: zenoh.Query) -> None:
        # Runs on a zenoh thread and reads plain counters, so it answers even while the loop is busy.
        reply_with(query, self.health)

    def declare_live(self) -> None:
        """Publish this service's liveliness token (idempotent)."""
        if self._token is None:
            self._token = self.session.liveliness().declare_token(self.keys.live(self.name))

    def close(self) -> None:
        if self._token is not None:
            with contextlib.suppress(Exception):
                self._token.undeclare()
            self._token = None
        for s in self._subs:
            with contextlib.suppress(Exception):
                s.undeclare()
        self._subs.clear()
        for o in self.outboxes.values():
            o.undeclare()
        with contextlib.suppress(Exception):
            self._health_q.undeclare()


def reply_with(query: zenoh.Query, make: Callable[[], Message]) -> None:
    """Answer a query with ``make()`` encoded (or an error reply naming what failed), then release it."""
    try:
        query.reply(query.key_expr, codec.encode(make()), encoding=ENCODING)
    except Exception as e:
        with contextlib.suppress(Exception):
            query.reply_err(f"{getattr(make, '__name__', 'reply')} failed: {e}")
    finally:
        query.drop()


def query_health(session: zenoh.Session, keys: Keys, service: str, timeout: float = 2.0) -> Health | None:
    """Ask one service for its health (blocking; for tools and tests)."""
    for reply in session.get(keys.health(service), timeout=timeout):
        if reply.ok is not None:
            return codec.decode(reply.ok.payload.to_bytes(), Health)
    return None


ServiceMain = Callable[[Runtime, C], Awaitable[None]]


async def open_session(z: ZenohConfig, service: str | None = None) -> zenoh.Session:
    """Open the process's zenoh session, retrying while the router is not reachable yet (boot order, restarts)."""
    deadline = time.monotonic() + z.open_retry_s
    delay = 0.1
    zenoh_config(z, service)  # config errors (endpoints, missing certificates) fail at once, not after retries
    while True:
        try:
            return await asyncio.to_thread(zenoh.open, zenoh_config(z, service))
        except zenoh.ZError as e:
            if time.monotonic() + delay > deadline:
                raise ConfigError(f"cannot open a zenoh session to {z.connect} ({z.mode}): {e}") from e
            log.warning("zenoh session not open yet, retrying", extra={"error": str(e), "retry_in_s": delay})
            await asyncio.sleep(delay)
            delay = min(1.0, delay * 2)


async def serve(
    name: str, cfg: C, main: ServiceMain[C], *, live_on_start: bool = True, clock_master: bool = False
) -> int:
    """Open the session, run ``main`` until it returns or SIGINT/SIGTERM, then tear everything down."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        with contextlib.suppress(NotImplementedError, RuntimeError):
            loop.add_signal_handler(sig, stop.set)
    session = await open_session(cfg.zenoh, name)
    rt: Runtime | None = None
    rc = 0
    try:
        rt = Runtime(name, cfg, session, loop, clock_master=clock_master)
        if live_on_start:
            rt.declare_live()
        log.info("service started", extra={"robot": cfg.robot_id, "clock": cfg.clock})
        task = asyncio.create_task(main(rt, cfg), name=f"{name}.main")
        stopper = asyncio.create_task(stop.wait())
        done, _ = await asyncio.wait({task, stopper}, return_when=asyncio.FIRST_COMPLETED)
        rt.state = "stopping"
        if task in done:
            exc = task.exception()
            if exc is not None:
                log.error("service failed", exc_info=exc)
                rc = 1
        else:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await asyncio.wait_for(task, 0.5)
        stopper.cancel()
    finally:
        if rt is not None:
            rt.close()
        session.close()
        log.info("service stopped", extra={"rc": rc})
    return rc


def main(name: str, cfg_cls: type[C], run: ServiceMain[C], argv: list[str] | None = None, **serve_kw: Any) -> None:
    """CLI of every service: ``python -m services.<name> --config FILE [--set key=value ...]``."""
    parser = argparse.ArgumentParser(prog=f"python -m services.{name}", description=(cfg_cls.__doc__ or "").strip())
    parser.add_argument("--config", help="YAML deployment or service config file")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    parser.add_argument("--print-config", action="store_true", help="print the resolved config as JSON and exit")
    args = parser.parse_args(argv)
    try:
        cfg = load_config(cfg_cls, name, args.config, args.set)
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    if args.print_config:
        print(cfg.model_dump_json(indent=2))
        return
    setup_logging(name, cfg.log_level)
    import uvloop

    try:
        rc = uvloop.run(serve(name, cfg, run, **serve_kw))
    except HommiError as e:
        logging.getLogger(f"hommi.{name}").error("service could not start", extra={"error": str(e)})
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    exit_now(rc)


def exit_now(rc: int) -> NoReturn:
    """End a process whose teardown is done (``serve`` returned: the service's own cleanup ran, its zenoh session
    is closed; or a tool that closed what it opened): flush the logs and stdio, then ``os._exit``.

    Skipped: the interpreter's finalisation (tearing down numpy, scipy, mujoco, pydantic, zenoh, ... module by
    module; joining worker threads left idle, e.g. an inference pool). Measured on the shared 2-core VM (CPU from
    the end of ``serve`` to exit, wait4 rusage): exec_bridge 0.13 s, policy_server 0.10 s, wbc 0.04 s; at load 15
    that was 0.9-1.5 s of wall time, and `make up` killed services that had stopped cleanly 15 ms after Ctrl-C
    because finalising outlasted their 1.5 s grace (tests/integration/test_launcher.py)."""
    logging.shutdown()
    with contextlib.suppress(Exception):
        sys.stdout.flush()
    with contextlib.suppress(Exception):
        sys.stderr.flush()
    os._exit(rc)


def freeze_gc() -> None:
    """After start-up (imports, models built, warm-up done): collect once, then move every surviving object to
    the permanent generation (``gc.freeze``), so that later full collections scan only what the service allocates
    while it runs instead of every module, model and schema loaded at start-up (measured on the 2-core VM under
    load ~10: a full collection of ~72k start-up objects took 57 ms, after ``freeze`` 0.003 ms). Thresholds stay
    Python's."""
    gc.collect()
    gc.freeze()


class GcPauses:
    """Garbage-collector pauses of this process (``gc.callbacks``), for health: collections per generation and
    the longest pause, so a latency spike can be told from a GC pause."""

    def __init__(self) -> None:
        self.counts = [0, 0, 0]
        self.max_ms = 0.0
        self.total_ms = 0.0
        self._t0 = 0.0
        gc.callbacks.append(self._cb)

    def _cb(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._t0 = time.perf_counter()
            return
        ms = (time.perf_counter() - self._t0) * 1e3
        self.counts[info.get("generation", 0)] += 1
        self.total_ms += ms
        self.max_ms = max(self.max_ms, ms)

    def metrics(self) -> dict[str, float]:
        c = self.counts
        return {
            "gc_gen0": c[0],
            "gc_gen1": c[1],
            "gc_gen2": c[2],
            "gc_max_ms": self.max_ms,
            "gc_total_ms": self.total_ms,
        }


def thread_name() -> str:
    return threading.current_thread().name
