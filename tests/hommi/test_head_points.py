"""Head 3D tokens: arm masking on procedural pointmaps with known gripper poses, FPS, token selection."""

from __future__ import annotations

import numpy as np
import pytest

from common.geometry import T_inv, make_T, rot_z
from common.pointmap import depth_to_pointmap
from common.schemas import Intrinsics
from hommi.representation.fps import farthest_point_sampling
from hommi.representation.frames import points_to_frame
from hommi.representation.head_points import (
    TokenSelectionCache,
    arm_keep_mask,
    head_tokens,
    select_tokens,
)
from hommi.synthetic import R_GRIPPER_FORWARD, camera_looking_at

TCP_FORWARD = np.array([0.0, 0.0, -1.0])  # this robot's TCP: the arm is on +z (common.robot_model)
G = 16
K = Intrinsics(width=G, height=G, fx=10.0, fy=10.0, cx=(G - 1) / 2, cy=(G - 1) / 2)


def scene() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A head camera at 1.5 m looking along +x at a wall whose depth steps from 1.2 m (top) to 0.3 m (bottom
    rows, where the arms are), grippers at x = 0.5 facing +x (left) and +x-y (right); some pixels have no
    point."""
    T_cam = camera_looking_at(np.array([0.0, 0.0, 1.5]), np.array([1.0, 0.0, 1.5]))
    depth = np.full((G, G), 1.2, dtype=np.float32)
    depth[G // 2 :, :] = 0.3
    depth[0, :4] = 0.0  # no measurement
    pm = depth_to_pointmap(depth, K)
    T_left = make_T(R_GRIPPER_FORWARD, np.array([0.5, 0.2, 1.4]))
    T_right = make_T(rot_z(-np.pi / 4) @ R_GRIPPER_FORWARD, np.array([0.5, -0.2, 1.4]))
    return pm, T_cam, T_left, T_right


def expected_keep(pm: np.ndarray, T_cam: np.ndarray, T_left: np.ndarray, T_right: np.ndarray) -> np.ndarray:
    """Independent reference: transform into each TCP frame, keep z <= 0 (in front of the fingers) and
    valid."""
    p = points_to_frame(T_cam, pm.reshape(-1, 3))
    zl = points_to_frame(T_inv(T_left), p)[:, 2]
    zr = points_to_frame(T_inv(T_right), p)[:, 2]
    valid = np.any(pm.reshape(-1, 3) != 0, axis=-1)
    return valid & (zl <= 0) & (zr <= 0)


def test_arm_mask_matches_the_gripper_frame_rule() -> None:
    pm, T_cam, T_left, T_right = scene()
    p_odom = points_to_frame(T_cam, pm.reshape(-1, 3))
    keep = arm_keep_mask(p_odom, T_left, T_right, TCP_FORWARD)
    valid = np.any(pm.reshape(-1, 3) != 0, axis=-1)
    np.testing.assert_array_equal(keep[valid], expected_keep(pm, T_cam, T_left, T_right)[valid])
    rows = (keep & valid).reshape(G, G)
    assert not rows[G // 2 :].any()  # the near (arm) rows are behind both grippers
    # far wall: the image's right half (odometry -y) is in front of both; its left edge (odometry +y) is
    # behind the right gripper, which faces +x-y
    assert rows[1 : G // 2, G // 2 :].all()
    assert not rows[:, :4].any()
    assert 0 < rows.sum() < G * G


def test_arm_mask_with_the_papers_z_forward_convention() -> None:
    pm, T_cam, T_left, T_right = scene()
    flip = np.diag([1.0, -1.0, -1.0, 1.0])  # rotate each TCP frame so that +z is the approach axis
    p_odom = points_to_frame(T_cam, pm.reshape(-1, 3))
    a = arm_keep_mask(p_odom, T_left, T_right, TCP_FORWARD)
    b = arm_keep_mask(p_odom, T_left @ flip, T_right @ flip, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("k", [4, 100, 200, 256])
def test_head_tokens_select_only_kept_points_while_enough_remain(k: int) -> None:
    pm, T_cam, T_left, T_right = scene()
    toks = head_tokens(pm, T_cam, T_left, T_right, np.eye(4), k=k, arm_mask=True, forward_axis=TCP_FORWARD)
    exp = expected_keep(pm, T_cam, T_left, T_right)
    n_kept = int(exp.sum())
    assert toks.patch_index.shape == (k,) and len(set(toks.patch_index.tolist())) == k
    assert toks.points.dtype == np.float32 and toks.points.shape == (k, 3)
    np.testing.assert_array_equal(toks.keep, exp[toks.patch_index])
    assert toks.keep.sum() == min(k, n_kept)
    # reference-frame points (identity here: odometry) of the selected patches
    np.testing.assert_allclose(toks.points, points_to_frame(T_cam, pm.reshape(-1, 3)[toks.patch_index]), atol=1e-5)


def test_no_point_entries_are_masked_without_the_arm_mask() -> None:
    pm, T_cam, T_left, T_right = scene()
    toks = head_tokens(pm, T_cam, T_left, T_right, np.eye(4), k=G * G, arm_mask=False, forward_axis=TCP_FORWARD)
    assert toks.keep.sum() == G * G - 4
    assert not toks.keep[np.isin(toks.patch_index, [0, 1, 2, 3])].any()


def test_everything_behind_the_grippers_gives_an_all_masked_step() -> None:
    pm, T_cam, _, _ = scene()
    far = make_T(R_GRIPPER_FORWARD, np.array([3.0, 0.0, 1.4]))  # grippers beyond the wall
    toks = head_tokens(pm, T_cam, far, far, np.eye(4), k=32, arm_mask=True, forward_axis=TCP_FORWARD)
    assert not toks.keep.any()
    np.testing.assert_array_equal(toks.patch_index, np.arange(32))


def test_fps_is_deterministic_spread_and_frame_invariant() -> None:
    line = np.stack([np.arange(11.0), np.zeros(11), np.zeros(11)], axis=1)
    np.testing.assert_array_equal(farthest_point_sampling(line, 3), [0, 10, 5])
    rng = np.random.default_rng(0)
    pts = rng.normal(size=(300, 3))
    a = farthest_point_sampling(pts, 64)
    np.testing.assert_array_equal(a, farthest_point_sampling(pts, 64))
    T = make_T(rot_z(0.7), np.array([3.0, -1.0, 2.0]))
    np.testing.assert_array_equal(a, farthest_point_sampling(points_to_frame(T, pts), 64))

    # covering radius of FPS beats a random subset of the same size
    def cover(idx: np.ndarray) -> float:
        return float(np.linalg.norm(pts[:, None] - pts[idx][None], axis=-1).min(axis=1).max())

    assert cover(a) < cover(rng.choice(300, 64, replace=False))
    with pytest.raises(ValueError, match="cannot sample"):
        farthest_point_sampling(pts, 301)


def test_select_tokens_pads_with_masked_points() -> None:
    pts = np.random.default_rng(1).normal(size=(20, 3))
    keep = np.zeros(20, dtype=bool)
    keep[[3, 7, 11]] = True
    idx, k = select_tokens(pts, keep, 6)
    np.testing.assert_array_equal(idx, [3, 7, 11, 0, 1, 2])
    np.testing.assert_array_equal(k, [True, True, True, False, False, False])


def test_selection_cache_returns_identical_tokens() -> None:
    pm, T_cam, T_left, T_right = scene()
    cache = TokenSelectionCache(capacity=2)
    kw = {"k": 64, "arm_mask": True, "forward_axis": TCP_FORWARD, "cache": cache}
    a = head_tokens(pm, T_cam, T_left, T_right, np.eye(4), **kw)
    b = head_tokens(pm, T_cam, T_left, T_right, np.eye(4), **kw)
    assert (cache.hits, cache.misses) == (1, 1)
    np.testing.assert_array_equal(a.patch_index, b.patch_index)
    moved = T_left.copy()
    moved[0, 3] += 0.3
    head_tokens(pm, T_cam, moved, T_right, np.eye(4), **kw)
    assert cache.misses == 2


def test_arm_mask_margin_keeps_points_just_behind_the_tcp() -> None:
    """The authors' rule keeps z > -0.13 m in both gripper frames (z = forward there; -z here)."""
    T_left = make_T(R_GRIPPER_FORWARD, np.array([0.5, 0.2, 1.0]))  # approach (TCP -z) along odometry +x
    T_right = make_T(R_GRIPPER_FORWARD, np.array([0.5, -0.2, 1.0]))
    xs = np.array([0.6, 0.5, 0.45, 0.38, 0.36, 0.2])  # 0.1 m ahead ... 0.3 m behind the TCP plane
    pts = np.stack([xs, np.zeros_like(xs), np.full_like(xs, 1.0)], axis=1)
    np.testing.assert_array_equal(arm_keep_mask(pts, T_left, T_right, TCP_FORWARD), [1, 1, 0, 0, 0, 0])
    np.testing.assert_array_equal(arm_keep_mask(pts, T_left, T_right, TCP_FORWARD, margin_m=0.13), [1, 1, 1, 1, 0, 0])


def test_depth_range_drops_near_and_far_points() -> None:
    pm = np.zeros((4, 4, 3), dtype=np.float32)
    pm[..., 2] = np.array([0.05, 0.5, 3.9, 4.5] * 4).reshape(4, 4)
    pm[..., 0] = 0.01  # every entry holds a point
    T = np.eye(4)
    toks = head_tokens(pm, T, T, T, T, k=16, arm_mask=False, forward_axis=TCP_FORWARD, depth_range_m=(0.1, 4.0))
    kept_z = pm.reshape(-1, 3)[toks.patch_index[toks.keep], 2]
    assert toks.keep.sum() == 8 and np.allclose(np.sort(np.unique(kept_z)), [0.5, 3.9])
    all_in = head_tokens(pm, T, T, T, T, k=16, arm_mask=False, forward_axis=TCP_FORWARD)
    assert all_in.keep.all()
