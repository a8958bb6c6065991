"""The detached policy server.

- Observation windows arrive on ``policy/obs/<client>``; each client has one pending slot, so a newer request
  supersedes a queued one (counted). At most one request per client is in flight.
- Windows and frames are decoded and validated on zenoh's callback threads and handed from there straight to
  the one worker thread (the GPU is one device), which infers, encodes and publishes the reply: no hop through
  the event loop on the request path. The event loop keeps answering the metadata and health queryables.
- Replies go to ``policy/actions/<client>`` with the request id, model id, the anchor time echoed, dt and
  server-side stage timings. Action times are ``anchor + (i+1) dt``: the server never uses its own clock for them.
- A request whose queue wait already exceeds its budget (``deadline - anchor``) is answered ``expired`` instead of
  being inferred.
- The liveliness token appears only after the backend has been built and warmed up.
- Streamed inputs: ``PolicyFrame``s on ``policy/frames/<client>/...`` go into a ``FrameStore`` (the last
  ``frame_store_s`` per input, checked against the backend's obs_spec). A request that names frames
  (``frame_refs``) waits up to ``frame_wait_ms`` for any that has not arrived, then gets them filled in before the
  backend sees it, or a ``missing_frames`` reply naming what never came.
- A window whose ``episode`` differs from the client's previous one (a sim reset in a lockstep evaluation)
  resets the backend first (``PolicyBackend.reset``), on the worker thread, before its inference.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import threading
import time

import numpy as np
import zenoh

from common.action_layout import ACTION_DIM
from common.errors import HommiError
from common.keys import Stream
from common.schemas import ActionChunk, ObservationWindow, PolicyFrame, PolicyMeta
from common.service import GcPauses, Outbox, Runtime, freeze_gc, reply_with
from common.stats import Window
from services.policy_server.backend import PolicyBackend, make_backend
from services.policy_server.config import PolicyServerConfig
from services.policy_server.frames import FrameStore, Held

log = logging.getLogger("hommi.policy_server")
RATE_BURST = 10  # windows a client may send back to back before max_request_hz applies


class _Pending:
    __slots__ = ("frames", "frames_wait_ms", "missing", "obs", "rx_mono")

    def __init__(self, obs: ObservationWindow, rx_mono: float) -> None:
        self.obs = obs
        self.rx_mono = rx_mono
        self.frames: dict[str, list[Held]] = {}  # the named frames, taken from the store
        self.frames_wait_ms = 0.0
        self.missing = ""  # what never arrived (answered missing_frames)


class _Wake:
    """Wakes the worker (``set``, called with ``cond`` held)."""

    __slots__ = ("cond",)

    def __init__(self, cond: threading.Condition) -> None:
        self.cond = cond

    def set(self) -> None:
        self.cond.notify()


class PolicyServer:
    """Request state (pending slots, rate limits, the frame store) is guarded by ``cond``: windows and frames
    are decoded and validated on zenoh's callback threads and handed over there (``on_obs_from``,
    ``on_frame_from``); ``work`` is the worker thread that serves them. The event loop only answers metadata and
    health."""

    def __init__(self, rt: Runtime, cfg: PolicyServerConfig, backend: PolicyBackend) -> None:
        self.rt = rt
        self.cfg = cfg
        self.backend = backend
        self.pending: dict[str, _Pending] = {}
        self.in_flight: set[str] = set()
        self.outboxes: dict[str, Outbox[ActionChunk]] = {}
        self.cond = threading.Condition()
        self.wake = _Wake(self.cond)
        self._stop = False
        # The one inference thread (the GPU is one device): warm-up, then ``work``.
        self.pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="policy-infer")
        self.infer_ms = Window(cfg.stats_window, cfg.stats_skip)
        self.total_ms = Window(cfg.stats_window, cfg.stats_skip)
        self.last_request: dict[str, int] = {}
        self.last_rx: dict[str, float] = {}
        self._bucket: dict[str, tuple[float, float]] = {}
        self._warned: dict[tuple[str, str], int] = {}
        self.frames = FrameStore(backend.meta.obs_spec, cfg.frame_store_s, steps=backend.meta.obs_steps)
        self.episodes: dict[str, int] = {}  # worker thread only
        rt.add_health_metrics(lambda: {**self.infer_ms.summary("infer_ms"), **self.total_ms.summary("total_ms")})

    # ------------------------------------------------------------------------------------------ requests
    def on_obs_from(self, obs: ObservationWindow, key_client: str | None = None) -> None:
        """zenoh callback thread: a decoded, valid window (from ``policy/obs/<key_client>``)."""
        with self.cond:
            if key_client is not None and obs.client_id != key_client:
                self.mismatch(obs, key_client)
            else:
                self.on_obs(obs)

    def on_frame_from(self, f: PolicyFrame, key_client: str | None = None) -> None:
        """zenoh callback thread: a decoded, valid streamed input."""
        with self.cond:
            self.on_frame(f, key_client)

    def on_obs(self, obs: ObservationWindow) -> None:
        """A window (``cond`` held)."""
        now = time.monotonic()
        client = obs.client_id
        last = self.last_request.get(client, -1)
        if obs.request_id <= last:
            if now - self.last_rx.get(client, now) < self.cfg.client_restart_s:
                self.rt.count("requests_out_of_order")
                self._warn("requests_out_of_order", client, request_id=obs.request_id, last=last)
                return
            self.rt.count("client_restarts")  # its ids started over after a silence: a restarted client
            log.info("client restarted", extra={"client": client, "request_id": obs.request_id, "last": last})
        if not self._take_token(client, now):
            self.rt.count("requests_rate_limited")
            self._warn("requests_rate_limited", client, max_request_hz=self.cfg.max_request_hz)
            return
        self.last_request[client] = obs.request_id
        self.last_rx[client] = now
        if client in self.pending:
            self.rt.count("requests_superseded")
        self.pending[client] = _Pending(obs, now)
        self.rt.count("requests")
        self.wake.set()

    def on_frame(self, f: PolicyFrame, key_client: str | None = None) -> None:
        """A streamed policy input (``cond`` held)."""
        if key_client is not None and f.client_id != key_client:
            self.rt.count("frames_key_mismatch")
            self._warn("frames_key_mismatch", key_client, named=f.client_id)
            return
        err = self.frames.add(f)
        if err is not None:
            self.rt.count("frames_rejected")
            self._warn("frames_rejected", f.client_id, error=err)
            return
        self.rt.count("frames")
        if self.pending:
            self.wake.set()  # a request may be waiting for it

    def _frames_ready(self, p: _Pending, now: float) -> float | None:
        """``cond`` held. None if ``p`` can be served now: it names no frames, they are all here (taken), or its
        wait (``frame_wait_ms`` from its arrival) is over (``p.missing`` says what never came). Otherwise the
        seconds left of its wait (the worker serves other clients meanwhile and wakes for a frame or then)."""
        obs = p.obs
        if not obs.frame_refs or p.frames or p.missing:
            return None
        missing = self.frames.missing(obs)
        if not missing:
            p.frames = self.frames.take(obs)
            p.frames_wait_ms = (now - p.rx_mono) * 1e3
            return None
        left = p.rx_mono + self.cfg.frame_wait_ms / 1e3 - now
        if left <= 0:
            p.missing = "; ".join(m.text() for m in missing)
            return None
        return left

    def _take_token(self, client: str, now: float) -> bool:
        """Per-client token bucket: ``max_request_hz`` sustained, bursts of ``RATE_BURST``."""
        tokens, t = self._bucket.get(client, (float(RATE_BURST), now))
        tokens = min(float(RATE_BURST), tokens + (now - t) * self.cfg.max_request_hz)
        ok = tokens >= 1.0
        self._bucket[client] = (tokens - 1.0 if ok else tokens, now)
        return ok

    def mismatch(self, obs: ObservationWindow, key_client: str) -> None:
        """A window on policy/obs/<a> that names client <b>: its reply would go to <b>'s key. Rejected."""
        self.rt.count("requests_key_mismatch")
        self._warn("requests_key_mismatch", key_client, named=obs.client_id)

    def on_unknown_client(self, sample: zenoh.Sample) -> None:
        """zenoh thread: a window on policy/obs/<client> for a client not served. Counted, never decoded."""
        client = str(sample.key_expr).rsplit("/", 1)[-1]
        if client in self.cfg.clients:
            return
        with contextlib.suppress(RuntimeError):
            self.rt.loop.call_soon_threadsafe(self._unknown, client, len(sample.payload))

    def _unknown(self, client: str, nbytes: int) -> None:
        self.rt.count("requests_unknown_client")
        self._warn("requests_unknown_client", client, bytes=nbytes, served=self.cfg.clients)

    def _warn(self, kind: str, client: str, **extra: object) -> None:
        """A log line per kind and client: the first 5, then every 100th (the counters count all)."""
        n = self._warned.get((kind, client), 0) + 1
        self._warned[(kind, client)] = n
        if n <= 5 or n % 100 == 0:
            log.warning(kind.replace("_", " "), extra={"client": client, "count": n, **extra})

    def _outbox(self, client: str) -> Outbox[ActionChunk]:
        out = self.outboxes.get(client)
        if out is None:
            out = self.rt.publisher(
                f"actions_{client}", self.rt.keys.policy_actions(client), ActionChunk, Stream.POLICY_ACTIONS
            )
            self.outboxes[client] = out
        return out

    def _reply(
        self,
        obs: ObservationWindow,
        actions: np.ndarray,
        timings: dict[str, float],
        status: str = "ok",
        error: str = "",
        head_pose: np.ndarray | None = None,
    ) -> None:
        chunk = ActionChunk(
            client_id=obs.client_id,
            request_id=obs.request_id,
            model_id=self.backend.meta.model_id,
            anchor_ns=obs.anchor_ns,
            dt_ns=self.backend.meta.dt_ns,
            actions=actions,
            head_pose=head_pose,
            timings_ms=timings,
            status=status,  # type: ignore[arg-type]
            error=error,
        )
        self._outbox(obs.client_id).put(chunk)  # zenoh publishers are thread-safe

    def _infer_and_reply(self, p: _Pending, queue_ms: float) -> float:
        """Worker thread: infer, check, encode and publish. Returns the inference time in ms (-1: failed)."""
        obs = p.obs
        t_start = time.monotonic()
        empty = np.zeros((0, ACTION_DIM))
        try:
            obs = self.frames.fill(obs, p.frames)
            if self.episodes.setdefault(obs.client_id, obs.episode) != obs.episode:
                self.episodes[obs.client_id] = obs.episode
                self.backend.reset()
                self.rt.count("episodes")
            actions = np.asarray(self.backend.infer(obs), dtype=np.float64)
            meta = self.backend.meta
            want = (meta.action_horizon, ACTION_DIM + (7 if meta.head_pose else 0))
            if actions.shape != want or not np.isfinite(actions).all():
                raise HommiError(f"backend returned {actions.shape} (finite={np.isfinite(actions).all()}), want {want}")
            head = None
            if meta.head_pose:
                actions, head = actions[:, :ACTION_DIM], actions[:, ACTION_DIM:]
                head[:, 3:] /= np.linalg.norm(head[:, 3:], axis=1, keepdims=True)
        except Exception as e:  # a failing backend answers with an error, the server stays up
            self.rt.count("infer_errors")
            self.rt.error(f"inference failed for request {obs.request_id}: {e}")
            self._reply(obs, empty, {"queue_ms": queue_ms}, "error", str(e)[:500])
            return -1.0
        infer_ms = (time.monotonic() - t_start) * 1e3
        total_ms = (time.monotonic() - p.rx_mono) * 1e3
        timings = {"queue_ms": queue_ms, "infer_ms": infer_ms, "total_ms": total_ms}
        if p.frames:
            timings["frames_wait_ms"] = p.frames_wait_ms
        self._reply(obs, actions, timings, head_pose=head)
        return infer_ms

    def _serve_one(self, p: _Pending) -> None:
        """Worker thread: answer one request (expired, missing frames, or inferred)."""
        obs = p.obs
        queue_ms = (time.monotonic() - p.rx_mono) * 1e3
        budget_ms = (obs.deadline_ns - obs.anchor_ns) / 1e6
        if budget_ms > 0 and queue_ms > budget_ms:
            self.rt.count("requests_expired")
            self._reply(obs, np.zeros((0, 23)), {"queue_ms": queue_ms}, "expired", f"waited {queue_ms:.1f} ms > budget")
            return
        if p.missing:
            self.rt.count("requests_missing_frames")
            with self.cond:
                self._warn("requests_missing_frames", obs.client_id, missing=p.missing)
            self._reply(obs, np.zeros((0, 23)), {"queue_ms": queue_ms}, "missing_frames", p.missing[:500])
            return
        infer_ms = self._infer_and_reply(p, queue_ms)
        if infer_ms >= 0:
            self.infer_ms.add(infer_ms)
            self.total_ms.add((time.monotonic() - p.rx_mono) * 1e3)
            self.rt.count("replies")

    def _next(self) -> tuple[_Pending | None, float | None]:
        """``cond`` held: the next request to serve (clients round-robin: a served client's next request goes to
        the back), or None and how long until a request's frame wait ends (None: nothing waits)."""
        now = time.monotonic()
        wait: float | None = None
        for client, p in self.pending.items():
            left = self._frames_ready(p, now)
            if left is None:
                del self.pending[client]
                return p, None
            wait = left if wait is None else min(wait, left)
        return None, wait

    def work(self) -> None:
        """The worker thread: serve requests one at a time, the newest of each client, until ``stop``. A request
        still waiting for a streamed frame stays pending (woken by the frame or at the end of its wait)."""
        while True:
            with self.cond:
                p, wait = self._next()
                while p is None:
                    if self._stop:
                        return
                    self.cond.wait(wait)
                    p, wait = self._next()
                if self._stop:
                    return
                client = p.obs.client_id
                self.in_flight.add(client)
            try:
                self._serve_one(p)
            except Exception as e:  # one bad request never takes the server down
                self.rt.error(f"request {p.obs.request_id} from {client!r} failed: {type(e).__name__}: {e}")
            finally:
                with self.cond:
                    self.in_flight.discard(client)

    def stop(self) -> None:
        with self.cond:
            self._stop = True
            self.cond.notify_all()

    # ------------------------------------------------------------------------------------------ metadata
    def meta(self, ready: bool) -> PolicyMeta:
        m = self.backend.meta
        return PolicyMeta(
            model_id=m.model_id,
            backend=self.cfg.backend.name,
            dt_ns=m.dt_ns,
            obs_steps=m.obs_steps,
            action_horizon=m.action_horizon,
            obs_spec={k: list(v) for k, v in m.obs_spec.items()} | {"obs_dt_ns": [m.obs_dt_ns]},
            head_pose=m.head_pose,
            ready=ready,
        )


