"""The task library without physics: seeded layouts, success predicates on hand-made states, navigation, and the
expert's plans for many seeds (they exist, start where the robot is, stay clear of the furniture and within the
speed limits)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from common import action_layout as al
from common.errors import ConfigError
from common.geometry import T_to_pose7, make_T, rot_z
from tasks import TASKS, get_task
from tasks import laundry as ld
from tasks.navigation import Rect, base_clear, path_clear, poses_clear, route
from tasks.plan import MIN_JERK_PEAK, Keyframe, Limits, PlanBuilder, min_jerk, start_keyframe
from tasks.pose2 import Pose2
from tasks.scene_state import ROBOT_BASE, ROBOT_HEAD, ROBOT_TCP_LEFT, ROBOT_TCP_RIGHT, SceneState


def _reach(sy: float) -> np.ndarray:
    from tasks.plan import grasp_rotation

    R = grasp_rotation(np.array([0.0, sy, 0.0]), math.radians(35.0), np.array([1.0, 0.0, 0.0]))
    return make_T(R, np.array([0.62, 0.16 * sy, 0.85]))


def initial_state(task: str, seed: int) -> SceneState:
    """The scene at an episode's start, as the sim reports it, from the task's own layout."""
    mod = get_task(task)
    lay = mod.sample_layout(np.random.default_rng([seed, 0]))
    poses: dict[str, np.ndarray] = {}
    joints: dict[str, float] = {}

    def flat(p: Pose2, z: float) -> np.ndarray:
        return T_to_pose7(make_T(rot_z(p.yaw), np.array([p.x, p.y, z])))

    if task == "laundry":
        poses |= {"table": flat(lay.table, 0), "bin": flat(lay.bin, 0), "cloth": flat(lay.cloth, lay.cloth_z)}
    elif task == "delivery":
        poses |= {"stand": flat(lay.stand, 0), "trolley": flat(lay.trolley, 0), "box": flat(lay.box, lay.box_z)}
    else:
        poses |= {"table": flat(lay.table, 0), "mat": flat(lay.mat, lay.mat_z)}
        joints["mat_fold"] = math.pi
    b = lay.start
    T_b = b.T()
    poses[ROBOT_BASE] = T_to_pose7(T_b)
    poses[ROBOT_TCP_LEFT] = T_to_pose7(T_b @ _reach(1.0))
    poses[ROBOT_TCP_RIGHT] = T_to_pose7(T_b @ _reach(-1.0))
    poses[ROBOT_HEAD] = T_to_pose7(T_b @ make_T(np.eye(3), np.array([0.0, 0.0, 1.3])))
    return SceneState(poses, joints)


def test_unknown_task_lists_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match="valid: 'delivery', 'laundry', 'tablescape'"):
        get_task("kitchen")


def test_min_jerk_profile_ends_at_rest() -> None:
    s = np.linspace(0, 1, 101)
    y = min_jerk(s)
    assert y[0] == 0 and y[-1] == 1 and np.all(np.diff(y) >= 0)
    v = np.gradient(y, s)
    assert abs(v[0]) < 1e-3 and abs(v[-1]) < 1e-3 and v.max() == pytest.approx(MIN_JERK_PEAK, rel=1e-3)


def test_plan_segments_respect_the_speed_limits_and_turn_with_the_base() -> None:
    lim = Limits(hand_mps=0.2, base_mps=0.3, base_radps=0.5)
    start = Keyframe(0.0, Pose2(0, 0, 0), _reach(1.0), _reach(-1.0), np.array([1.0, 0, 1]), np.array([0.05, 0.05]))
    b = PlanBuilder(0, start, lim)
    b.move("turn", base=Pose2(1.0, 0.5, 1.2))
    plan = b.build()
    t = np.arange(0, int(plan.duration_s * 1e9), 10_000_000)
    rows = plan.sample(t)
    T_l = al.unpack(rows)[0]
    speed = np.linalg.norm(np.diff(T_l[:, :3, 3], axis=0), axis=1) / 0.01
    # the hand rides on the turning base: base speed plus its lever arm times the turn rate
    assert speed.max() <= lim.base_mps + 0.7 * lim.base_radps + 1e-6
    np.testing.assert_allclose(T_l[-1], Pose2(1.0, 0.5, 1.2).T() @ _reach(1.0), atol=1e-9)
    assert plan.phase_at(int(1e9)) == "turn"


@pytest.mark.parametrize("task", TASKS)
def test_every_expert_plan_starts_with_the_start_keyframe(task: str) -> None:
    st = initial_state(task, 3)
    k = start_keyframe(st, 0.09)
    assert k.t_s == 0.0 and k.phase == "start" and k.base == Pose2.from_pose7(st.pose(ROBOT_BASE))
    np.testing.assert_allclose(k.left, _reach(1.0), atol=1e-9)  # the TCPs in the start base's frame
    np.testing.assert_allclose(k.right, _reach(-1.0), atol=1e-9)
    np.testing.assert_allclose(k.widths, [0.09, 0.09])
    first = get_task(task).expert_plan(st, 0).keyframes[0]
    assert first.base == k.base and first.phase == "start"
    np.testing.assert_allclose(first.left, k.left)
    np.testing.assert_allclose(first.look_at, k.look_at)


def test_poses_clear_agrees_with_the_geometry() -> None:
    table = Rect(Pose2(1.0, 0.0, 0.0), 0.4, 0.6)
    # base front at x + 0.35: clear iff it stays margin short of the table's near edge at x = 0.6
    assert base_clear(Pose2(0.15, 0.0, 0.0), [table], 0.09)
    assert not base_clear(Pose2(0.15, 0.0, 0.0), [table], 0.11)
    many = [Pose2(x, 0.0, 0.0) for x in np.linspace(-1, 1, 21)]
    ok = poses_clear(many, [table], 0.1)
    assert all(ok[i] == base_clear(p, [table], 0.1) for i, p in enumerate(many))
    turned = Pose2(0.1, 0.0, math.pi / 4)  # the corner swings 12 cm nearer
    assert base_clear(Pose2(0.1, 0.0, 0.0), [table], 0.1) and not base_clear(turned, [table], 0.1)


def test_route_goes_around_an_obstacle_and_every_leg_is_clear() -> None:
    wall = Rect(Pose2(1.0, 0.0, 0.0), 0.1, 1.0)
    a, b = Pose2(0.0, 0.0, 0.0), Pose2(2.2, 0.0, math.pi)
    assert not path_clear(a, b, [wall], 0.1)
    legs = route(a, b, [wall], 0.1)
    assert legs[0] == a and legs[-1] == b and len(legs) > 2
    assert all(path_clear(p, q, [wall], 0.1) for p, q in itertools.pairwise(legs))


def test_laundry_predicate_on_hand_made_states() -> None:
    lay = ld.sample_layout(np.random.default_rng([0, 0]))
    bin_T = lay.bin.T()
    inside = T_to_pose7(bin_T @ make_T(np.eye(3), np.array([0.05, -0.05, 0.05])))
    st = SceneState({"bin": T_to_pose7(bin_T), "cloth": inside})
    assert ld.success(st).success
    above = T_to_pose7(bin_T @ make_T(np.eye(3), np.array([0.05, -0.05, ld.BIN_H + 0.1])))
    assert not ld.success(SceneState({"bin": T_to_pose7(bin_T), "cloth": above})).success


@pytest.mark.parametrize("task", TASKS)
def test_every_seed_has_a_clear_plan_that_starts_at_the_robot(task: str) -> None:
    mod = get_task(task)
    for seed in range(12):
        st = initial_state(task, seed)
        plan = mod.expert_plan(st, 0)
        assert 5.0 < plan.duration_s < 0.9 * mod.TIMEOUT_S, (seed, plan.duration_s)
        first = plan.sample(np.array([0]))[0]
        T_l = al.unpack(first)[0]
        np.testing.assert_allclose(T_l[:3, 3], st.pose(ROBOT_TCP_LEFT)[:3], atol=1e-9)
        phases = [k.phase for k in plan.keyframes]
        assert "grasp" in phases and ("release" in phases), phases
        # 20 ms samples: both TCPs' odometry-frame speed within Limits.hand_world_mps (below the WBC's 5 cm per
        # 100 ms target bound), and the base's acceleration within Limits.base_mps2 (what the base can follow)
        t = np.arange(0, int(plan.duration_s * 1e9), 20_000_000)
        rows = plan.sample(t)
        for T in al.unpack(rows)[:2]:
            v = np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) / 0.02
            assert v.max() < Limits().hand_world_mps * 1.01, (seed, v.max())
        base = np.array([[*plan.base_at(ti)] for ti in (t - plan.t0_ns) / 1e9])
        acc = np.linalg.norm(np.diff(base[:, :2], 2, axis=0), axis=1) / 0.02**2
        assert acc.max() < Limits().base_mps2 * 1.02, (seed, acc.max())
