"""Which robot-clock time of a message is what, by schema.

- ``publish_time`` (MCAP publish time): the capture / stamp time the message carries (``capture_ns``,
  ``stamp_ns``, ``t_ns``, ``start_ns``, ``anchor_ns``); a schema without one uses the receive time.
- ``available_time``: the robot time at which the message existed on the bus. It is the publish time, except for
  camera frames: a frame is published when it is delivered (``receive_ns``, ``capture_ns`` + latency). Lockstep
  replay publishes a message at the first step whose time is >= its available time, which is exactly when the sim
  published it.
"""

from __future__ import annotations

from typing import Any

TIME_FIELD: dict[str, str] = {
    "CameraFrame": "capture_ns",
    "RobotState": "capture_ns",
    "RobotCommand": "stamp_ns",
    "WbcTarget": "start_ns",
    "ObservationWindow": "anchor_ns",
    "PolicyFrame": "t_ns",
    "ActionChunk": "anchor_ns",
    "Clock": "t_ns",
    "ClockAck": "t_ns",
    "SceneStatus": "t_ns",
    "SceneObjects": "capture_ns",
    "Health": "t_ns",
}
AVAILABLE_FIELD: dict[str, str] = {**TIME_FIELD, "CameraFrame": "receive_ns"}
#: Published by a lockstep participant during the tick it is stamped with (after that tick's Clock).
DURING_TICK = frozenset({"WbcTarget", "RobotCommand", "ClockAck"})

#: Absolute robot-clock times inside each schema (shifted by ``restamp``); durations are left alone.
ABSOLUTE_TIMES: dict[str, tuple[str, ...]] = {
    "CameraFrame": ("capture_ns", "receive_ns"),
    "RobotState": ("capture_ns",),
    "RobotCommand": ("stamp_ns",),
    "WbcTarget": ("start_ns",),
    "ObservationWindow": ("anchor_ns", "deadline_ns", "timestamps_ns", "capture_ns"),
    "PolicyFrame": ("t_ns",),
    "ActionChunk": ("anchor_ns",),
    "Clock": ("t_ns",),
    "ClockAck": ("t_ns",),
    "SceneStatus": ("t_ns",),
    "SceneObjects": ("capture_ns", "episode_start_ns"),
    "Health": ("t_ns",),
}
#: ``*_ns`` fields that are durations, not robot-clock times
DURATIONS = frozenset({"dt_ns", "duration_ns"})
UINT64_MAX = (1 << 64) - 1


def _field(body: dict[str, Any], name: str | None, default: int) -> int:
    if name is None:
        return default
    v = body.get(name)
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v <= UINT64_MAX:
        return default
    return v


def publish_time(schema: str, body: dict[str, Any], receive_ns: int) -> int:
    """The message's capture/stamp time, or ``receive_ns`` when its schema has none (or it is invalid)."""
    return _field(body, TIME_FIELD.get(schema), receive_ns)


def available_time(schema: str, body: dict[str, Any], default: int) -> int:
    """The robot time at which the message was on the bus (see the module docstring)."""
    t = _field(body, AVAILABLE_FIELD.get(schema), default)
    return t + 1 if schema in DURING_TICK and t < UINT64_MAX else t


def seq_of(schema: str, body: dict[str, Any]) -> int | None:
    """The stream sequence number of a message (``seq``), if its schema has one."""
    v = body.get("seq")
    return v if isinstance(v, int) and not isinstance(v, bool) and schema != "Clock" else None
