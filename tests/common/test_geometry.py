"""Geometry: 6D rotation, slerp, pose interpolation and the paper's look-at construction."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common import geometry as g


def _rand_quat(seed: int) -> np.ndarray:
    q = np.random.default_rng(seed).normal(size=4)
    return q / np.linalg.norm(q)


@given(st.integers(0, 10_000))
@settings(max_examples=100, deadline=None)
def test_rot6d_round_trip(seed: int) -> None:
    R = g.quat_to_mat(_rand_quat(seed))
    d6 = g.rot6d_from_mat(R)
    assert d6.shape == (6,)
    np.testing.assert_allclose(d6[:3], R[:, 0])  # the paper's convention: first two columns
    np.testing.assert_allclose(d6[3:], R[:, 1])
    np.testing.assert_allclose(g.mat_from_rot6d(d6), R, atol=1e-12)


def test_rot6d_gram_schmidt_repairs_noise_and_rejects_degenerate() -> None:
    R = g.quat_to_mat(_rand_quat(1))
    noisy = g.rot6d_from_mat(R) + 1e-3 * np.random.default_rng(0).normal(size=6)
    Rn = g.mat_from_rot6d(noisy)
    np.testing.assert_allclose(Rn @ Rn.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(Rn) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="parallel"):
        g.mat_from_rot6d(np.array([1.0, 0, 0, 2.0, 0, 0]))


@given(st.integers(0, 10_000))
@settings(max_examples=50, deadline=None)
def test_quat_mat_round_trip(seed: int) -> None:
    q = _rand_quat(seed)
    q2 = g.mat_to_quat(g.quat_to_mat(q))
    assert min(np.linalg.norm(q - q2), np.linalg.norm(q + q2)) < 1e-9


def test_slerp_endpoints_and_midpoint() -> None:
    q0 = np.array([1.0, 0, 0, 0])
    q1 = g.mat_to_quat(g.rot_z(np.pi / 2))
    np.testing.assert_allclose(g.slerp(q0, q1, 0.0), q0, atol=1e-12)
    np.testing.assert_allclose(g.slerp(q0, q1, 1.0), q1, atol=1e-12)
    np.testing.assert_allclose(g.quat_to_mat(g.slerp(q0, q1, 0.5)), g.rot_z(np.pi / 4), atol=1e-12)


def test_slerp_takes_the_short_arc() -> None:
    q0 = np.array([1.0, 0, 0, 0])
    q1 = -g.mat_to_quat(g.rot_z(0.2))  # same rotation, opposite hemisphere
    mid = g.slerp(q0, q1, 0.5)
    assert g.quat_angle(mid, g.mat_to_quat(g.rot_z(0.1))) < 1e-9


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_pose_interpolation(alpha: float) -> None:
    a = np.array([0.0, 0, 0, 1, 0, 0, 0])
    b = np.concatenate([[1.0, 2.0, -2.0], g.mat_to_quat(g.rot_z(1.0))])
    p = g.pose7_interp(a, b, alpha)
    np.testing.assert_allclose(p[:3], alpha * b[:3])
    np.testing.assert_allclose(g.quat_to_mat(p[3:]), g.rot_z(alpha * 1.0), atol=1e-12)


def test_transform_inverse_and_pose7() -> None:
    T = g.make_T(g.quat_to_mat(_rand_quat(3)), np.array([1.0, 2, 3]))
    np.testing.assert_allclose(T @ g.T_inv(T), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(g.pose7_to_T(g.T_to_pose7(T)), T, atol=1e-12)


def test_look_at_forward_axis_points_at_target() -> None:
    c = np.array([0.1, 0.2, 1.5])
    target = np.array([2.0, -1.0, 0.5])
    R_cur = g.rot_z(0.3)
    R = g.look_at_rotation(c, target, R_cur)
    d = (target - c) / np.linalg.norm(target - c)
    np.testing.assert_allclose(R[:, 2], d, atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # x is the current x-axis projected on the plane orthogonal to d (hand computation)
    x = R_cur[:, 0] - np.dot(R_cur[:, 0], d) * d
    np.testing.assert_allclose(R[:, 0], x / np.linalg.norm(x), atol=1e-12)
    np.testing.assert_allclose(R[:, 1], np.cross(d, R[:, 0]), atol=1e-12)


def test_look_at_degenerate_case_uses_world_up() -> None:
    c = np.zeros(3)
    target = np.array([3.0, 0, 0])  # along the current x-axis: projection is zero
    R = g.look_at_rotation(c, target, np.eye(3))
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [0, 0, 1], atol=1e-12)  # world up projected
    np.testing.assert_allclose(R[:, 1], [0, -1, 0], atol=1e-12)  # d x x_hat = x cross z
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_look_at_rejects_coincident_target() -> None:
    with pytest.raises(ValueError, match="coincides"):
        g.look_at_rotation(np.ones(3), np.ones(3), np.eye(3))


def _quat_to_mat_numpy(q: np.ndarray) -> np.ndarray:
    """The elementwise numpy formulas (the batched path) on one normalised quaternion."""
    q = g.quat_normalize(q)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty((3, 3))
    R[0] = [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)]
    R[1] = [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)]
    R[2] = [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]
    return R


def test_quat_to_mat_single_matches_numpy_formulas_bit_for_bit() -> None:
    """One quaternion takes a float path; it must give exactly what the numpy formulas give (unnormalised input
    too), and agree with the batched path to rounding."""
    rng = np.random.default_rng(11)
    qs = np.concatenate([rng.normal(size=(500, 4)), np.eye(4), -np.eye(4), rng.normal(size=(50, 4)) * 1e-6])
    batched = g.quat_to_mat(qs)
    for q, R in zip(qs, batched, strict=True):
        single = g.quat_to_mat(q)
        assert single.shape == (3, 3) and single.dtype == np.float64
        assert np.array_equal(single, _quat_to_mat_numpy(q)), q
        np.testing.assert_allclose(single, R, atol=1e-15)
    with pytest.raises(ValueError, match="zero norm"):
        g.quat_to_mat(np.zeros(4))
