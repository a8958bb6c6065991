"""The replayer on a real (in-process) zenoh router: timed replay at x0.5 / x2 from the recorded log times, key
selection, and the lockstep protocol against a fake participant (inputs before each Clock, re-publishing)."""

from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

import pytest
import zenoh

from common import codec
from common.schemas import Clock as ClockMsg
from common.schemas import RobotState
from tests.conftest import free_port
from tests.exec_bridge.synth import frame_at, state_at
from tests.harness import client, router
from tests.replay.inproc import FakeParticipant, replay_inproc
from tests.replay.synth import KEYS, MS, lockstep_items, write

pytestmark = [pytest.mark.replay, pytest.mark.integration]  # zenoh sessions, processes

GAP_MS = 20
N = 21  # 400 ms of recorded log time


def _timed_recording(path: Path) -> Path:
    items: list[tuple[str, Any, int]] = []
    for k in range(N):
        log = 7_000_000_000 + k * GAP_MS * MS
        items.append((KEYS.robot_state, state_at(1_000 + k, k), log))
        items.append((KEYS.camera("head", "rgb"), frame_at("head", "rgb", 1_000 + k, 0, k), log))
    items.append((KEYS.robot_command, codec.decode(codec.encode(state_at(0, 0)), RobotState), items[-1][2]))
    return write(path, items)


class Arrivals:
    def __init__(self, s: zenoh.Session) -> None:
        self.t: dict[str, list[int]] = {}
        self.lock = threading.Lock()
        self.sub = s.declare_subscriber(KEYS.all, self._cb)
        self.token = s.liveliness().declare_token(KEYS.live("probe"))

    def _cb(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.t.setdefault(str(sample.key_expr), []).append(time.monotonic_ns())

    def close(self) -> None:
        self.token.undeclare()
        self.sub.undeclare()


@pytest.mark.parametrize("speed", [2.0, 0.5])
async def test_timed_replay_keeps_recorded_spacing_scaled_by_speed_and_only_selected_keys(
    tmp_path: Path, speed: float
) -> None:
    path = _timed_recording(tmp_path / "timed.mcap")
    port = free_port()
    with router(port), client(port) as s:
        arr = Arrivals(s)
        try:
            summary = await replay_inproc(path, port, speed=speed, keys=["state/robot"], wait_for=["probe"])
        finally:
            arr.close()
    assert set(arr.t) == {KEYS.robot_state}, "only the selected key is published"
    ts = arr.t[KEYS.robot_state]
    assert len(ts) == N and summary["messages"] == N
    span_ms = (ts[-1] - ts[0]) / 1e6
    want_ms = (N - 1) * GAP_MS / speed
    assert 0.85 * want_ms <= span_ms <= 1.25 * want_ms + 30, f"span {span_ms:.1f} ms, recorded/speed {want_ms} ms"


async def test_timed_replay_can_restamp_recorded_times_to_the_live_clock(tmp_path: Path) -> None:
    path = _timed_recording(tmp_path / "timed.mcap")
    port = free_port()
    got: list[tuple[int, int]] = []

    def on_state(sample: zenoh.Sample) -> None:
        got.append((time.monotonic_ns(), codec.decode(sample.payload.to_bytes(), RobotState).capture_ns))

    with router(port), client(port) as s:
        sub = s.declare_subscriber(KEYS.robot_state, on_state)
        token = s.liveliness().declare_token(KEYS.live("probe"))
        try:
            summary = await replay_inproc(path, port, speed=4, keys=["state/robot"], wait_for=["probe"], restamp=True)
        finally:
            token.undeclare()
            sub.undeclare()
    assert len(got) == N and summary["restamp_offset_ns"] != 0
    stamps = [c for _, c in got]
    assert stamps == [stamps[0] + k for k in range(N)]  # recorded spacing of the stamps kept (1 ns apart)
    assert all(abs(arrival - stamp) < 2e9 for arrival, stamp in got)  # stamped on the live clock, not 1970


async def test_lockstep_replay_publishes_each_steps_inputs_before_its_clock_and_republishes_while_waiting(
    tmp_path: Path,
) -> None:
    items = lockstep_items(30)
    path = write(tmp_path / "lock.mcap", items)
    avail = {  # what must have arrived by each step: states by capture time, frames by delivery time
        KEYS.robot_state: sorted(m.capture_ns for k, m, _ in items if k == KEYS.robot_state),
        KEYS.camera("head", "rgb"): sorted(m.receive_ns for k, m, _ in items if k == KEYS.camera("head", "rgb")),
    }

    def check(clock: ClockMsg, got: dict[str, list[Any]]) -> None:
        states = {m.capture_ns for m in got.get(KEYS.robot_state, [])}
        frames = {m.receive_ns for m in got.get(KEYS.camera("head", "rgb"), [])}
        assert states == {t for t in avail[KEYS.robot_state] if t <= clock.t_ns}, "states up to t, none later"
        assert frames == {t for t in avail[KEYS.camera("head", "rgb")] if t <= clock.t_ns}, "frames delivered by t"
        assert clock.seqs.get(KEYS.robot_state) == clock.step  # seqs name the last input of each key

    port = free_port()
    with router(port), client(port) as s, FakeParticipant(s, KEYS, "fake", check, hold_first_ack_s=0.35) as p:
        summary = await replay_inproc(
            path, port, lockstep=True, lockstep_participants=["fake"], lockstep_republish_s=0.1
        )
    assert not p.errors, p.errors[:5]
    assert summary["steps"] == 30 and summary["step_source"] == "clock"
    steps = [c.step for c in p.clocks]
    assert sorted(set(steps)) == list(range(30))
    assert steps.count(0) >= 3 and summary["republished"] >= 2  # step 0 re-published while its ack was held
    assert next(c.t_ns for c in p.clocks if c.step == 5) == 1_000_000_000 + 5 * 10 * MS  # recorded robot time
