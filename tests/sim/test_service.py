"""The sim service in lockstep over zenoh (in-process router), against a fake lockstep participant that acts
like the WBC: every tick it reads the state, publishes a command stamped with the tick, then acknowledges.

Checked: Clock steps and times, ``Clock.seqs`` against what the participant received before the tick, state
stamps, camera capture/receive times (latency), commands applied with the tick's stamp, health counters, a
participant that joins late, and the timeout error naming a silent participant.
"""

from __future__ import annotations

import asyncio
import math
import time
from dataclasses import dataclass, field

import numpy as np
import pytest
import zenoh

from common import codec
from common.config import ServiceConfig
from common.errors import TopicTimeout
from common.keys import Stream
from common.robot_model import COMMAND_JOINTS
from common.schemas import CameraFrame, Clock, RobotCommand, RobotState, SceneObjects
from common.service import Runtime, query_health, zenoh_config
from services.sim.config import CameraConfig, CamerasConfig, SimConfig
from services.sim.service import run as sim_run
from tests.harness import client_config, router, running, wait_for

pytestmark = pytest.mark.integration

STEP_NS = 10_000_000
T0_NS = 1_000_000_000
TICKS = 40
HEAD_LATENCY_MS = 20.0


def _sim_cfg(port: int, **kw: object) -> SimConfig:
    cams = CamerasConfig(
        head=CameraConfig(width=24, height=16, latency_ms=HEAD_LATENCY_MS, jitter_ms=0.0, streams=["rgb", "depth"]),
        wrist_left=CameraConfig(width=16, height=16, latency_ms=0.0, jitter_ms=0.0),
        wrist_right=CameraConfig(enabled=False),
    )
    base: dict[str, object] = {
        "clock": "lockstep",
        "zenoh": client_config(port),
        "cameras": cams,
        "lockstep_republish_s": 0.2,
        "lockstep_timeout_s": 20.0,
    }
    return SimConfig(**{**base, **kw})  # type: ignore[arg-type]


@dataclass
class Participant:
    """What the fake WBC saw."""

    ticks: list[int] = field(default_factory=list)
    states: list[RobotState] = field(default_factory=list)
    clocks: list[Clock] = field(default_factory=list)
    frames: list[CameraFrame] = field(default_factory=list)
    seq_at_tick: list[dict[str, int]] = field(default_factory=list)
    done: asyncio.Event = field(default_factory=asyncio.Event)


def fake_wbc(record: Participant, ticks: int, cameras: bool = True) -> object:
    """``cameras=False``: subscribes to no camera stream (as the WBC itself does)."""

    async def main(rt: Runtime, cfg: ServiceConfig) -> None:
        k = rt.keys
        state = rt.subscribe("state", k.robot_state, RobotState, Stream.STATE)
        rt.subscribe("clock_spy", k.clock, Clock, Stream.CLOCK, on_message=record.clocks.append)
        rt.subscribe("objects", k.sim_objects, SceneObjects, Stream.SIM_OBJECTS)  # privileged, in Clock.seqs too
        for kind in ("rgb", "depth") if cameras else ():
            rt.subscribe(
                f"head_{kind}", k.camera("head", kind), CameraFrame, Stream.CAMERA, on_message=record.frames.append
            )
        if cameras:
            rt.subscribe(
                "wrist_rgb", k.camera("wrist_left", "rgb"), CameraFrame, Stream.CAMERA, on_message=record.frames.append
            )
        out = rt.publisher("command", k.robot_command, RobotCommand, Stream.COMMAND)
        q0 = None
        async for tick in rt.clock.ticker(STEP_NS):
            if len(record.ticks) == ticks:
                record.done.set()
                await asyncio.Event().wait()  # keep the last tick un-acked: the sim waits here
            s = state.latest
            assert s is not None
            record.ticks.append(tick.t_ns)
            record.states.append(s)
            record.seq_at_tick.append({ib.key: ib.last_seq for ib in rt.inboxes.values()})
            q0 = s.q.copy() if q0 is None else q0
            out.put(
                RobotCommand(
                    seq=len(record.ticks),
                    stamp_ns=tick.t_ns,
                    joint_names=COMMAND_JOINTS,
                    q=q0,
                    dq=np.zeros(len(COMMAND_JOINTS)),
                    base_velocity=np.array([0.5, 0.0, 0.0]),
                    gripper_widths=np.array([0.05, 0.05]),
                )
            )

    return main


