"""Frame conversions: odometry -> latest left gripper -> odometry, and the gripper-centric invariance."""

from __future__ import annotations

import numpy as np
import pytest

from common.geometry import mat_from_rot6d, quat_to_mat
from hommi.config import get_config
from hommi.representation.frames import (
    change_frame,
    mat_from_rot6d_robust,
    odom_to_ref,
    points_to_frame,
    pose_to_vec9,
    vec9_to_pose,
)
from hommi.representation.model_inputs import (
    OdomActions,
    OdomObservation,
    actions_from_model,
    actions_to_model,
    observation_to_model,
)
from hommi.representation.model_layout import proprio_layout
from hommi.synthetic import synthetic_actions, synthetic_odom_observation


def random_T(rng: np.random.Generator, n: int | None = None) -> np.ndarray:
    q = rng.normal(size=(n or 1, 4))
    T = np.zeros((n or 1, 4, 4))
    T[:, :3, :3] = quat_to_mat(q / np.linalg.norm(q, axis=-1, keepdims=True))
    T[:, :3, 3] = rng.uniform(-2, 2, size=(n or 1, 3))
    T[:, 3, 3] = 1
    return T if n else T[0]


def moved(obs: OdomObservation, G: np.ndarray) -> OdomObservation:
    """The same observation after moving the odometry origin by G (camera-frame pointmaps unchanged)."""
    return OdomObservation(
        rgb=obs.rgb,
        T_odom_left=change_frame(G, obs.T_odom_left),
        T_odom_right=change_frame(G, obs.T_odom_right),
        T_odom_head=change_frame(G, obs.T_odom_head),
        widths=obs.widths,
        pointmaps=obs.pointmaps,
        T_odom_camera={k: change_frame(G, v) for k, v in obs.T_odom_camera.items()},
    )


def test_vec9_round_trip() -> None:
    T = random_T(np.random.default_rng(0), 20)
    np.testing.assert_allclose(vec9_to_pose(pose_to_vec9(T)), T, atol=1e-12)


def test_points_and_poses_round_trip_through_the_reference_frame() -> None:
    rng = np.random.default_rng(1)
    T_odom_ref = random_T(rng)
    T = random_T(rng, 5)
    p = rng.normal(size=(7, 3))
    T_ref_odom = odom_to_ref(T_odom_ref)
    np.testing.assert_allclose(change_frame(T_odom_ref, change_frame(T_ref_odom, T)), T, atol=1e-12)
    np.testing.assert_allclose(points_to_frame(T_odom_ref, points_to_frame(T_ref_odom, p)), p, atol=1e-12)


@pytest.mark.parametrize("name", ["tiny", "tiny_wrist_only", "tiny_rgb_only"])
def test_actions_round_trip_odometry_model_odometry(name: str) -> None:
    cfg = get_config(name).model
    obs = synthetic_odom_observation(cfg, seed=2)
    act = synthetic_actions(obs, cfg.action_horizon, seed=2)
    rng = np.random.default_rng(2)
    # arbitrary (non-identity) rotations so the 6D part is exercised
    act = OdomActions(
        T_left=change_frame(random_T(rng), act.T_left),
        T_right=change_frame(random_T(rng), act.T_right),
        widths=act.widths,
        look_at=act.look_at,
        T_head=change_frame(random_T(rng), act.T_head),
    )
    T_odom_ref = obs.T_odom_left[-1]
    a = actions_to_model(act, T_odom_ref, cfg)
    assert a.dtype == np.float32
    back = actions_from_model(a, T_odom_ref, cfg)
    np.testing.assert_allclose(back.T_left, act.T_left, atol=2e-6)
    np.testing.assert_allclose(back.T_right, act.T_right, atol=2e-6)
    np.testing.assert_allclose(back.widths, act.widths, atol=1e-7)
    if cfg.action_space == "look_at":
        np.testing.assert_allclose(back.look_at, act.look_at, atol=2e-6)
    if cfg.action_space == "head_pose":
        np.testing.assert_allclose(back.T_head, act.T_head, atol=2e-6)


def test_model_inputs_are_invariant_to_the_odometry_origin(tiny) -> None:  # type: ignore[no-untyped-def]
    """The whole point of the gripper-centric frame: moving the robot in odometry changes no model input."""
    cfg = get_config("tiny_rgb_only").model  # proprio with head pose
    for c in (tiny.model, cfg):
        obs = synthetic_odom_observation(c, seed=4)
        G = random_T(np.random.default_rng(4))
        a, b = observation_to_model(obs, c), observation_to_model(moved(obs, G), c)
        assert a.keys() == b.keys()
        for k in a:
            if a[k].dtype.kind == "f":
                np.testing.assert_allclose(a[k], b[k], atol=2e-5, err_msg=k)
            else:
                np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_latest_left_pose_is_the_identity_in_proprio(tiny) -> None:  # type: ignore[no-untyped-def]
    obs = synthetic_odom_observation(tiny.model, seed=5)
    p = observation_to_model(obs, tiny.model)["proprio"]
    lay = proprio_layout(False)
    np.testing.assert_allclose(p[-1, lay.slice("left_pos")], 0, atol=1e-6)
    np.testing.assert_allclose(p[-1, lay.slice("left_rot6d")], [1, 0, 0, 0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(p[:, lay.slice("widths")], obs.widths, atol=1e-7)
    assert not np.allclose(p[0, lay.slice("left_pos")], 0)  # the older step moved


def test_robust_6d_matches_geometry_and_survives_degenerate_inputs() -> None:
    rng = np.random.default_rng(6)
    d6 = rng.normal(size=(50, 6))
    R, n_bad = mat_from_rot6d_robust(d6)
    assert n_bad == 0
    np.testing.assert_allclose(R, mat_from_rot6d(d6), atol=1e-12)
    bad = np.array([[1, 1, 1, 1, 1, 1], [0, 0, 0, 1, 0, 0], [1, 0, 0, -2, 0, 0], [0, 0, 1, 0, 0, 1.0]])
    R, n_bad = mat_from_rot6d_robust(bad)
    assert n_bad == 4
    for r in R:
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)
    np.testing.assert_allclose(R[0][:, 0], np.ones(3) / np.sqrt(3))  # the valid first column is kept


def test_held_gaze_and_head_pose_look_at_points() -> None:
    from hommi.config import GazeConfig
    from hommi.representation.gaze import held_gaze, look_at_from_head_poses

    rng = np.random.default_rng(7)
    T_head, T_cam = random_T(rng, 2), random_T(rng, 2)
    gaze = GazeConfig(hold_distance_m=2.0)
    p, src = held_gaze(T_head, T_cam, gaze)
    np.testing.assert_allclose(p, T_head[-1, :3, 3] + 2.0 * T_head[-1, :3, 0])
    assert src == "head_pose"
    p, src = held_gaze(T_head, T_cam, gaze.model_copy(update={"prefer_head_camera": True}))
    np.testing.assert_allclose(p, T_cam[-1, :3, 3] + 2.0 * T_cam[-1, :3, 2])
    assert src == "head_camera"
    pts = look_at_from_head_poses(T_head, gaze)
    np.testing.assert_allclose(pts, T_head[:, :3, 3] + 2.0 * T_head[:, :3, 0])
