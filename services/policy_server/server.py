"""The detached policy server.

- Observation windows arrive on ``policy/obs/<client>``; each client has one pending slot, so a newer request
  supersedes a queued one (counted). At most one request per client is in flight.
- Inference runs on one worker thread (the GPU is one device), so the event loop keeps answering the metadata
  and health queryables while it runs.
- Replies go to ``policy/actions/<client>`` with the request id, model id, the anchor time echoed, dt and
  server-side stage timings. Action times are ``anchor + (i+1) dt``: the server never uses its own clock for them.
- A request whose queue wait already exceeds its budget (``deadline - anchor``) is answered ``expired`` instead of
  being inferred.
- The liveliness token appears only after the backend has been built and warmed up.
- A window whose ``episode`` differs from the client's previous one (a sim reset in a lockstep evaluation)
  resets the backend first (``PolicyBackend.reset``), on the worker thread, before its inference.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import logging
import time

import numpy as np
import zenoh

from common.action_layout import ACTION_DIM
from common.errors import HommiError
from common.keys import Stream
from common.schemas import ActionChunk, ObservationWindow, PolicyMeta
from common.service import Outbox, Runtime, reply_with
from common.stats import Window
from services.policy_server.backend import PolicyBackend, make_backend
from services.policy_server.config import PolicyServerConfig

log = logging.getLogger("hommi.policy_server")
RATE_BURST = 10  # windows a client may send back to back before max_request_hz applies


class _Pending:
    __slots__ = ("obs", "rx_mono")

    def __init__(self, obs: ObservationWindow, rx_mono: float) -> None:
        self.obs = obs
        self.rx_mono = rx_mono


class PolicyServer:
    def __init__(self, rt: Runtime, cfg: PolicyServerConfig, backend: PolicyBackend) -> None:
        self.rt = rt
        self.cfg = cfg
        self.backend = backend
        self.pending: dict[str, _Pending] = {}
        self.in_flight: set[str] = set()
        self.outboxes: dict[str, Outbox[ActionChunk]] = {}
        self.wake = asyncio.Event()
        self.pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="policy-infer")
        self.infer_ms = Window(cfg.stats_window, cfg.stats_skip)
        self.total_ms = Window(cfg.stats_window, cfg.stats_skip)
        self.last_request: dict[str, int] = {}
        self.last_rx: dict[str, float] = {}
        self._bucket: dict[str, tuple[float, float]] = {}
        self._warned: dict[tuple[str, str], int] = {}
        self.episodes: dict[str, int] = {}  # worker thread only
        rt.add_health_metrics(lambda: {**self.infer_ms.summary("infer_ms"), **self.total_ms.summary("total_ms")})

    # ------------------------------------------------------------------------------------------ requests
    def on_obs(self, obs: ObservationWindow) -> None:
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
        self._outbox(obs.client_id).put(chunk)

    def _infer_and_reply(self, p: _Pending, queue_ms: float) -> float:
        """Worker thread: infer, check, encode and publish (zenoh publishers are thread-safe), so the reply
        leaves without another hop through the event loop. Returns the inference time in ms."""
        obs = p.obs
        t_start = time.monotonic()
        empty = np.zeros((0, ACTION_DIM))
        try:
            if self.episodes.setdefault(obs.client_id, obs.episode) != obs.episode:
                self.episodes[obs.client_id] = obs.episode
                self.backend.reset()
                self.rt.loop.call_soon_threadsafe(self.rt.count, "episodes")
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
            self.rt.loop.call_soon_threadsafe(self.rt.count, "infer_errors")
            self.rt.loop.call_soon_threadsafe(self.rt.error, f"inference failed for request {obs.request_id}: {e}")
            self._reply(obs, empty, {"queue_ms": queue_ms}, "error", str(e)[:500])
            return -1.0
        infer_ms = (time.monotonic() - t_start) * 1e3
        total_ms = (time.monotonic() - p.rx_mono) * 1e3
        self._reply(obs, actions, {"queue_ms": queue_ms, "infer_ms": infer_ms, "total_ms": total_ms}, head_pose=head)
        return infer_ms

    async def _serve_one(self, client: str, p: _Pending) -> None:
        obs = p.obs
        queue_ms = (time.monotonic() - p.rx_mono) * 1e3
        budget_ms = (obs.deadline_ns - obs.anchor_ns) / 1e6
        if budget_ms > 0 and queue_ms > budget_ms:
            self.rt.count("requests_expired")
            self._reply(
                obs,
                np.zeros((0, 23)),
                {"queue_ms": queue_ms},
                "expired",
                f"waited {queue_ms:.1f} ms > budget",
            )
            return
        self._outbox(obs.client_id)  # declared on the loop thread, used by the worker
        infer_ms = await asyncio.get_running_loop().run_in_executor(self.pool, self._infer_and_reply, p, queue_ms)
        if infer_ms >= 0:
            self.infer_ms.add(infer_ms)
            self.total_ms.add((time.monotonic() - p.rx_mono) * 1e3)
            self.rt.count("replies")

    async def loop(self) -> None:
        while True:
            await self.wake.wait()
            self.wake.clear()
            # Serve clients round-robin, one inference at a time, the newest request of each.
            for client in list(self.pending):
                if client in self.in_flight:
                    continue
                p = self.pending.pop(client, None)
                if p is None:
                    continue
                self.in_flight.add(client)
                try:
                    await self._serve_one(client, p)
                except Exception as e:  # one bad request never takes the server down
                    self.rt.error(f"request {p.obs.request_id} from {client!r} failed: {type(e).__name__}: {e}")
                finally:
                    self.in_flight.discard(client)
                if self.pending:
                    self.wake.set()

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
                    on_message=lambda o, c=client: server.on_obs(o) if o.client_id == c else server.mismatch(o, c),
                    seq_of=lambda o: o.request_id,
                )
            unknown_sub = rt.session.declare_subscriber(rt.keys.policy_obs_any, server.on_unknown_client)
        else:
            rt.subscribe(
                "obs",
                rt.keys.policy_obs_any,
                ObservationWindow,
                Stream.POLICY_OBS,
                on_message=server.on_obs,
                seq_of=lambda o: o.request_id,
            )
        if cfg.warmup:
            t0 = time.monotonic()
            await loop.run_in_executor(server.pool, backend.warmup)
            rt.metrics["warmup_s"] = time.monotonic() - t0
        ready = True
        rt.state = "ready"
        rt.declare_live()
        log.info("policy server ready", extra={"model_id": backend.meta.model_id, "backend": cfg.backend.name})
        await server.loop()
    finally:
        with contextlib.suppress(Exception):
            queryable.undeclare()
        if unknown_sub is not None:
            with contextlib.suppress(Exception):
                unknown_sub.undeclare()
        server.pool.shutdown(wait=False, cancel_futures=True)