async def run(rt: Runtime, cfg: PolicyServerConfig) -> None:
    loop = asyncio.get_running_loop()
    backend = await loop.run_in_executor(None, make_backend, cfg.backend)
    server = PolicyServer(rt, cfg, backend)
    ready = False

    def on_meta(query: zenoh.Query) -> None:
        reply_with(query, lambda: server.meta(ready))

    queryable = rt.session.declare_queryable(rt.keys.policy_meta, on_meta)
    unknown_sub = None
    try:
        if cfg.clients:
            # Served clients only: a window of another client is counted by its key and never decoded.
            for client in cfg.clients:
                rt.subscribe(
                    f"obs_{client}",
                    rt.keys.policy_obs(client),
                    ObservationWindow,
                    Stream.POLICY_OBS,
                    on_message=lambda o, c=client: server.on_obs_from(o, c),
                    seq_of=lambda o: o.request_id,
                    on_thread=True,
                )
                server._outbox(client)
            unknown_sub = rt.session.declare_subscriber(rt.keys.policy_obs_any, server.on_unknown_client)
            for client in cfg.clients:
                rt.subscribe(
                    f"frames_{client}",
                    rt.keys.policy_frames_of(client),
                    PolicyFrame,
                    Stream.POLICY_FRAMES,
                    on_message=lambda f, c=client: server.on_frame_from(f, c),
                    on_thread=True,
                )
        else:
            rt.subscribe(
                "frames",
                rt.keys.policy_frames_any,
                PolicyFrame,
                Stream.POLICY_FRAMES,
                on_message=server.on_frame_from,
                on_thread=True,
            )
            rt.subscribe(
                "obs",
                rt.keys.policy_obs_any,
                ObservationWindow,
                Stream.POLICY_OBS,
                on_message=server.on_obs_from,
                seq_of=lambda o: o.request_id,
                on_thread=True,
            )
        if cfg.warmup:
            t0 = time.monotonic()
            await loop.run_in_executor(server.pool, backend.warmup)
            rt.metrics["warmup_s"] = time.monotonic() - t0
        freeze_gc()
        rt.add_health_metrics(GcPauses().metrics)
        ready = True
        rt.state = "ready"
        rt.declare_live()
        log.info("policy server ready", extra={"model_id": backend.meta.model_id, "backend": cfg.backend.name})
        await loop.run_in_executor(server.pool, server.work)
    finally:
        server.stop()
        with contextlib.suppress(Exception):
            queryable.undeclare()
        if unknown_sub is not None:
            with contextlib.suppress(Exception):
                unknown_sub.undeclare()
        server.pool.shutdown(wait=False, cancel_futures=True)
