"""The streams of a recorded lockstep run that the replay tests compare, and the independent stale check."""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import codec
from common.keys import Keys
from common.schemas import ActionChunk, Clock, ObservationWindow, RobotCommand, WbcTarget
from recording.reader import RecordingReader


@dataclass
class Streams:
    """Decoded outputs of one run, with the raw payloads (for bit-for-bit comparisons) and log times."""

    targets: dict[tuple[int, int], tuple[WbcTarget, bytes]] = field(default_factory=dict)  # (start_ns, seq)
    commands: dict[int, tuple[RobotCommand, bytes]] = field(default_factory=dict)  # stamp_ns
    obs: dict[int, tuple[ObservationWindow, bytes, int]] = field(default_factory=dict)  # request_id -> (.., log)
    chunks: dict[int, tuple[ActionChunk, bytes]] = field(default_factory=dict)  # request_id
    clock_log: list[int] = field(default_factory=list)  # log time of each first-seen Clock step
    clock_t: list[int] = field(default_factory=list)

    def robot_time_at(self, log_ns: int) -> int:
        """The lockstep time in force when something was logged: the last Clock logged before it."""
        i = bisect.bisect_right(self.clock_log, log_ns) - 1
        if i < 0:
            raise ValueError(f"log time {log_ns} precedes the first Clock")
        return self.clock_t[i]


def load(path: Path, robot_id: str = "rby1", client: str = "bridge") -> Streams:
    k = Keys(robot_id)
    s = Streams()
    steps: set[int] = set()
    for m in RecordingReader(path).messages():
        if m.topic == k.wbc_target:
            t = codec.decode(m.data, WbcTarget)
            s.targets.setdefault((t.start_ns, t.seq), (t, m.data))
        elif m.topic == k.robot_command:
            c = codec.decode(m.data, RobotCommand)
            s.commands.setdefault(c.stamp_ns, (c, m.data))
        elif m.topic == k.policy_obs(client):
            o = codec.decode(m.data, ObservationWindow)
            s.obs.setdefault(o.request_id, (o, m.data, m.log_time))
        elif m.topic == k.policy_actions(client):
            a = codec.decode(m.data, ActionChunk)
            s.chunks.setdefault(a.request_id, (a, m.data))
        elif m.topic == k.clock:
            tick = codec.decode(m.data, Clock)
            if tick.step not in steps:
                steps.add(tick.step)
                s.clock_log.append(m.log_time)
                s.clock_t.append(tick.t_ns)
    return s


def stale_executions(s: Streams, exec_latency_ns: int, reply_latency_ns: int, request_period_ns: int) -> list[str]:
    """Targets that executed an action the plan could not have held fresh, from the recorded streams alone.

    A request goes out on a request tick (a multiple of ``request_period_ns``): the last one at or before the
    lockstep time in force when the request was logged (a big request can be logged a few steps late: priorities
    let the next Clock overtake it). Its reply counts as arrived ``reply_latency_ns`` later (the bridge's lockstep
    rule). Every non-hold target at ``start`` samples the plan
    at ``tau = start + duration``: the latest reply arrived by ``start`` must cover ``tau`` (``anchor + dt <= tau
    <= anchor + H dt``) and ``tau`` must be at least ``exec_latency_ns`` after that reply's arrival.
    """
    arrivals: list[tuple[int, ActionChunk]] = []
    for rid, (_obs, _, log) in sorted(s.obs.items()):
        reply = s.chunks.get(rid)
        if reply is not None and reply[0].status == "ok":
            sent = s.robot_time_at(log) // request_period_ns * request_period_ns
            arrivals.append((sent + reply_latency_ns, reply[0]))
    arrivals.sort(key=lambda a: a[0])
    times = [a[0] for a in arrivals]
    bad = []
    for (start, seq), (t, _) in sorted(s.targets.items()):
        if t.hold:
            continue
        tau = start + t.duration_ns
        i = bisect.bisect_right(times, start) - 1
        if i < 0:
            bad.append(f"target seq {seq} at {start} executed before any reply arrived")
            continue
        arrived, c = arrivals[i]
        first, last = c.anchor_ns + c.dt_ns, c.anchor_ns + c.actions.shape[0] * c.dt_ns
        if not first <= tau <= last:
            bad.append(f"target seq {seq}: tau {tau} outside the plan [{first}, {last}] of request {c.request_id}")
        if tau < arrived + exec_latency_ns:
            bad.append(f"target seq {seq}: tau {tau} < arrival {arrived} + exec latency")
    return bad


def max_abs_diff_targets(a: Streams, b: Streams) -> tuple[int, float]:
    """(common targets, max |difference| over poses, gaze and widths); hold flags must agree."""
    common = sorted(set(a.targets) & set(b.targets))
    worst = 0.0
    for key in common:
        x, y = a.targets[key][0], b.targets[key][0]
        assert (x.hold, x.hold_reason, x.duration_ns) == (y.hold, y.hold_reason, y.duration_ns), key
        for f in ("ee_left", "ee_right", "look_at", "gripper_widths"):
            worst = max(worst, float(np.max(np.abs(getattr(x, f) - getattr(y, f)))))
    return len(common), worst


def max_abs_diff_commands(a: Streams, b: Streams) -> tuple[int, float]:
    common = sorted(set(a.commands) & set(b.commands))
    worst = 0.0
    for t in common:
        x, y = a.commands[t][0], b.commands[t][0]
        assert x.mode == y.mode and x.joint_names == y.joint_names, t
        for f in ("q", "dq", "base_velocity", "gripper_widths"):
            worst = max(worst, float(np.max(np.abs(getattr(x, f) - getattr(y, f)))))
    return len(common), worst


#: how close to the recording's last Clock a request may be and still miss its chunk in the recording: the golden
#: run is stopped at an arbitrary moment, so a request sent in its last ~reply latency has no recorded answer
END_WINDOW_NS = 300_000_000


def unanswerable_at_the_end(missing_anchors: list[int], g: Streams) -> bool:
    """Every request the stand-in could not answer lies at the very end of the recording (at most one)."""
    last = max(g.clock_t)
    return len(missing_anchors) <= 1 and all(a >= last - END_WINDOW_NS for a in missing_anchors)


def replayable_targets(g: Streams) -> int:
    """Golden targets a lockstep replay can publish: a target is on the bus during the tick it is stamped with, so
    the replay publishes it at the next recorded Clock; one stamped at the last recorded Clock has none."""
    last = max(g.clock_t)
    return sum(1 for start_ns, _ in g.targets if start_ns < last)
