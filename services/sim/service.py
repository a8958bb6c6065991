"""The sim service: a ``SimLoop`` wired to zenoh, on exactly the keys and messages of the robot driver.

Publishes RobotState (``keys.robot_state``), CameraFrames (``keys.camera(cam, kind)``), SceneStatus
(``keys.scene_status``), the privileged SceneObjects with every state (``keys.sim_objects``, sim only) and, in
lockstep, the Clock (``keys.clock``); subscribes to RobotCommand (``keys.robot_command``), SimReset
(``keys.sim_reset``) and, in lockstep, ClockAck (``keys.clock_ack_any``). The plant lives on one worker
thread (it owns the GL context); the event loop only publishes and waits.

Lockstep (``clock: lockstep``), at each control step ``k`` with time ``t_k`` (the plant is called on the event
loop itself: nothing else runs meanwhile, and two thread hops per step are saved):
  (a) publish RobotState stamped ``t_k``;
  (b) publish ``Clock(t_ns=t_k, step=k, seqs={key: last seq})`` for the state key and every camera key, naming
      the SceneObjects and camera frames of this tick too, which are published right after it (a participant's
      catch-up waits for what the Clock names; the WBC, which needs only the state, starts at once);
  (c) wait for ``ClockAck(step=k)`` from the services in ``lockstep_participants`` that publish the
      RobotCommand (``lockstep_command_participants``: the WBC); every ``lockstep_republish_s`` of waiting,
      re-publish the last message of every key in ``seqs`` and then the same Clock (a participant that
      subscribed late catches up; participants dedupe by step and seq); after ``lockstep_timeout_s``
      (``lockstep_startup_timeout_s`` for step 0, the handshake every participant acknowledges without acting,
      see ``common.clock.LockstepTicker``; step 0 waits for every participant) fail with ``TopicTimeout`` naming
      the silent participants;
  (d) take the newest RobotCommand received (a participant publishes its command for ``t_k`` before it acks;
      a command stamped otherwise is still applied and counted as ``lockstep_stamp_mismatch``);
      commands are read from a zenoh FIFO channel, not a callback: zenoh-python runs every callback subscriber
      on its own thread, so a callback could hand the tick's ack to the loop before the command sent ahead of
      it (measured: 1 in 10 ticks), while a channel already holds the command when the ack callback runs;
  (e) step physics ``control_dt`` (``control_dt / physics_dt`` substeps);
  (f) wait for the other participants' ``ClockAck(step=k)`` as in (c) (the bridge, an evaluation: they work on
      tick ``k`` while physics runs; nothing they publish is read before this point: their targets are named by
      the next Clock, their resets read in (g));
  (g) apply the newest SimReset received (read from a FIFO channel like the commands, so one a participant
      published before its ack is always here): a new episode (``SimLoop.new_episode``) whose first tick is
      step k+1, with ``Clock.episode`` incremented. A reset that does not advance the episode is rejected
      (counted ``resets_rejected``).
Health metrics ``lockstep_<phase>_ms_{p50,mean}`` split a step's wall time: tick (state, captures, frames due),
publish (a, b), acks (c), physics (d, e), rest (f, g), step (all); ``lockstep_<phase>_cpu_ms_mean`` is the event-loop
thread's CPU time per step in each (wall minus CPU is waiting: for acks, or for the cores other threads hold).

Wall mode (``clock: wall``): sim time starts at ``time.monotonic_ns()`` and each step waits for the wall clock
to reach it; if the sim falls more than ``realtime_max_lag_s`` behind it skips ahead (counted as
``realtime_slips``). Commands are taken as in (d), without the stamp check.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any, TypeVar

import zenoh

from common import codec
from common.errors import DecodeError, TopicTimeout
from common.keys import Stream
from common.schemas import CameraFrame, ClockAck, Message, RobotCommand, RobotState, SceneObjects, SceneStatus, SimReset
from common.schemas import Clock as ClockMsg
from common.service import Inbox, Outbox, Runtime
from common.stats import Window
from services.sim.config import SimConfig
from services.sim.loop import SimLoop, TickOutput
from services.sim.plant import SimPlant
from services.sim.sim_clock import SimClock

log = logging.getLogger("hommi.sim")
T = TypeVar("T")


class SimService:
    """Owns the plant thread, the publishers and the two run loops."""

    def __init__(self, rt: Runtime, cfg: SimConfig) -> None:
        self.rt = rt
        self.cfg = cfg
        self.lockstep = cfg.clock == "lockstep"
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sim-plant")
        self.plant: SimPlant | None = None
        self.loop: SimLoop | None = None
        self.clock = SimClock(round(cfg.start_time_s * 1e9), lockstep=self.lockstep)
        rt.clock = self.clock
        k = rt.keys
        self._state_out = rt.publisher("state", k.robot_state, RobotState, Stream.STATE)
        self._scene_out = rt.publisher("scene", k.scene_status, SceneStatus, Stream.STATUS)
        self._objects_out = rt.publisher("objects", k.sim_objects, SceneObjects, Stream.SIM_OBJECTS)
        self._clock_out = rt.publisher("clock", k.clock, ClockMsg, Stream.CLOCK) if self.lockstep else None
        self._cam_out: dict[tuple[str, str], Outbox[CameraFrame]] = {}
        self._last: dict[str, tuple[Outbox[Any], Message]] = {}
        # The inbox only keeps the stream's health counters; samples come from the FIFO channel (see (d)).
        self.commands: Inbox[RobotCommand] = Inbox(rt, "command", k.robot_command, RobotCommand, rt.qos[Stream.COMMAND])
        rt.inboxes["command"] = self.commands
        self._cmd_sub = rt.session.declare_subscriber(k.robot_command, zenoh.handlers.FifoChannel(1024))
        self.resets: Inbox[SimReset] = Inbox(rt, "reset", k.sim_reset, SimReset, rt.qos[Stream.SIM_RESET])
        rt.inboxes["reset"] = self.resets
        self._reset_sub = rt.session.declare_subscriber(k.sim_reset, zenoh.handlers.FifoChannel(64))
        self._acks: dict[int, set[str]] = {}
        self._ack_seqs: dict[str, int] = {}
        self._ack_event = asyncio.Event()
        self._step = -1
        if self.lockstep:
            rt.subscribe("clock_ack", k.clock_ack_any, ClockAck, Stream.CLOCK_ACK, on_message=self._on_ack)
        self._rtf_window: deque[tuple[int, int]] = deque(maxlen=200)
        self._phase = {n: Window(500) for n in ("tick", "publish", "acks", "physics", "rest", "step")}
        self._phase_cpu = dict.fromkeys(self._phase, 0.0)  # main-thread CPU seconds per phase since the start
        rt.add_health_metrics(self._metrics)

    # ------------------------------------------------------------------------------------------ set-up
    async def _in_plant(self, fn: Callable[..., T], *args: Any) -> T:
        return await asyncio.get_running_loop().run_in_executor(self._executor, fn, *args)

    async def start(self) -> None:
        self.plant = await self._in_plant(SimPlant, self.cfg)
        await self._in_plant(self.plant.warm_up)
        if not self.lockstep:
            await self._in_plant(self.plant.set_time, time.monotonic_ns())
        drop = not self.lockstep and self.cfg.realtime_drop_busy_captures
        self.loop = SimLoop(self.plant, wanted=self._wanted, drop_busy_captures=drop)
        self.clock.set(self.plant.t_ns)
        for cam, kinds in self._camera_streams().items():
            for kind in kinds:
                key = self.rt.keys.camera(cam, kind)  # type: ignore[arg-type]
                self._cam_out[(cam, kind)] = self.rt.publisher(f"{cam}_{kind}", key, CameraFrame, Stream.CAMERA)
        d = self.plant.decimation
        log.info(
            "sim ready",
            extra={
                "scene": self.cfg.scene,
                "seed": self.cfg.seed,
                "clock": self.cfg.clock,
                "profile": self.cfg.render_profile,
                "visual_faces": [d.faces_before, d.faces_after],
                "cameras": sorted(f"{c}/{k}" for c, k in self._cam_out),
            },
        )
        self.rt.state = "ready"

    def _wanted(self, cam: str, kind: str) -> bool:
        """Render, compute and send a stream only while somebody subscribes to it (real time). In lockstep every
        configured stream is produced: a publisher's matching status changes on zenoh's schedule, not the sim's,
        so skipping on it made a lockstep run depend on timing (a remote bridge's first request saw a missing
        frame in one run and not in another)."""
        out = self._cam_out.get((cam, kind))
        return out is not None and self._sends(out)

    def _sends(self, out: Outbox[Any]) -> bool:
        """Whether a camera publisher's frames go out: in lockstep always (see ``_wanted``), in real time only
        while it is matched. Rendering, sending and the Clock's naming of a frame all use this one rule."""
        return self.lockstep or out.matched

    def _camera_streams(self) -> dict[str, tuple[str, ...]]:
        assert self.plant is not None and self.loop is not None
        out: dict[str, tuple[str, ...]] = {}
        for cam in self.loop.schedules:
            out.update(self.plant.capture_kinds(cam))
        return out

    def close(self) -> None:
        for sub in (self._cmd_sub, self._reset_sub):
            try:
                sub.undeclare()
            except Exception as e:  # the session may already be closed
                log.debug("subscriber undeclare failed", extra={"error": str(e)})
        if self.plant is not None:
            plant = self.plant
            self._executor.submit(plant.close)
        self._executor.shutdown(wait=True)

    # ------------------------------------------------------------------------------------------ publishing
    def _put(self, out: Outbox[Any], msg: Message) -> None:
        out.put(msg)
        self._last[out.key] = (out, msg)

    def _publish(self, tick: TickOutput) -> None:
        if tick.state is not None:
            self._put(self._state_out, tick.state)
        self._publish_rest(tick)

    def _publish_rest(self, tick: TickOutput) -> None:
        """Everything of a tick but the RobotState (lockstep: sent after the Clock, which names it)."""
        if tick.objects is not None:
            self._put(self._objects_out, tick.objects)
        for kind, frame in tick.frames:
            out = self._cam_out[(frame.camera_id, kind)]
            if self._sends(out):  # real time: a stream nobody listens to (e.g. head depth) is neither encoded nor sent
                self._put(out, frame)
            else:
                self.rt.count(f"frames_unsubscribed_{frame.camera_id}_{kind}")
        if tick.status is not None:
            self._scene_out.put(tick.status)
            if tick.status_changed:
                log.info(
                    "scene predicate",
                    extra={
                        "scene": tick.status.scene,
                        "success": tick.status.success,
                        "t_ns": tick.t_ns,
                        "detail": tick.status.detail,
                    },
                )
        for cam, ms in tick.render_ms.items():
            self.rt.metrics[f"render_ms_{cam}"] = round(ms, 3)

    def _planned_seqs(self, tick: TickOutput) -> dict[str, int]:
        """The seqs ``_publish_rest`` is about to send (lockstep: the Clock names them before they go out)."""
        out: dict[str, int] = {}
        if tick.objects is not None:
            out[self._objects_out.key] = tick.objects.seq
        for kind, frame in tick.frames:
            o = self._cam_out[(frame.camera_id, kind)]
            if self._sends(o):
                out[o.key] = max(frame.seq, out.get(o.key, -1))
        return out

    def _seqs(self) -> dict[str, int]:
        """Last seq per key published before this tick: the sim's own streams, and what each participant
        reported in its ClockAck (e.g. the bridge's targets, which the WBC must see at the next tick)."""
        outs: list[Outbox[Any]] = [self._state_out, self._objects_out, *self._cam_out.values()]
        return self._ack_seqs | {o.key: o.last_seq for o in outs if o.last_seq >= 0}

    def _republish(self, clock: ClockMsg) -> None:
        for out, msg in list(self._last.values()):
            out.put(msg)
        assert self._clock_out is not None
        self._clock_out.put(clock)
        self.rt.count("clock_republished")

    # ------------------------------------------------------------------------------------------ commands
    def _receive_commands(self) -> list[RobotCommand]:
        """Every command that arrived since the last step, in arrival order (malformed ones counted)."""
        out = []
        while (sample := self._cmd_sub.try_recv()) is not None:
            try:
                msg = codec.decode(sample.payload.to_bytes(), RobotCommand)
            except DecodeError as e:
                self.commands.rejected += 1
                self.commands.last_error = str(e)
                if self.commands.rejected <= 5:
                    log.warning("malformed command", extra={"error": str(e)})
                continue
            self.commands.inject(msg)
            out.append(msg)
        self.commands.drain()
        return out

    def _newest_command(self, t_ns: int | None) -> RobotCommand | None:
        cmds = self._receive_commands()
        if not cmds:
            self.rt.count("ticks_without_command")
            return None
        if len(cmds) > 1:
            self.rt.count("commands_superseded", len(cmds) - 1)
        cmd = cmds[-1]
        if t_ns is not None and cmd.stamp_ns != t_ns:
            self.rt.count("lockstep_stamp_mismatch")
        return cmd

    def _newest_reset(self) -> SimReset | None:
        """The newest SimReset since the last step (older ones superseded, malformed ones counted)."""
        newest = None
        while (sample := self._reset_sub.try_recv()) is not None:
            try:
                msg = codec.decode(sample.payload.to_bytes(), SimReset)
            except DecodeError as e:
                self.resets.rejected += 1
                self.resets.last_error = str(e)
                continue
            self.resets.inject(msg)
            newest = msg
        self.resets.drain()
        return newest

    async def _apply_reset(self) -> None:
        assert self.loop is not None
        r = self._newest_reset()
        if r is None:
            return
        if r.episode <= self.loop.episode:
            self.rt.count("resets_rejected")
            log.warning("reset rejected", extra={"episode": r.episode, "current": self.loop.episode})
            return
        if self.lockstep:
            self.loop.new_episode(r.episode, r.seed)  # on the loop, like every lockstep step (_run_lockstep)
        else:
            await self._in_plant(self.loop.new_episode, r.episode, r.seed)
        self.clock.set(self.loop.t_ns)
        self.rt.count("resets")
        log.info("new episode", extra={"episode": r.episode, "seed": r.seed, "t_ns": self.loop.t_ns})

    def _on_ack(self, ack: ClockAck) -> None:
        if ack.service not in self.cfg.lockstep_participants or ack.step < self._step:
            return
        self._acks.setdefault(ack.step, set()).add(ack.service)
        for key, seq in ack.seqs.items():
            if seq > self._ack_seqs.get(key, -1):
                self._ack_seqs[key] = seq
        self._ack_event.set()

    async def _wait_acks(self, clock: ClockMsg, need: set[str], *, forget: bool = True) -> None:
        """Wait for ``need``'s acks of ``clock``; ``forget``: then drop the ack bookkeeping up to its step."""
        # Step 0 is the handshake (common.clock.LockstepTicker): participants may still be loading models.
        timeout_s = self.cfg.lockstep_startup_timeout_s if clock.step == 0 else self.cfg.lockstep_timeout_s
        deadline = time.monotonic() + timeout_s
        while not need <= self._acks.get(clock.step, set()):
            left = deadline - time.monotonic()
            if left <= 0:
                missing = sorted(need - self._acks.get(clock.step, set()))
                text = (
                    f"lockstep: no ClockAck for step {clock.step} (t_ns={clock.t_ns}) from {missing} within "
                    f"{timeout_s} s (participants: {sorted(need)})"
                )
                self.rt.error(text)
                raise TopicTimeout(text)
            self._ack_event.clear()
            try:
                await asyncio.wait_for(self._ack_event.wait(), min(left, self.cfg.lockstep_republish_s))
            except TimeoutError:
                self._republish(clock)
        if forget and self._acks:
            for s in [s for s in self._acks if s <= clock.step]:
                del self._acks[s]

    # ------------------------------------------------------------------------------------------ loops
    async def run(self) -> None:
        await self.start()
        if self.lockstep:
            await self._run_lockstep()
        else:
            await self._run_wall()

    def _after_step(self) -> None:
        assert self.plant is not None
        self.clock.set(self.plant.t_ns)
        self.rt.counters.update(self.plant.counters)
        self.rt.counters["commands_malformed"] = self.commands.rejected
        if self.loop is not None:
            for cam, n in self.loop.dropped.items():
                self.rt.counters[f"captures_dropped_{cam}"] = n
        self._rtf_window.append((self.plant.steps * self.plant.control_dt_ns, time.monotonic_ns()))

    async def _run_lockstep(self) -> None:
        """Control steps (a)-(g) of the module docstring."""
        assert self.loop is not None and self._clock_out is not None
        loop = self.loop
        gate = set(self.cfg.lockstep_participants) & set(self.cfg.lockstep_command_participants)
        rest = set(self.cfg.lockstep_participants) - gate
        ph = self._phase
        cpu = self._phase_cpu
        pc = time.perf_counter
        tc = time.thread_time
        while True:
            t0 = pc()
            c0 = tc()
            tick = loop.tick()
            t1 = pc()
            c1 = tc()
            self._step = tick.step
            if tick.state is not None:
                self._put(self._state_out, tick.state)
            seqs = self._seqs() | self._planned_seqs(tick)
            clock = ClockMsg(t_ns=tick.t_ns, step=tick.step, seqs=seqs, episode=loop.episode)
            self._clock_out.put(clock)
            self._publish_rest(tick)
            t2 = pc()
            c2 = tc()
            await self._wait_acks(clock, gate if tick.step > 0 else gate | rest, forget=False)
            t3 = pc()
            c3 = tc()
            cmd = self._newest_command(tick.t_ns)
            loop.advance(cmd)
            t4 = pc()
            c4 = tc()
            await self._wait_acks(clock, rest)
            await self._apply_reset()
            self._after_step()
            t5 = pc()
            c5 = tc()
            wall = (t0, t1, t2, t3, t4, t5)
            cpus = (c0, c1, c2, c3, c4, c5)
            for i, name in enumerate(("tick", "publish", "acks", "physics", "rest")):
                ph[name].add((wall[i + 1] - wall[i]) * 1e3)
                cpu[name] += cpus[i + 1] - cpus[i]
            ph["step"].add((t5 - t0) * 1e3)
            cpu["step"] += c5 - c0

    async def _run_wall(self) -> None:
        assert self.loop is not None and self.plant is not None
        max_lag = round(self.cfg.realtime_max_lag_s * 1e9)
        while True:
            now = time.monotonic_ns()
            t = self.plant.t_ns
            if now - t > max_lag:
                await self._in_plant(self.plant.set_time, now)
                self.rt.count("realtime_slips")
            elif t > now:
                await asyncio.sleep((t - now) / 1e9)
            tick = await self._in_plant(self.loop.tick)
            self._publish(tick)
            cmd = self._newest_command(None)
            await self._in_plant(self.loop.advance, cmd)
            await self._apply_reset()
            self._after_step()

    # ------------------------------------------------------------------------------------------ health
    def _metrics(self) -> dict[str, float]:
        w = list(self._rtf_window)
        out: dict[str, float] = {}
        if len(w) >= 2 and w[-1][1] > w[0][1]:
            out["rtf"] = round((w[-1][0] - w[0][0]) / (w[-1][1] - w[0][1]), 3)
        steps = max(self.loop.step, 1) if self.loop is not None else 1
        for name, c in self._phase_cpu.items():
            if c > 0:
                out[f"lockstep_{name}_cpu_ms_mean"] = round(c * 1e3 / steps, 3)
        for name, win in self._phase.items():
            if len(win):
                out[f"lockstep_{name}_ms_p50"] = round(win.pct(50), 3)
                out[f"lockstep_{name}_ms_mean"] = round(win.mean(), 3)
        if self.loop is not None:
            out.update({f"render_ms_p50_{c}": round(v, 3) for c, v in self.loop.render_p50_ms().items()})
            out["steps"] = float(self.loop.step)
            out["sim_time_s"] = round(self.loop.t_ns / 1e9, 3)
        return out


async def run(rt: Runtime, cfg: SimConfig) -> None:
    """Service entry point (``python -m services.sim``)."""
    svc = SimService(rt, cfg)
    try:
        await svc.run()
    finally:
        svc.close()
