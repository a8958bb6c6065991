"""Every robot-clock time of every message schema is known to the recording's stamp tables: a schema missing
there is replayed at its receive (wall) time, which in lockstep holds back every message after it."""

from __future__ import annotations

from common.schemas import ALL_MESSAGES
from recording.stamps import ABSOLUTE_TIMES, DURATIONS, TIME_FIELD, available_time


def test_every_absolute_time_of_every_schema_is_in_the_tables() -> None:
    for m in ALL_MESSAGES:
        times = tuple(n for n in m.model_fields if n.endswith("_ns") and n not in DURATIONS)
        assert set(times) == set(ABSOLUTE_TIMES.get(m.SCHEMA, ())), m.SCHEMA
        if times:
            assert TIME_FIELD.get(m.SCHEMA) in times, m.SCHEMA


def test_scene_objects_are_available_at_their_capture_time() -> None:
    assert available_time("SceneObjects", {"capture_ns": 1_000_000_000}, default=123 << 40) == 1_000_000_000
