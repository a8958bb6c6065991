"""What a replay needs to know before it starts, from one pass over the recording, and the play stream.

``scan`` collects the selected topics and their schemas, the recorded lockstep ticks and robot-state times (for
the step timeline), the time span, the policy metadata (file metadata ``policy_meta`` or a recorded
``policy/meta`` answer) and, for ``as_policy``, the recorded action chunks. ``play_items`` streams the selected
messages with their available time and sequence number.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

from common import codec
from common.errors import DecodeError
from common.keys import Keys
from common.schemas import ActionChunk, Clock, PolicyMeta
from recording import stamps
from recording.reader import RecordedMessage, RecordingReader


@dataclass(frozen=True)
class PlayItem:
    msg: RecordedMessage
    available_ns: int
    seq: int | None


@dataclass
class ReplayPlan:
    topics: dict[str, str] = field(default_factory=dict)  # selected topic -> schema name
    counts: dict[str, int] = field(default_factory=dict)  # selected topic -> messages
    ticks: dict[int, int] = field(default_factory=dict)  # recorded Clock step -> t_ns
    state_times: list[int] = field(default_factory=list)
    first_available_ns: int | None = None
    last_available_ns: int | None = None
    policy_meta: PolicyMeta | None = None
    chunks: list[ActionChunk] = field(default_factory=list)
    truncated: bool = False
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)


def _body(m: RecordedMessage) -> dict:  # type: ignore[type-arg]
    try:
        return codec.unpack_envelope(m.data)[2]
    except DecodeError:
        return {}


def play_items(reader: RecordingReader, select: Callable[[str], bool]) -> Iterator[PlayItem]:
    for m in reader.messages():
        if not select(m.topic):
            continue
        body = _body(m)
        yield PlayItem(m, stamps.available_time(m.schema, body, m.publish_time), stamps.seq_of(m.schema, body))


def scan(reader: RecordingReader, keys: Keys, select: Callable[[str], bool], *, want_chunks: bool) -> ReplayPlan:
    plan = ReplayPlan()
    meta_msg: PolicyMeta | None = None
    actions_prefix = keys.prefix + "/policy/actions/"
    for m in reader.messages():
        if m.topic == keys.clock and m.schema == Clock.SCHEMA:
            with contextlib.suppress(DecodeError):
                c = codec.decode(m.data, Clock)
                plan.ticks.setdefault(c.step, c.t_ns)
        elif m.topic == keys.policy_meta and m.schema == PolicyMeta.SCHEMA and meta_msg is None:
            with contextlib.suppress(DecodeError):
                meta_msg = codec.decode(m.data, PolicyMeta)
        elif want_chunks and m.schema == ActionChunk.SCHEMA and m.topic.startswith(actions_prefix):
            with contextlib.suppress(DecodeError):
                plan.chunks.append(codec.decode(m.data, ActionChunk))
        if m.topic == keys.robot_state:
            plan.state_times.append(m.publish_time)
        if not select(m.topic):
            continue
        plan.topics.setdefault(m.topic, m.schema)
        plan.counts[m.topic] = plan.counts.get(m.topic, 0) + 1
        t = stamps.available_time(m.schema, _body(m), m.publish_time)
        plan.first_available_ns = t if plan.first_available_ns is None else min(plan.first_available_ns, t)
        plan.last_available_ns = t if plan.last_available_ns is None else max(plan.last_available_ns, t)
    plan.truncated = reader.truncated
    plan.metadata = dict(reader.metadata)
    pm = reader.metadata.get("policy_meta", {}).get("json")
    if pm:
        try:
            plan.policy_meta = PolicyMeta.model_validate_json(pm)
        except ValueError:
            plan.policy_meta = None
    if plan.policy_meta is None:
        plan.policy_meta = meta_msg
    return plan
