"""The replayer: publishes a recording back onto zenoh, timed or in lockstep, standing in for services.

    python -m services.recorder.replay --config deploy/lockstep.yaml run.mcap --lockstep --as-policy
    python -m services.recorder.replay --config deploy/sim.yaml run.mcap --speed 2 --keys sensors/** state/robot

Timed (default unless the config's clock is ``lockstep``): each selected message goes out at its recorded log
time (receive time) relative to the first one, divided by ``--speed``; ``restamp`` shifts the times inside the
messages to the live clock. Lockstep (``--lockstep``): the replayer is the clock master with the sim's protocol:
at each step ``t`` it publishes every selected message whose available time (``stamps``) is <= ``t``, then
``Clock(t, step, seqs)``, and waits for a ClockAck from every participant, re-publishing the step's inputs and
clock every ``lockstep_republish_s`` while it waits; a live exec_bridge and WBC then run deterministically on the
recorded inputs. What a live participant publishes for another during a step (``lockstep_forward_keys``: the
bridge's targets) is read in arrival order and its last seq named in the next Clock, so the consumer waits for it.
``--as-policy`` stands in for the policy server (``services.recorder.standin``). Keys are zenoh key expressions
relative to ``hommi/@v1/<robot>/``. The last stdout line is a JSON summary.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import logging
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import uvloop
import zenoh

from common import codec
from common.config import load_config
from common.errors import ConfigError, DecodeError, HommiError, TopicTimeout
from common.keys import Keys, Stream
from common.logging import setup_logging
from common.schemas import SCHEMAS, ClockAck, Message
from common.schemas import Clock as ClockMsg
from common.service import Outbox, Runtime, serve
from recording import stamps
from recording.plan import PlayItem, ReplayPlan, play_items, scan
from recording.reader import RecordingReader
from recording.restamp import restamp
from recording.timeline import Reorderer, StepTimeline
from services.recorder.config import ReplayConfig
from services.recorder.keysel import KeySelector, resolve_key
from services.recorder.standin import ChunkBook, PolicyStandIn

NAME = "replay"
log = logging.getLogger("hommi.replay")
SIM_KEYS = ["sensors/**", "state/**", "sim/**"]
_STREAM = {
    "CameraFrame": Stream.CAMERA,
    "RobotState": Stream.STATE,
    "RobotCommand": Stream.COMMAND,
    "WbcTarget": Stream.TARGET,
    "ObservationWindow": Stream.POLICY_OBS,
    "ActionChunk": Stream.POLICY_ACTIONS,
    "Clock": Stream.CLOCK,
    "ClockAck": Stream.CLOCK_ACK,
}


def selector(cfg: ReplayConfig, keys: Keys) -> KeySelector:
    """The topics a replay publishes (see ``ReplayConfig.keys``); the clock is never replayed in lockstep and
    policy traffic never with ``as_policy`` (the replayer makes its own)."""
    include = list(cfg.keys) or (SIM_KEYS if cfg.lockstep else ["**"])
    exclude = list(cfg.exclude_keys)
    if cfg.lockstep or not cfg.keys:
        exclude += ["clock", "clock/**"]
    if cfg.as_policy:
        exclude += ["policy/**"]
    return KeySelector(keys, include, exclude)


def timeline(cfg: ReplayConfig, plan: ReplayPlan) -> StepTimeline:
    src = cfg.step_source
    if src == "auto":
        src = "clock" if plan.ticks else "grid"
    if src == "clock":
        if not plan.ticks:
            raise ConfigError("step_source 'clock': the recording holds no Clock ticks (not a lockstep run)")
        return StepTimeline.from_ticks(plan.ticks, "clock")
    if src == "state":
        if not plan.state_times:
            raise ConfigError("step_source 'state': the recording holds no RobotState")
        return StepTimeline.from_times(plan.state_times, "state")
    if plan.first_available_ns is None or plan.last_available_ns is None:
        raise ConfigError("step_source 'grid': no selected message to replay")
    return StepTimeline.grid(plan.first_available_ns, plan.last_available_ns, round(cfg.control_dt_s * 1e9))


class Replayer:
    def __init__(self, rt: Runtime, cfg: ReplayConfig, path: Path, plan: ReplayPlan) -> None:
        self.rt = rt
        self.cfg = cfg
        self.path = path
        self.plan = plan
        self.keys = rt.keys
        self.select = selector(cfg, self.keys)
        self.outs: dict[str, Outbox[Any]] = {}
        self.published: dict[str, int] = defaultdict(int)
        self.duplicates = 0
        self.after_end = 0
        self.steps_done = 0
        self.republished = 0
        self.late = 0
        self.standin: PolicyStandIn | None = None
        self._last_seq: dict[str, tuple[int, int]] = {}
        self._last_msg: dict[str, bytes] = {}
        self.seqs: dict[str, int] = {}
        self.forward_seqs: dict[str, int] = {}  # last seq of each forward key seen from the live participants
        self.forwarded = 0
        self._acks: dict[int, set[str]] = {}
        self._ack_event = asyncio.Event()
        self._step = -1
        self.offset_ns = 0
        self.started = time.monotonic()
        self.state = "starting"
        self._timeline_source = ""
        rt.add_health_metrics(self._metrics)

    # ------------------------------------------------------------------------------------------ publishing
    def _out(self, topic: str, schema: str) -> Outbox[Any]:
        out = self.outs.get(topic)
        if out is None:
            cls: type[Message] = SCHEMAS.get(schema, Message)
            out = self.rt.publisher(topic, topic, cls, _STREAM.get(schema, Stream.STATUS))
            self.outs[topic] = out
        return out

    def publish(self, item: PlayItem) -> None:
        m = item.msg
        if item.seq is not None:
            last = self._last_seq.get(m.topic)
            if last == (item.seq, item.available_ns):
                self.duplicates += 1  # the sim re-published it while waiting; participants got it once
                return
            self._last_seq[m.topic] = (item.seq, item.available_ns)
        data = m.data
        if self.offset_ns and m.schema in SCHEMAS:
            data = codec.encode(restamp(codec.decode_any(data), self.offset_ns))
        self._out(m.topic, m.schema).put_bytes(data)
        self.published[m.topic] += 1
        if item.seq is not None:
            self.seqs[m.topic] = item.seq
            self._last_msg[m.topic] = data

    # ------------------------------------------------------------------------------------------ lockstep
    def _on_ack(self, ack: ClockAck) -> None:
        if ack.service not in self.cfg.lockstep_participants or ack.step < self._step:
            return
        self._acks.setdefault(ack.step, set()).add(ack.service)
        self._ack_event.set()

    async def _wait_acks(self, clock: ClockMsg, timeout_s: float) -> None:
        need = set(self.cfg.lockstep_participants)
        deadline = time.monotonic() + timeout_s
        while not need <= self._acks.get(clock.step, set()):
            left = deadline - time.monotonic()
            if left <= 0:
                missing = sorted(need - self._acks.get(clock.step, set()))
                raise TopicTimeout(
                    f"lockstep replay: no ClockAck for step {clock.step} (t_ns={clock.t_ns}) from {missing} within "
                    f"{timeout_s} s (participants: {sorted(need)})"
                )
            self._ack_event.clear()
            try:
                await asyncio.wait_for(self._ack_event.wait(), min(left, self.cfg.lockstep_republish_s))
            except TimeoutError:
                for topic, data in self._last_msg.items():
                    self.outs[topic].put_bytes(data)
                self._clock_out.put(clock)
                self.republished += 1
        for s in [s for s in self._acks if s <= clock.step]:
            del self._acks[s]

    async def run_lockstep(self) -> None:
        steps = timeline(self.cfg, self.plan)
        self._timeline_source = steps.source
        self._clock_out = self.rt.publisher("clock", self.keys.clock, ClockMsg, Stream.CLOCK)
        self.rt.subscribe("clock_ack", self.keys.clock_ack_any, ClockAck, Stream.CLOCK_ACK, on_message=self._on_ack)
        reader = RecordingReader(self.path)
        order = Reorderer(play_items(reader, self.select), lambda i: i.available_ns, round(self.cfg.lookahead_s * 1e9))
        forward = self._declare_forward()
        try:
            await self._wait_for_services()
            self.state = "ready"
            self.rt.state = "ready"
            first = True
            for st in steps.steps:
                self._step = st.step
                for item in order.pop_until(st.t_ns):
                    self.publish(item)
                clock = ClockMsg(t_ns=st.t_ns, step=st.step, seqs={**self.seqs, **self.forward_seqs})
                self._clock_out.put(clock)
                await self._wait_acks(clock, self.cfg.startup_timeout_s if first else self.cfg.lockstep_timeout_s)
                self._drain_forward(forward, use=not first)
                first = False
                self.steps_done += 1
        finally:
            for sub in forward:
                with contextlib.suppress(Exception):
                    sub.undeclare()
        while not order.exhausted or order.pending:  # count what lies beyond the last step
            self.after_end += len(order.pop_until(1 << 62))
        self.late = order.late

    def _declare_forward(self) -> list[Any]:
        """FIFO channels (filled in arrival order by zenoh's receive thread, unlike callbacks) on the forward keys
        that this replay does not publish itself."""
        keys = [resolve_key(self.keys, k) for k in self.cfg.lockstep_forward_keys]
        return [
            self.rt.session.declare_subscriber(k, zenoh.handlers.FifoChannel(1024)) for k in keys if not self.select(k)
        ]

    def _drain_forward(self, subs: list[Any], use: bool) -> None:
        """After a step's acks: what the participants published during it is in the channels (it was sent before
        their acks, on the same link); its last seq goes into the next Clock. Not for the first step: a consumer
        may have subscribed after it was sent (every participant subscribes before its first ack, so whatever is
        sent after the first step's acks reaches it)."""
        for sub in subs:
            while (sample := sub.try_recv()) is not None:
                if not use:
                    continue
                try:
                    schema, _, body = codec.unpack_envelope(sample.payload.to_bytes())
                except DecodeError:
                    continue
                seq = stamps.seq_of(schema, body)
                if seq is not None:
                    self.forward_seqs[str(sample.key_expr)] = seq
                    self.forwarded += 1

    # ------------------------------------------------------------------------------------------ timed
    async def run_timed(self) -> None:
        reader = RecordingReader(self.path)
        order = Reorderer(play_items(reader, self.select), lambda i: i.msg.log_time, round(self.cfg.lookahead_s * 1e9))
        await self._wait_for_services()
        self.state = "ready"
        self.rt.state = "ready"
        t0 = time.monotonic_ns()
        first_log: int | None = None
        speed = self.cfg.speed
        if self.cfg.restamp and self.plan.first_available_ns is not None:
            self.offset_ns = t0 - self.plan.first_available_ns
            if self.standin is not None:
                self.standin.offset_ns = self.offset_ns
        while (item := order.pop_next()) is not None:
            first_log = item.msg.log_time if first_log is None else first_log
            due = t0 + round((item.msg.log_time - first_log) / speed)
            wait = (due - time.monotonic_ns()) / 1e9
            if wait > 0:
                await asyncio.sleep(wait)
            self.publish(item)
            self.steps_done += 1
        self.late = order.late

    async def _wait_for_services(self) -> None:
        names = self.cfg.wait_for
        if names is None:
            names = list(self.cfg.lockstep_participants) if self.cfg.lockstep else []
        if not names:
            return
        deadline = time.monotonic() + self.cfg.startup_timeout_s
        missing = list(names)
        while missing:
            live = await asyncio.to_thread(self._live_tokens)
            missing = [n for n in names if n not in live]
            if not missing:
                return
            if time.monotonic() > deadline:
                raise TopicTimeout(f"replay: services {missing} not live within {self.cfg.startup_timeout_s} s")
            await asyncio.sleep(0.1)

    def _live_tokens(self) -> set[str]:
        out = set()
        for reply in self.rt.session.liveliness().get(self.keys.live_any, timeout=1.0):
            if reply.ok is not None:
                out.add(str(reply.ok.key_expr).rsplit("/", 1)[-1])
        return out

    # ------------------------------------------------------------------------------------------ run
    async def run(self) -> None:
        if self.cfg.as_policy:
            meta = self.plan.policy_meta
            assert meta is not None  # checked before the session opened
            self.standin = PolicyStandIn(self.rt, meta, ChunkBook(self.plan.chunks), self.cfg.policy_service)
            self.standin.start()
        try:
            if self.cfg.lockstep:
                await self.run_lockstep()
            else:
                await self.run_timed()
            self.state = "done"
        except asyncio.CancelledError:
            self.state = "stopped"  # SIGINT/SIGTERM before the end of the recording
            raise
        except Exception:
            self.state = "failed"
            raise
        finally:
            if self.standin is not None:
                self.standin.close()

    def _metrics(self) -> dict[str, float]:
        out = {
            "steps": float(self.steps_done),
            "published": float(sum(self.published.values())),
            "republished": float(self.republished),
            "duplicates_skipped": float(self.duplicates),
        }
        if self.standin is not None:
            out |= {"policy_answered": float(self.standin.answered), "policy_missing": float(self.standin.missing)}
        return out

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "file": str(self.path),
            "mode": "lockstep" if self.cfg.lockstep else "timed",
            "state": self.state,
            "wall_s": round(time.monotonic() - self.started, 3),
            "published": dict(sorted(self.published.items())),
            "duplicates_skipped": self.duplicates,
            "late": self.late,
            "truncated_file": self.plan.truncated,
        }
        if self.cfg.lockstep:
            out |= {
                "steps": self.steps_done,
                "step_source": self._timeline_source,
                "republished": self.republished,
                "after_end": self.after_end,
                "forwarded": self.forwarded,
            }
        else:
            out |= {"speed": self.cfg.speed, "messages": self.steps_done, "restamp_offset_ns": self.offset_ns}
        if self.standin is not None:
            out["policy"] = self.standin.summary()
        return out


