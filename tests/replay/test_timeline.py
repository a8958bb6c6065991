"""Replay ordering and timing rules, without zenoh: reorder window, wall schedule, steps, stamps, key selection."""

from __future__ import annotations

import numpy as np
import pytest

from common import codec
from common.errors import ConfigError
from common.keys import Keys
from common.schemas import ObservationWindow, WbcTarget
from recording import stamps
from recording.restamp import restamp
from recording.timeline import Reorderer, StepTimeline, wall_offsets_ns
from services.recorder.keysel import KeySelector, resolve_key
from tests.exec_bridge.synth import frame_at, state_at
from tests.messages import examples

pytestmark = pytest.mark.replay

KEYS = Keys("rby1")


def test_reorderer_emits_in_key_order_within_its_window_and_counts_late_items() -> None:
    keys = [0, 3, 1, 2, 6, 4, 5, 9, 7, 8]  # at most 3 out of place
    r = Reorderer(keys, lambda k: k, lookahead_ns=3)
    assert [r.pop_next() for _ in keys] == sorted(keys)
    assert r.pop_next() is None and r.late == 0
    r = Reorderer([5, 6, 7, 0], lambda k: k, lookahead_ns=1)  # 0 arrives far too late for the window
    out = [r.pop_next() for _ in range(4)]
    assert out == [5, 0, 6, 7] and r.late == 1  # emitted as soon as it is read, and counted


def test_reorderer_pop_until_gives_everything_due_and_reads_only_the_window_ahead() -> None:
    read: list[int] = []

    def source():  # type: ignore[no-untyped-def]
        for k in [10, 5, 20, 15, 30, 25, 40]:
            read.append(k)
            yield k

    r = Reorderer(source(), lambda k: k, lookahead_ns=6)
    assert r.pop_until(12) == [5, 10]
    assert max(read) <= 12 + 6 + 10  # it stopped reading soon after passing t + lookahead
    assert r.pop_until(12) == []
    assert r.pop_until(100) == [15, 20, 25, 30, 40] and r.exhausted


@pytest.mark.parametrize("speed", [0.5, 1.0, 2.0])
def test_wall_schedule_scales_recorded_log_times(speed: float) -> None:
    log = [1_000, 21_000_000, 41_000_000, 101_000_000]
    assert wall_offsets_ns(log, speed) == [round((t - log[0]) / speed) for t in log]
    with pytest.raises(ValueError, match="speed"):
        wall_offsets_ns(log, 0)


def test_step_timelines() -> None:
    tl = StepTimeline.from_ticks({2: 120, 0: 100, 1: 110, 3: 110}, "clock")  # a step going back in time is dropped
    assert [(s.step, s.t_ns) for s in tl.steps] == [(0, 100), (1, 110), (2, 120)]
    assert [s.t_ns for s in StepTimeline.grid(15, 52, 10).steps] == [20, 30, 40, 50]
    assert [s.t_ns for s in StepTimeline.from_times([30, 10, 20, 10], "state").steps] == [10, 20, 30]


def test_publish_and_available_times_by_schema() -> None:
    f = frame_at("head", "rgb", capture_ns=1000, latency_ns=40, seq=0)
    _, _, body = codec.unpack_envelope(codec.encode(f))
    assert stamps.publish_time("CameraFrame", body, 5) == 1000  # capture time
    assert stamps.available_time("CameraFrame", body, 5) == 1040  # delivered at receive_ns
    st = codec.unpack_envelope(codec.encode(state_at(777, 3)))[2]
    assert stamps.publish_time("RobotState", st, 5) == 777 == stamps.available_time("RobotState", st, 5)
    assert stamps.seq_of("RobotState", st) == 3
    tgt = codec.unpack_envelope(codec.encode(examples()["WbcTarget"]))[2]
    # published during its tick, so available just after it (goes out with the next lockstep step)
    assert stamps.available_time("WbcTarget", tgt, 0) == tgt["start_ns"] + 1
    assert stamps.publish_time("PolicyMeta", {"model_id": "x"}, 99) == 99  # no stamp: receive time


def test_key_selection_follows_zenoh_key_expressions() -> None:
    sel = KeySelector(KEYS, ["sensors/**", "state/robot"], ["sensors/camera/*/depth"])
    assert sel(KEYS.camera("head", "rgb")) and sel(KEYS.robot_state)
    assert not sel(KEYS.camera("head", "depth")) and not sel(KEYS.wbc_target) and not sel(KEYS.clock)
    assert KeySelector(KEYS, [])(KEYS.clock)  # empty include = everything
    assert resolve_key(KEYS, "hommi/@v1/other/**") == "hommi/@v1/other/**"
    with pytest.raises(ConfigError, match="invalid"):
        resolve_key(KEYS, "state//robot")


def test_restamp_shifts_absolute_times_only() -> None:
    t = examples()["WbcTarget"]
    assert isinstance(t, WbcTarget)
    s = restamp(t, 1000)
    assert s.start_ns == t.start_ns + 1000 and s.duration_ns == t.duration_ns  # type: ignore[attr-defined]
    obs = examples()["ObservationWindow"]
    assert isinstance(obs, ObservationWindow)
    o = restamp(obs, 5)
    assert isinstance(o, ObservationWindow)
    assert o.anchor_ns == obs.anchor_ns + 5 and o.dt_ns == obs.dt_ns
    assert np.array_equal(o.timestamps_ns, obs.timestamps_ns + 5)
    assert all(np.array_equal(o.capture_ns[c], obs.capture_ns[c] + 5) for c in obs.capture_ns)
    codec.decode(codec.encode(o), ObservationWindow)  # still a valid message
