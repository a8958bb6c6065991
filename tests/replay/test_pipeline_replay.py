"""Replays of a recorded lockstep sim run against live exec_bridge and WBC processes.

Golden run: sim + wbc + exec_bridge + scripted policy in lockstep, recorded from before the first tick. Replay:
the replayer is the clock master and stands in for the sim (cameras, state) and the policy server (the recorded
chunk of each anchor), live exec_bridge and wbc run against it, and the recorder records the replay.

What is compared, and how exactly:
- the bridge's outputs (WbcTargets, ObservationWindows) and the chunks it accepted: bit-identical, golden vs
  replay and replay vs replay (all its inputs are synchronised by the Clock's seqs and its reply wait).
- RobotCommands: bit-identical in practice, asserted within ``CMD_TOL`` (0.05 rad, rad/s, m/s, m). The live WBC
  takes the bridge's target of tick k at tick k + 1, but under heavy CPU load it can take it at tick k: zenoh runs
  each callback subscriber on its own thread, so the WBC can see the target before it starts tick k (measured: 1
  target in ~180 with two busy-loop processes on the 2 cores, never without). That shifts one 100 ms
  interpolation segment by 10 ms and the commands by <= 0.03 rad from then on. The same race exists in the live
  pipeline (the golden run); the replayer removes the other direction (a target taken a tick late) by naming the
  bridge's last target seq in the next Clock (``lockstep_forward_keys``). A WBC-side fix is in the report.
A non-identical command stream is reported as a warning.
"""

from __future__ import annotations

import warnings

import pytest

from recording import info
from services.exec_bridge.config import ExecBridgeConfig
from tests.replay.conftest import Golden, ReplayRun, replay_live
from tests.replay.streams import Streams, load, max_abs_diff_commands, max_abs_diff_targets, stale_executions

pytestmark = [pytest.mark.replay, pytest.mark.integration]  # zenoh sessions, processes

TOL = 1e-9  # bridge outputs (in fact compared byte for byte below)
CMD_TOL = 0.05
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
    assert pol["requests"] >= 25 and pol["missing"] == 0 and pol["answered"] == pol["requests"]
    bridge = run.health["exec_bridge"]["counters"]
    assert bridge.get("stale_executed", 0) == 0 and bridge["replies"] >= 25
    assert bridge.get("replies_late", 0) == 0 and bridge.get("replies_error", 0) == 0
    assert not run.health["exec_bridge"]["errors"] and not run.health["wbc"]["errors"]
    assert stale_executions(r, *STALE_ARGS) == []
    assert stale_executions(g, *STALE_ARGS) == []  # the check passes on the original too
    n_t, d_t = max_abs_diff_targets(g, r)
    n_c, d_c = max_abs_diff_commands(g, r)
    assert n_t >= 0.95 * len(g.targets) and n_c >= 0.95 * len(g.commands), (n_t, n_c)
    assert d_t <= TOL and d_c <= CMD_TOL, f"targets differ by {d_t}, commands by {d_c}"
    # the bridge's requests, accepted chunks and targets are the golden bytes
    assert all(r.obs[i][1] == g.obs[i][1] for i in r.obs if i in g.obs) and len(set(r.obs) & set(g.obs)) >= 25
    assert all(r.chunks[i][1] == g.chunks[i][1] for i in set(r.chunks) & set(g.chunks))  # re-stamped = recorded
    assert all(r.targets[k][1] == g.targets[k][1] for k in set(r.targets) & set(g.targets))
    warn_if_not_identical("golden vs replay", g, r)


def warn_if_not_identical(what: str, a: Streams, b: Streams) -> None:
    common = sorted(set(a.commands) & set(b.commands))
    differ = [t for t in common if a.commands[t][1] != b.commands[t][1]]
    if differ:
        warnings.warn(
            f"{what}: {len(differ)} of {len(common)} RobotCommands not bit-identical, first at t={differ[0]} "
            f"(max |diff| {max_abs_diff_commands(a, b)[1]:.2e}; the WBC took a target one tick early, see module "
            "docstring)",
            stacklevel=2,
        )


def test_two_lockstep_replays_are_bit_identical(standin_replays: list[ReplayRun]) -> None:
    a, b = (load(run.path) for run in standin_replays)
    for name in ("targets", "commands", "obs", "chunks"):
        xa, xb = getattr(a, name), getattr(b, name)
        common = set(xa) & set(xb)
        assert len(common) >= 0.95 * max(len(xa), len(xb)), name
        if name != "commands":
            assert all(xa[k][1] == xb[k][1] for k in common), f"{name} differ between two replays"
    assert max_abs_diff_commands(a, b)[1] <= CMD_TOL
    warn_if_not_identical("replay vs replay", a, b)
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
    assert run.summary["published"]["hommi/@v1/rby1/bridge/target"] == len(g.targets)
    assert run.health["wbc"]["counters"]["targets"] == len(g.targets)
    n, d = max_abs_diff_commands(g, r)
    assert n >= 0.95 * len(g.commands) and d <= CMD_TOL, (n, d)
    warn_if_not_identical("golden vs WBC-only replay", g, r)