def prepare(cfg: ReplayConfig, path: Path) -> ReplayPlan:
    """Read the recording once and check it can serve this replay (errors name what is missing)."""
    reader = RecordingReader(path)
    keys = Keys(cfg.robot_id)
    plan = scan(reader, keys, selector(cfg, keys), want_chunks=cfg.as_policy)
    if cfg.as_policy:
        if plan.policy_meta is None:
            raise ConfigError(f"as_policy: {str(path)!r} holds no policy metadata (record while a policy server is up)")
        if not plan.chunks:
            raise ConfigError(f"as_policy: {str(path)!r} holds no ActionChunk on {keys.prefix}/policy/actions/*")
    if cfg.lockstep:
        timeline(cfg, plan)  # raises if the steps cannot be made
    if not plan.topics and not cfg.as_policy:
        raise ConfigError(
            f"nothing to replay: no recorded topic matches keys={cfg.keys or 'default'} "
            f"exclude={cfg.exclude_keys} (robot_id {cfg.robot_id!r})"
        )
    return plan


def _parse(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m services.recorder.replay", description=__doc__.split("\n\n")[0])
    ap.add_argument("file", help="the MCAP recording")
    ap.add_argument("--config", help="YAML deployment or replay config (its 'common' + 'replay' sections)")
    ap.add_argument("--speed", type=float, help="timed replay speed factor (0.5, 1, 2, ...)")
    ap.add_argument("--keys", nargs="+", help="key expressions to publish (relative to hommi/@v1/<robot>/)")
    ap.add_argument("--exclude", nargs="+", help="key expressions never published")
    ap.add_argument("--lockstep", action="store_true", default=None, help="be the lockstep clock master")
    ap.add_argument("--timed", dest="lockstep", action="store_false", help="timed replay even with clock: lockstep")
    ap.add_argument("--as-policy", action="store_true", help="stand in for the policy server with recorded chunks")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config field")
    ap.add_argument("--print-config", action="store_true", help="print the resolved config as JSON and exit")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> None:
    args = _parse(argv)
    sets = list(args.set)
    for value, field in (
        (args.speed, "speed"),
        (args.keys, "keys"),
        (args.exclude, "exclude_keys"),
        (args.lockstep, "lockstep"),
        (args.as_policy or None, "as_policy"),
    ):
        if value is not None:
            sets.append(f"{field}={json.dumps(value)}")
    try:
        cfg = load_config(ReplayConfig, NAME, args.config, sets)
        if args.print_config:
            print(cfg.model_dump_json(indent=2))
            return
        path = Path(args.file)
        plan = prepare(cfg, path)
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    setup_logging(NAME, cfg.log_level)
    holder: list[Replayer] = []

    async def _run(rt: Runtime, c: ReplayConfig) -> None:
        r = Replayer(rt, c, path, plan)
        holder.append(r)
        await r.run()

    rc = uvloop.run(serve(NAME, cfg, _run, clock_master=True))
    if holder:
        summary = holder[0].summary()
        rc = rc or (0 if summary["state"] in ("done", "stopped") else 1)
        print(json.dumps(summary), flush=True)
    sys.stdout.flush()
    sys.exit(rc)


if __name__ == "__main__":
    main()
