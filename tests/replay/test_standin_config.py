"""The policy stand-in's answers, replay preparation errors and config validation (no zenoh)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.errors import ConfigError
from common.schemas import ActionChunk, ObservationWindow
from services.recorder.config import RecorderConfig, ReplayConfig
from services.recorder.replay import prepare, selector
from services.recorder.standin import ChunkBook, PolicyStandIn
from tests.exec_bridge.synth import meta
from tests.messages import examples
from tests.replay.synth import KEYS, lockstep_items, write

pytestmark = pytest.mark.replay


def _chunk(anchor: int, rid: int, x: float, client: str = "bridge") -> ActionChunk:
    a = np.zeros((4, 23))
    a[:, 3] = a[:, 7] = a[:, 12] = a[:, 16] = 1.0
    a[:, 0] = x
    return ActionChunk(client_id=client, request_id=rid, model_id="rec", anchor_ns=anchor, dt_ns=50, actions=a)


def _obs(anchor: int, rid: int, client: str = "live") -> ObservationWindow:
    o = examples()["ObservationWindow"]
    ts = np.array([anchor - 50, anchor], dtype=np.int64)
    return o.model_copy(update={"client_id": client, "request_id": rid, "anchor_ns": anchor, "timestamps_ns": ts})  # type: ignore[return-value]


def test_stand_in_answers_with_the_recorded_chunk_of_the_same_anchor_restamped() -> None:
    book = ChunkBook([_chunk(100, 0, 1.0), _chunk(200, 1, 2.0), _chunk(200, 2, 3.0)])
    s = PolicyStandIn(None, meta(), book, "policy_server")  # type: ignore[arg-type]  # no zenoh needed
    r = s.reply_for(_obs(200, 41))
    assert (r.client_id, r.request_id, r.anchor_ns, r.status) == ("live", 41, 200, "ok")
    assert r.actions[0, 0] == 2.0 and r.model_id == "rec"  # first recorded chunk of that anchor
    assert s.reply_for(_obs(200, 42)).actions[0, 0] == 3.0  # then the next one, in recorded order
    assert s.reply_for(_obs(200, 43)).actions[0, 0] == 3.0  # asked again: the last answer again
    miss = s.reply_for(_obs(150, 44))
    assert miss.status == "error" and "anchor_ns=150" in miss.error and miss.request_id == 44
    assert (s.answered, s.missing, s.missing_anchors) == (3, 1, [150])
    assert s.meta.ready


def test_stand_in_with_an_offset_looks_up_recorded_time() -> None:
    s = PolicyStandIn(None, meta(), ChunkBook([_chunk(100, 0, 1.0)]), "policy_server", offset_ns=1000)  # type: ignore[arg-type]
    r = s.reply_for(_obs(1100, 0))
    assert r.status == "ok" and r.anchor_ns == 1100


def test_prepare_names_what_a_replay_lacks(tmp_path: Path) -> None:
    path = write(tmp_path / "r.mcap", lockstep_items(10))
    with pytest.raises(ConfigError, match="no policy metadata"):
        prepare(ReplayConfig(lockstep=True, as_policy=True), path)
    with pytest.raises(ConfigError, match="nothing to replay"):
        prepare(ReplayConfig(keys=["robot/command"]), path)
    with pytest.raises(ConfigError, match="no RobotState"):
        prepare(ReplayConfig(lockstep=True, step_source="state", keys=["sensors/**"]), write(tmp_path / "f.mcap", []))
    plan = prepare(ReplayConfig(lockstep=True), path)
    assert sorted(plan.ticks) == list(range(10)) and set(plan.topics) == {KEYS.robot_state, KEYS.camera("head", "rgb")}


def test_configs_validate_and_name_bad_values() -> None:
    assert ReplayConfig(clock="lockstep").lockstep is True  # follows the deployment's clock by default
    assert ReplayConfig().lockstep is False
    assert ReplayConfig(lockstep=True).clock == "lockstep"  # lockstep QoS: nothing dropped
    with pytest.raises(ValueError, match="restamp"):
        ReplayConfig(lockstep=True, restamp=True)
    with pytest.raises(ValueError, match="speed"):
        ReplayConfig(speed=0)
    with pytest.raises(ValueError, match="Bad-Name"):
        ReplayConfig(lockstep_participants=["Bad-Name"])
    with pytest.raises(ValueError, match="compression"):
        RecorderConfig(compression="gzip")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="queue_max_messages"):
        RecorderConfig(queue_max_messages=0)


def test_default_selection_per_mode() -> None:
    lock = selector(ReplayConfig(lockstep=True), KEYS)
    assert lock(KEYS.robot_state) and lock(KEYS.camera("head", "rgb"))
    assert not lock(KEYS.clock) and not lock(KEYS.wbc_target) and not lock(KEYS.robot_command)
    timed = selector(ReplayConfig(), KEYS)
    assert timed(KEYS.wbc_target) and not timed(KEYS.clock) and not timed(KEYS.clock_ack("wbc"))
    pol = selector(ReplayConfig(keys=["**"], as_policy=True), KEYS)
    assert not pol(KEYS.policy_actions("bridge")) and pol(KEYS.robot_state)
