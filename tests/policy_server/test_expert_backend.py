"""The expert backend: a pure function of the window's privileged state (same window, same chunk; the plan of
the episode sampled at the window's anchor), refusing windows without it, and a normal backend otherwise."""

from __future__ import annotations

import numpy as np
import pytest

from common import action_layout as al
from common.errors import ConfigError, PolicyError
from common.schemas import PRIVILEGED_INPUT, ObservationWindow, SceneObjects, SceneSnapshot
from services.policy_server.backend import BackendConfig, make_backend
from services.policy_server.backends.expert import ExpertBackend
from tasks import get_task
from tests.tasks.test_plans import initial_state

MS = 1_000_000
START_NS = 1_000 * MS


def objects(scene: str, seed: int, t_ns: int, episode: int = 1) -> SceneObjects:
    st = initial_state(scene, seed)
    snap = SceneSnapshot(poses=dict(st.poses), joints=dict(st.joints))
    return SceneObjects(
        seq=0,
        capture_ns=t_ns,
        scene=scene,
        seed=seed,
        episode=episode,
        episode_start_ns=START_NS,
        state=snap,
        initial=snap,
        success=False,
        collisions=0,
        collision_steps=0,
        furniture_contact=False,
        object_contact=False,
    )


def window(anchor_ns: int, privileged: list[SceneObjects] | None, episode: int = 1) -> ObservationWindow:
    pose = np.tile([0.5, 0.0, 0.8, 1.0, 0.0, 0.0, 0.0], (2, 1))
    return ObservationWindow(
        client_id="bridge",
        request_id=0,
        episode=episode,
        anchor_ns=anchor_ns,
        deadline_ns=anchor_ns + 1_000 * MS,
        dt_ns=50 * MS,
        timestamps_ns=np.array([anchor_ns - 50 * MS, anchor_ns]),
        rgb={},
        ee_left=pose,
        ee_right=pose,
        gripper_widths=np.full((2, 2), 0.05),
        base_pose=pose,
        head_pose=pose,
        privileged=privileged or [],
    )


def test_registered_and_asks_the_bridge_for_privileged_state() -> None:
    b = make_backend(BackendConfig(name="expert"))
    assert isinstance(b, ExpertBackend)
    assert PRIVILEGED_INPUT in b.meta.obs_spec and b.meta.action_horizon == 32
    with pytest.raises(ConfigError, match="unknown scene 'kitchen'"):
        make_backend(BackendConfig(name="expert", options={"scene": "kitchen"}))


@pytest.mark.parametrize("scene", ["laundry", "delivery", "tablescape"])
def test_chunks_are_the_episode_plan_at_the_anchor_and_deterministic(scene: str) -> None:
    b = make_backend(BackendConfig(name="expert"))
    first = START_NS + 100 * MS  # the episode's first window (the plan starts 0.5 s into the episode)
    anchor = START_NS + 3_000 * MS
    o = [objects(scene, 3, anchor - 50 * MS), objects(scene, 3, anchor)]
    b.infer(window(first, o))
    a1 = b.infer(window(anchor, o))
    fresh = make_backend(BackendConfig(name="expert"))
    fresh.infer(window(first, o))
    np.testing.assert_array_equal(a1, fresh.infer(window(anchor, o)))  # the same windows, the same chunks
    assert a1.shape == (32, al.ACTION_DIM)
    plan = get_task(scene).expert_plan(initial_state(scene, 3), START_NS + 500 * MS)
    times = anchor + 50 * MS * np.arange(1, 33)
    np.testing.assert_array_equal(a1, plan.sample(times))
    # the next window's chunk agrees with this one where they overlap
    a3 = b.infer(window(anchor + 100 * MS, o))
    np.testing.assert_array_equal(a3[:-2], a1[2:])


def test_refuses_windows_without_privileged_state_or_of_another_scene() -> None:
    b = make_backend(BackendConfig(name="expert", options={"scene": "laundry"}))
    with pytest.raises(PolicyError, match="no privileged sim state"):
        b.infer(window(START_NS + 1_000 * MS, None))
    o = objects("delivery", 0, START_NS + 1_000 * MS)
    with pytest.raises(PolicyError, match="configured for 'laundry'"):
        b.infer(window(START_NS + 1_000 * MS, [o, o]))


def test_a_policy_that_comes_up_late_starts_the_plan_at_its_first_window() -> None:
    """Real time: the sim started long before the first window; the plan begins there, not in the past."""
    late = START_NS + 7_000 * MS
    b = make_backend(BackendConfig(name="expert"))
    a = b.infer(window(late, [objects("laundry", 3, late)] * 2))
    plan = get_task("laundry").expert_plan(initial_state("laundry", 3), late)
    np.testing.assert_array_equal(a, plan.sample(late + 50 * MS * np.arange(1, 33)))


def test_a_new_episode_gets_its_own_plan() -> None:
    b = make_backend(BackendConfig(name="expert"))
    t = START_NS + 2_000 * MS
    a = b.infer(window(t, [objects("laundry", 1, t)] * 2))
    c = b.infer(window(t, [objects("laundry", 2, t, episode=2)] * 2, episode=2))
    assert not np.array_equal(a, c)


def test_overlapping_windows_reuse_rows_bit_for_bit() -> None:
    """Rows are memoised by robot time: a chunk made from cached rows is exactly the plan sampled afresh, for
    windows 100 ms apart (30 shared rows), an irregular step, and going back in time."""
    b = make_backend(BackendConfig(name="expert"))
    assert isinstance(b, ExpertBackend)
    first = START_NS + 100 * MS
    o = [objects("laundry", 3, first - 50 * MS), objects("laundry", 3, first)]
    plan = b.plan_for(o[-1], first)
    for anchor in [first + k * 100 * MS for k in range(60)] + [first + 6_030 * MS, first + 2_000 * MS]:
        times = anchor + np.arange(1, 33, dtype=np.int64) * 50 * MS
        got = b.infer(window(anchor, o))
        np.testing.assert_array_equal(got, plan.sample(times))
        assert got.flags.writeable
    assert len(b._rows) <= 4 * 32 + 32  # old rows are forgotten
