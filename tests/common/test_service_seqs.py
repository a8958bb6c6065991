"""``Inbox``/``Outbox`` seqs: a schema's ``seq`` field is the stream's seq (lockstep catch-up, ClockAck seqs);
a schema without one (Clock, ClockAck) has none, decided once per schema instead of a missed getattr per
message."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from common.keys import LOCKSTEP_QOS, Stream
from common.robot_model import COMMAND_JOINTS
from common.schemas import Clock, ClockAck, RobotCommand
from common.service import Inbox, Outbox


class _Pub:
    def __init__(self) -> None:
        self.sent: list[bytes] = []

    def put(self, payload: bytes) -> None:
        self.sent.append(payload)


def _rt() -> Any:
    session = SimpleNamespace(declare_publisher=lambda *a, **kw: _Pub())
    return SimpleNamespace(session=session, clock=SimpleNamespace(now_ns=lambda: 0), _notify_seq=lambda: None)


def _command(seq: int) -> RobotCommand:
    n = len(COMMAND_JOINTS)
    return RobotCommand(
        seq=seq,
        stamp_ns=1,
        joint_names=COMMAND_JOINTS,
        q=np.zeros(n),
        dq=np.zeros(n),
        base_velocity=np.zeros(3),
        gripper_widths=np.zeros(2),
    )


def test_inbox_seq_is_the_schemas_seq_field_or_none() -> None:
    rt = _rt()
    commands = Inbox(rt, "command", "k/command", RobotCommand, LOCKSTEP_QOS[Stream.COMMAND])
    clock = Inbox(rt, "clock", "k/clock", Clock, LOCKSTEP_QOS[Stream.CLOCK])
    commands.inject(_command(7))
    commands.inject(_command(3))  # an older seq never lowers it
    clock.inject(Clock(t_ns=10, step=4, seqs={"k/command": 7}))
    assert (commands.last_seq, clock.last_seq) == (7, -1)
    explicit = Inbox(rt, "c2", "k/clock2", Clock, LOCKSTEP_QOS[Stream.CLOCK], seq_of=lambda m: m.step)
    explicit.inject(Clock(t_ns=10, step=4))
    assert explicit.last_seq == 4


def test_outbox_last_seq_follows_seq_field_only() -> None:
    rt = _rt()
    out = Outbox(rt, "command", "k/command", RobotCommand, LOCKSTEP_QOS[Stream.COMMAND])
    acks = Outbox(rt, "ack", "k/ack", ClockAck, LOCKSTEP_QOS[Stream.CLOCK_ACK])
    out.put(_command(5))
    acks.put(ClockAck(service="wbc", t_ns=1, step=9, seqs={}))
    assert (out.last_seq, acks.last_seq) == (5, -1)
    assert out.sent == acks.sent == 1
