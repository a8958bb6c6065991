"""The exec_bridge service: wires ``ExecBridge`` to zenoh and the robot clock.

Loop at ``tick_hz`` (100 Hz): take replies, publish an immediate hold if one is needed; every
``tick_hz/target_hz`` ticks publish the target; every ``target_hz/request_hz`` target ticks send a request.
Policy liveliness (``live/<policy_service>``) drives the handshake: on appearance the bridge fetches the
policy's metadata and starts over with an empty plan; on loss it holds within one internal tick.

Lockstep: a reply counts as arrived ``lockstep_policy_latency_ms`` of sim time after its request was sent; at
that tick the bridge waits for it (the sim waits for the bridge), so the loop stays deterministic. A change of the
Clock's episode (a sim reset) starts the bridge's episode afresh (``ExecBridge.new_episode``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time

import zenoh

from common import codec
from common.errors import DecodeError, PolicyError, TopicTimeout
from common.keys import Stream
from common.schemas import (
    ActionChunk,
    CameraFrame,
    ObservationWindow,
    PolicyFrame,
    PolicyMeta,
    RobotState,
    SceneObjects,
    WbcTarget,
)
from common.service import Outbox, Runtime
from common.stats import Window
from services.exec_bridge.bridge import ExecBridge
from services.exec_bridge.config import ExecBridgeConfig

log = logging.getLogger("hommi.exec_bridge")
_KIND_KEY = {"rgb": "rgb", "pointmap": "pointmap", "depth": "depth"}
#: What the bridge reads of each SceneObjects on arrival; the rest is validated when a window uses it.
OBJECTS_FIELDS = ("seq", "capture_ns")


def fetch_meta(session: zenoh.Session, key: str, timeout: float) -> PolicyMeta | None:
    """The policy's metadata, asking again until ``timeout``: right after a reconnect the server's liveliness
    token can reach the router before its queryable does, and a query then returns no reply at once."""
    deadline = time.monotonic() + timeout
    while True:
        for reply in session.get(key, timeout=max(0.05, deadline - time.monotonic())):
            if reply.ok is not None:
                try:
                    return codec.decode(reply.ok.payload.to_bytes(), PolicyMeta)
                except DecodeError as e:
                    log.warning("bad policy meta", extra={"error": str(e)})
        if time.monotonic() >= deadline:
            return None
        time.sleep(0.05)


def other_bridge_live(session: zenoh.Session, key: str, timeout: float) -> bool:
    return any(r.ok is not None for r in session.liveliness().get(key, timeout=timeout))


async def refuse_if_duplicate(rt: Runtime, cfg: ExecBridgeConfig) -> None:
    """One bridge drives a robot's WBC: if another exec_bridge of this robot is live (a second bridge, with the
    same client id or not), wait ``duplicate_wait_s`` for it to go (a restart whose predecessor's lease has not
    expired yet), then refuse to start. The first bridge is never disturbed."""
    key = rt.keys.live(rt.name)
    deadline = asyncio.get_running_loop().time() + cfg.duplicate_wait_s
    while await asyncio.to_thread(other_bridge_live, rt.session, key, 0.5):
        if asyncio.get_running_loop().time() >= deadline:
            rt.count("refused_duplicate")
            raise PolicyError(
                f"another exec_bridge is live for robot {rt.keys.robot_id!r} ({key}); a robot has one bridge "
                f"(client {cfg.client_id!r} would share or fight over its WBC targets): refusing to start"
            )
        await asyncio.sleep(0.2)


async def run(rt: Runtime, cfg: ExecBridgeConfig) -> None:
    if rt._token is None:  # started by `python -m services.exec_bridge` (live_on_start=False)
        await refuse_if_duplicate(rt, cfg)
        rt.declare_live()
    bridge = ExecBridge(cfg, rt.count)
    rt.add_health_metrics(bridge.metrics)
    loop = asyncio.get_running_loop()
    policy_names = sorted({n.replace("depth/", "pointmap/", 1) for n in cfg.inputs})  # depth serves the pointmap
    frame_outs: dict[str, Outbox[PolicyFrame]] = {
        name: rt.publisher(
            f"frames_{name.replace('/', '_')}",
            rt.keys.policy_frames(cfg.client_id, name),
            PolicyFrame,
            Stream.POLICY_FRAMES,
        )
        for name in policy_names
    }

    def on_frame(kind: str, f: CameraFrame) -> None:
        pf = bridge.on_frame(kind, f, rt.clock.now_ns())
        if pf is not None:  # a policy input: streamed now, named by the request that uses it
            frame_outs[pf.input].put(pf)

    for name in cfg.inputs:
        kind, _, cam = name.partition("/")
        rt.subscribe(
            f"{kind}_{cam}",
            rt.keys.camera(cam, _KIND_KEY[kind]),
            CameraFrame,
            Stream.CAMERA,  # type: ignore[arg-type]
            on_message=lambda f, k=kind: on_frame(k, f),
        )
    rt.subscribe("state", rt.keys.robot_state, RobotState, Stream.STATE, on_message=bridge.on_state)
    if cfg.privileged:
        rt.subscribe_deferred(
            "objects",
            rt.keys.sim_objects,
            SceneObjects,
            Stream.SIM_OBJECTS,
            OBJECTS_FIELDS,
            on_message=bridge.on_objects,
        )
    replies = rt.subscribe(
        "actions",
        rt.keys.policy_actions(cfg.client_id),
        ActionChunk,
        Stream.POLICY_ACTIONS,
        seq_of=lambda c: c.request_id,
    )
    req_out = rt.publisher("obs", rt.keys.policy_obs(cfg.client_id), ObservationWindow, Stream.POLICY_OBS)
    tgt_out = rt.publisher("target", rt.keys.wbc_target, WbcTarget, Stream.TARGET)

    # Liveliness of the policy server -> handshake events, handled on the loop.
    live_key = rt.keys.live(cfg.policy_service)
    live_events: asyncio.Queue[tuple[bool, int]] = asyncio.Queue()
    lost_to_hold = Window(200, 0)
    lost_at: list[int] = []  # robot time of an unanswered "server gone" decision

    def on_live(sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        with contextlib.suppress(RuntimeError):
            loop.call_soon_threadsafe(live_events.put_nowait, (alive, rt.clock.now_ns()))

    rt.add_health_metrics(lambda: lost_to_hold.summary("lost_to_hold_ms"))

    live_sub = rt.session.liveliness().declare_subscriber(live_key, on_live, history=True)

    async def handle_live(event: tuple[bool, int], now: int) -> None:
        alive, decided_ns = event
        if not alive and bridge.alive:
            lost_at.append(decided_ns)
        meta = None
        if alive:
            meta = await asyncio.to_thread(fetch_meta, rt.session, rt.keys.policy_meta, cfg.meta_timeout_s)
            if meta is None:
                rt.error("policy server is live but its metadata query failed")
                alive = False
        was_alive = bridge.alive
        try:
            bridge.set_policy(alive, meta, now)
        except PolicyError as e:
            rt.error(str(e))
            bridge.set_policy(False, None, now)
        if was_alive and not bridge.alive:
            # hold now, even if the server is back before the next tick (a reset link reconnects in ms): the
            # plan was flushed with it
            hold = bridge.poll(now)
            if hold is not None:
                tgt_out.put(hold)
        log.info(
            "policy server " + ("ready" if bridge.alive else "gone"),
            extra={"model_id": meta.model_id if meta else None},
        )

    tick_ns = int(1e9 / cfg.tick_hz)
    per_target = round(cfg.tick_hz / cfg.target_hz)
    per_request = round(cfg.target_hz / cfg.request_hz) * per_target
    lat_ns = int(cfg.lockstep_policy_latency_ms * 1e6)
    rt.state = "holding"
    if rt.clock.lockstep and cfg.lockstep_policy_startup_s > 0:
        # Hold the sim at its first tick until the policy is ready: a deterministic start.
        try:
            async with asyncio.timeout(cfg.lockstep_policy_startup_s):
                while not bridge.alive:
                    await handle_live(await live_events.get(), rt.clock.now_ns())
        except TimeoutError:
            rt.error(f"policy server not ready within {cfg.lockstep_policy_startup_s} s; starting without it")
    try:
        async for tick in rt.clock.ticker(tick_ns):
            now = rt.clock.now_ns()
            if tick.overrun:
                rt.count("overruns")
            if tick.episode != bridge.episode:  # lockstep: the sim was reset, this tick is the episode's first
                bridge.new_episode(tick.episode, tick.t_ns)
            while not live_events.empty():
                await handle_live(live_events.get_nowait(), now)
            # Lockstep: the reply is due at sent + latency; wait for it so the run is deterministic.
            fl = bridge.in_flight
            if rt.clock.lockstep and fl is not None and now >= fl.sent_ns + lat_ns and bridge.alive:
                # Wait for the reply, but not past a liveliness change (a server gone mid-request flushes the
                # request). Only what changes the request's fate ends the wait, never a wall-clock accident: a late
                # reply (the last request of the episode before a reset, answered after it) or a forged one is
                # counted and the wait goes on, and so does a liveliness event that changes nothing (a repeated
                # "alive"); otherwise the real reply would land at a wall-clock-dependent later tick.
                deadline = loop.time() + cfg.lockstep_reply_timeout_s
                while bridge.in_flight is fl and bridge.alive:
                    with contextlib.suppress(TopicTimeout):
                        bridge.on_reply(await replies.get(timeout=0.01), now)
                    while not live_events.empty():
                        await handle_live(live_events.get_nowait(), now)
                    if bridge.in_flight is fl and bridge.alive and loop.time() >= deadline:
                        rt.count("lockstep_reply_timeouts")
                        break
            if not rt.clock.lockstep or fl is None or now >= fl.sent_ns + lat_ns:
                while (chunk := replies.take()) is not None:
                    bridge.on_reply(chunk, now)
            hold = bridge.poll(now)
            if hold is not None:
                tgt_out.put(hold)
            if lost_at and bridge.hold_reason == "policy_lost":
                # the server was declared gone at lost_at[0]; the hold is out (now, or already by an earlier hold)
                lost_to_hold.add((rt.clock.now_ns() - lost_at[0]) / 1e6)
                lost_at.clear()
            idx = tick.t_ns // tick_ns
            if idx % per_target == 0:
                tgt = bridge.target(tick.t_ns, now)
                if tgt is not None:
                    tgt_out.put(tgt)
                rt.state = "holding" if bridge.hold_reason else "ready"
            if idx % per_request == 0:
                req = bridge.make_request(now)
                if req is not None:
                    req_out.put(req)
                    bridge.request_sent(req, now)
    finally:
        with contextlib.suppress(Exception):
            live_sub.undeclare()