async def test_lockstep_protocol_with_a_participant(port: int) -> None:
    rec = Participant()
    with router(port):
        async with running("sim", _sim_cfg(port), sim_run, clock_master=True) as sim_rt:
            wcfg = ServiceConfig(clock="lockstep", zenoh=client_config(port), lockstep_timeout_s=20.0)
            async with running("wbc", wcfg, fake_wbc(rec, TICKS)):  # type: ignore[arg-type]
                await asyncio.wait_for(rec.done.wait(), 60)
            h = await asyncio.to_thread(query_health, sim_rt.session, sim_rt.keys, "sim", 2.0)
            counters = dict(sim_rt.counters)
    # Ticks: every control step after the handshake (step 0), in order, on the sim's time base.
    assert rec.ticks == [T0_NS + (i + 1) * STEP_NS for i in range(TICKS)]
    steps = sorted({c.step for c in rec.clocks})
    assert steps[: TICKS + 1] == list(range(TICKS + 1))
    for c in rec.clocks:
        assert c.t_ns == T0_NS + c.step * STEP_NS
    # State: stamped with the tick; the participant had it (and every seq in Clock.seqs) before the tick.
    keys = sim_rt.keys
    for i, s in enumerate(rec.states):
        assert s.capture_ns == rec.ticks[i] and s.seq == i + 1
        clock = next(c for c in rec.clocks if c.step == i + 1)
        for key, seq in clock.seqs.items():
            if key == keys.robot_command:
                # the participant's own command, reported in its ClockAck and passed on for others to wait on
                assert 0 <= seq <= i, (i, seq)
                continue
            assert rec.seq_at_tick[i].get(key, -1) >= seq, (i, key)
        assert clock.seqs[keys.robot_state] == i + 1
    # Cameras: captured every 50 ms, delivered HEAD_LATENCY_MS later (jitter 0), wrist at once.
    head = [f for f in rec.frames if f.camera_id == "head" and f.encoding == "rgb8"]
    assert len(head) >= 6
    for f in head:
        assert (f.capture_ns - T0_NS) % 50_000_000 == 0
        assert f.receive_ns - f.capture_ns == round(HEAD_LATENCY_MS * 1e6)
    wrist = [f for f in rec.frames if f.camera_id == "wrist_left"]
    assert wrist and all(f.receive_ns == f.capture_ns for f in wrist)
    assert any(f.encoding == "depth32f" for f in rec.frames)
    # Commands: applied every tick with the tick's stamp; the base accelerates under its limit.
    assert counters["commands_applied"] >= TICKS - 1, counters
    assert counters["ticks_without_command"] == 1, counters  # the handshake step: nobody acts in it
    for c in ("lockstep_stamp_mismatch", "commands_superseded", "commands_malformed"):
        assert counters.get(c, 0) == 0, counters
    vx = [s.base_velocity[0] for s in rec.states]
    assert vx[-1] > 0.2 and max(np.diff(vx)) <= 1.0 * 0.01 * 1.05
    assert h is not None and h.state == "ready" and h.metrics["sim_time_s"] > 1.0


async def test_lockstep_service_runs_are_bit_identical(port: int) -> None:
    """Two lockstep runs over zenoh with the same seed and participant give the same state stream, bit for bit
    (however the threads and the network were scheduled)."""
    runs = []
    for _ in range(2):
        rec = Participant()
        with router(port):
            async with running("sim", _sim_cfg(port, scene="laundry", seed=4), sim_run, clock_master=True):
                wcfg = ServiceConfig(clock="lockstep", zenoh=client_config(port), lockstep_timeout_s=20.0)
                async with running("wbc", wcfg, fake_wbc(rec, 25)):  # type: ignore[arg-type]
                    await asyncio.wait_for(rec.done.wait(), 60)
        runs.append(rec.states)
    a, b = runs
    assert len(a) == len(b) == 25
    for x, y in zip(a, b, strict=True):
        assert x.capture_ns == y.capture_ns
        for f in ("q", "dq", "base_pose", "base_velocity", "ee_left", "ee_right", "gripper_widths"):
            np.testing.assert_array_equal(getattr(x, f), getattr(y, f))
    assert a[-1].base_pose[0] != a[0].base_pose[0]  # it moved


async def test_lockstep_sends_and_names_frames_nobody_subscribes_to(port: int) -> None:
    """In lockstep every configured stream is rendered, sent and named in the Clock whether or not zenoh reports
    a subscriber yet: matching is reported on zenoh's (wall-clock) schedule, so skipping on it made the frames a
    late subscriber sees, and the Clock's seqs, depend on load. A failed run of the replay-under-load test had this
    shape (issue 10)."""
    rec = Participant()
    with router(port):
        async with running("sim", _sim_cfg(port), sim_run, clock_master=True) as sim_rt:
            wcfg = ServiceConfig(clock="lockstep", zenoh=client_config(port), lockstep_timeout_s=20.0)
            async with running("wbc", wcfg, fake_wbc(rec, 12, cameras=False)):  # type: ignore[arg-type]
                await asyncio.wait_for(rec.done.wait(), 60)
            counters = dict(sim_rt.counters)
    keys = sim_rt.keys
    cams = [keys.camera("head", "rgb"), keys.camera("head", "depth"), keys.camera("wrist_left", "rgb")]
    named = {key: sorted({c.seqs[key] for c in rec.clocks if key in c.seqs}) for key in cams}
    for key in cams:
        assert len(named[key]) >= 2, (key, named)  # captured every 50 ms: seqs 0, 1 (and on) in 120 ms of sim time
        assert named[key] == list(range(len(named[key]))), (key, named[key])
    assert not any(k.startswith("frames_unsubscribed") for k in counters), counters


