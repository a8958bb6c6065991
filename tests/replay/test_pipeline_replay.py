"""Replays of a recorded lockstep sim run against live exec_bridge and WBC processes.

Golden run: sim + wbc + exec_bridge + scripted policy in lockstep, recorded from before the first tick. Replay:
the replayer is the clock master and stands in for the sim (cameras, state) and the policy server (the recorded
chunk of each anchor), live exec_bridge and wbc run against it, and the recorder records the replay.

What is compared: the bridge's outputs (WbcTargets, ObservationWindows), the chunks it accepted and the WBC's
RobotCommands, all bit-identical, golden vs replay and replay vs replay: every input of the bridge and the WBC is
synchronised by the Clock's seqs (the WBC applies exactly the targets the Clock names; the replayer names the
bridge's last target seq in the next Clock, ``lockstep_forward_keys``) and the bridge's reply wait, and the first
Clock is a handshake in which nobody publishes (``common.clock.LockstepTicker``), so nothing is published before
its consumer subscribed. ``test_replay_under_load.py`` runs the same comparison with every core busy.
"""

from __future__ import annotations

import pytest

from recording import info
from services.exec_bridge.config import ExecBridgeConfig
from tests.replay.conftest import Golden, ReplayRun, replay_live
from tests.replay.streams import (
    Streams,
    load,
    max_abs_diff_commands,
    max_abs_diff_targets,
    replayable_targets,
    stale_executions,
    unanswerable_at_the_end,
)

pytestmark = [pytest.mark.replay, pytest.mark.integration]  # zenoh sessions, processes

TOL = 1e-9  # bridge outputs (in fact compared byte for byte below)
BRIDGE = ExecBridgeConfig()
EXEC_LATENCY_NS = int(BRIDGE.exec_latency_ms * 1e6)
REPLY_LATENCY_NS = int(BRIDGE.lockstep_policy_latency_ms * 1e6)
REQUEST_PERIOD_NS = int(1e9 / BRIDGE.request_hz)
STALE_ARGS = (EXEC_LATENCY_NS, REPLY_LATENCY_NS, REQUEST_PERIOD_NS)


def test_golden_run_is_a_usable_scenario(golden: Golden) -> None:
    g = load(golden.path)
    assert len(g.clock_t) >= 290 and len(g.commands) >= 290
    assert sum(not t.hold for t, _ in g.targets.values()) >= 20, "the scripted plan reached the WBC"
    assert len(g.chunks) >= 25 and golden.launch["stale_executed"] == 0
    assert golden.recorder["model_id"] == "scripted-v1"
    s = info.summarize(golden.path)
    assert s["complete"] and s["messages"] == golden.recorder["written"] and s["model_id"] == "scripted-v1"
    state = s["topics"]["hommi/@v1/rby1/state/robot"]
    republished = golden.launch["services"]["sim"]["counters"].get("clock_republished", 0)
    assert state["count"] - (len(g.clock_t) + republished) in (0, 1)  # +1: stopped between a state and its Clock
    assert s["robot_time"]["duration_s"] >= 3.0 and s["recording"]["project_version"]


def test_replay_stands_in_for_sim_and_policy_and_reproduces_the_golden_outputs(
    golden: Golden, standin_replays: list[ReplayRun]
) -> None:
    run = standin_replays[0]
    g, r = load(golden.path), load(run.path)
    pol = run.summary["policy"]
    assert pol["requests"] >= 25 and unanswerable_at_the_end(pol["missing_anchors"], g), pol
    assert pol["answered"] == pol["requests"] - pol["missing"]
    bridge = run.health["exec_bridge"]["counters"]
    assert bridge.get("stale_executed", 0) == 0 and bridge["replies"] >= 25
    assert bridge.get("replies_late", 0) == 0 and bridge.get("replies_error", 0) == 0
    assert not run.health["exec_bridge"]["errors"] and not run.health["wbc"]["errors"]
    assert stale_executions(r, *STALE_ARGS) == []
    assert stale_executions(g, *STALE_ARGS) == []  # the check passes on the original too
    n_t, d_t = max_abs_diff_targets(g, r)
    n_c, d_c = max_abs_diff_commands(g, r)
    assert n_t >= 0.95 * len(g.targets) and n_c >= 0.95 * len(g.commands), (n_t, n_c)
    assert d_t <= TOL and d_c == 0.0, f"targets differ by {d_t}, commands by {d_c}"
    # the bridge's requests, accepted chunks and targets are the golden bytes
    assert all(r.obs[i][1] == g.obs[i][1] for i in r.obs if i in g.obs) and len(set(r.obs) & set(g.obs)) >= 25
    assert all(r.chunks[i][1] == g.chunks[i][1] for i in set(r.chunks) & set(g.chunks))  # re-stamped = recorded
    assert all(r.targets[k][1] == g.targets[k][1] for k in set(r.targets) & set(g.targets))
    assert_identical_commands("golden vs replay", g, r)


def assert_identical_commands(what: str, a: Streams, b: Streams) -> None:
    common = sorted(set(a.commands) & set(b.commands))
    differ = [t for t in common if a.commands[t][1] != b.commands[t][1]]
    assert len(common) >= 0.95 * max(len(a.commands), len(b.commands)), what
    assert not differ, (
        f"{what}: {len(differ)} of {len(common)} RobotCommands not bit-identical, first at t={differ[0]} "
        f"(max |diff| {max_abs_diff_commands(a, b)[1]:.2e})"
    )


def test_two_lockstep_replays_are_bit_identical(standin_replays: list[ReplayRun]) -> None:
    a, b = (load(run.path) for run in standin_replays)
    for name in ("targets", "commands", "obs", "chunks"):
        xa, xb = getattr(a, name), getattr(b, name)
        common = set(xa) & set(xb)
        assert len(common) >= 0.95 * max(len(xa), len(xb)), name
        assert all(xa[k][1] == xb[k][1] for k in common), f"{name} differ between two replays"
    assert a.clock_t == b.clock_t


def test_replay_stands_in_for_sim_and_bridge_in_front_of_a_live_wbc(golden: Golden, tmp_path) -> None:  # type: ignore[no-untyped-def]
    """Recorded state and recorded targets into a live WBC alone: its commands match the golden ones."""
    run = replay_live(
        golden,
        tmp_path,
        ["wbc"],
        ["--lockstep", "--keys", "state/robot", "bridge/target", "--set", "lockstep_participants=[wbc]"],
    )
    g, r = load(golden.path), load(run.path)
    assert run.summary["published"]["hommi/@v1/rby1/bridge/target"] == replayable_targets(g) >= len(g.targets) - 1
    assert run.health["wbc"]["counters"]["targets"] == replayable_targets(g)
    n, d = max_abs_diff_commands(g, r)
    assert n >= 0.95 * len(g.commands) and d == 0.0, (n, d)
    assert_identical_commands("golden vs WBC-only replay", g, r)