async def test_late_participant_catches_up_from_the_republished_tick(port: int) -> None:
    """The sim publishes step 0 before anyone listens; re-publishing state + Clock lets a late WBC join."""
    rec = Participant()
    with router(port):
        async with running("sim", _sim_cfg(port), sim_run, clock_master=True) as sim_rt:
            await wait_for(lambda: sim_rt.counters.get("clock_republished", 0) >= 1, timeout=30)
            wcfg = ServiceConfig(clock="lockstep", zenoh=client_config(port), lockstep_timeout_s=20.0)
            async with running("wbc", wcfg, fake_wbc(rec, 5)):  # type: ignore[arg-type]
                await asyncio.wait_for(rec.done.wait(), 60)
    assert rec.ticks == [T0_NS + (i + 1) * STEP_NS for i in range(5)]
    assert [s.seq for s in rec.states] == list(range(1, 6))


async def test_silent_participant_fails_with_its_name(port: int) -> None:
    """The sim gives up after lockstep_timeout_s and says who did not answer. (Run without tests.harness.running:
    it skips closing the session when the service task fails, and the leaked session hangs pytest at exit.)"""
    cfg = _sim_cfg(port, lockstep_participants=["ghost"], lockstep_startup_timeout_s=0.5)
    with router(port):
        session = await asyncio.to_thread(zenoh.open, zenoh_config(cfg.zenoh))
        rt = Runtime("sim", cfg, session, asyncio.get_running_loop(), clock_master=True)
        try:
            with pytest.raises(TopicTimeout, match=r"no ClockAck for step 0 .* from \['ghost'\]"):
                await asyncio.wait_for(sim_run(rt, cfg), 60)
            assert rt.errors and "ghost" in rt.errors[0]
            assert rt.counters["clock_republished"] >= 1
        finally:
            rt.close()
            session.close()


async def test_wall_clock_mode_stamps_on_the_host_clock_and_applies_commands(port: int) -> None:
    """Real-time mode: state on a 100 Hz grid stamped with time.monotonic_ns() (the robot clock on the host),
    never ahead of it, every departure from the grid a counted skip-ahead, and a command stream moves the base.

    The checks are the properties, not this host's speed: the clock offset is the *smallest* receive lag (the
    NTP-style minimum filter: a delivery delay only adds, so the best sample bounds the offset, whatever the load;
    the median was the delivery latency, 21 ms on a loaded 2-core machine), and skip-aheads (the sim falling more
    than ``realtime_max_lag_s`` behind: expected under load) are allowed when counted. Real-time speed is
    ``make bench-sim``'s."""
    states: list[tuple[int, RobotState]] = []
    cfg = _sim_cfg(port, clock="wall")
    with router(port):
        async with running("sim", cfg, sim_run, clock_master=True) as sim_rt:
            k = sim_rt.keys
            sub_session = await asyncio.to_thread(zenoh.open, zenoh_config(client_config(port)))
            try:
                sub = sub_session.declare_subscriber(
                    k.robot_state,
                    lambda s: states.append((time.monotonic_ns(), codec.decode(s.payload.to_bytes(), RobotState))),
                )
                pub = sub_session.declare_publisher(k.robot_command)
                await wait_for(lambda: len(states) >= 5, timeout=30)
                q0 = states[-1][1].q
                for i in range(60):
                    cmd = RobotCommand(
                        seq=i,
                        stamp_ns=time.monotonic_ns(),
                        joint_names=COMMAND_JOINTS,
                        q=q0,
                        dq=np.zeros(len(COMMAND_JOINTS)),
                        base_velocity=np.array([0.0, 0.4, 0.0]),
                        gripper_widths=np.array([0.1, 0.1]),
                    )
                    pub.put(codec.encode(cmd))
                    n = len(states)
                    await wait_for(lambda n=n: len(states) > n, timeout=10)
                sub.undeclare()
                pub.undeclare()
            finally:
                sub_session.close()
            rtf = sim_rt.metrics.get("rtf")
            slips = sim_rt.counters.get("realtime_slips", 0)
    stamps = np.array([s.capture_ns for _, s in states])
    steps = np.diff(stamps)
    assert (steps >= STEP_NS).all()  # strictly forward, at least a control step apart
    # On the control-step grid (a state the subscriber missed leaves a multiple of the step); a skip-ahead
    # re-anchors to the host clock, off the grid: only as many as the sim counted.
    off_grid = int(np.count_nonzero(steps % STEP_NS))
    assert off_grid <= slips, (off_grid, slips)
    lag = np.array([rx - s.capture_ns for rx, s in states])
    assert lag.min() > -2 * STEP_NS  # never ahead of the host clock (beyond the step being published)
    assert lag.min() < 20_000_000, lag.min()  # on the host clock: the best-delivered state within 20 ms
    assert states[-1][1].base_velocity[1] > 0.1 and states[-1][1].base_pose[1] > 0.01
    assert rtf is None or (math.isfinite(rtf) and rtf > 0.0)
