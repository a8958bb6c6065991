"""Frame conversions between the robot's odometry frame and the policy's reference frame (numpy, float64).

The reference frame ``ref`` is the left-gripper (TCP) frame of the latest observation step:
``T_odom_ref = ee_left[-1]``. Poses in code are 4x4 matrices ``T_a_b`` (``common.geometry``); pose vectors
inside the model are 9 values: position, then the 6D rotation (first two columns of R).
"""

from __future__ import annotations

import numpy as np

from common.geometry import T_inv, rot6d_from_mat

DEGENERATE_EPS = 1e-6


def reference_frame(T_odom_left: np.ndarray) -> np.ndarray:
    """``T_odom_ref`` (4, 4) from the left TCP poses (T, 4, 4): the latest step's left gripper."""
    return np.asarray(T_odom_left, dtype=np.float64)[-1].copy()


def change_frame(T_new_old: np.ndarray, T_old_x: np.ndarray) -> np.ndarray:
    """Poses (..., 4, 4) re-expressed: ``T_new_x = T_new_old @ T_old_x``."""
    return np.einsum("ij,...jk->...ik", np.asarray(T_new_old, dtype=np.float64), np.asarray(T_old_x, dtype=np.float64))


def points_to_frame(T_new_old: np.ndarray, p_old: np.ndarray) -> np.ndarray:
    """Points (..., 3) re-expressed in the new frame."""
    T = np.asarray(T_new_old, dtype=np.float64)
    return np.asarray(p_old, dtype=np.float64) @ T[:3, :3].T + T[:3, 3]


def odom_to_ref(T_odom_ref: np.ndarray) -> np.ndarray:
    """``T_ref_odom``."""
    return T_inv(np.asarray(T_odom_ref, dtype=np.float64))


def pose_to_vec9(T: np.ndarray) -> np.ndarray:
    """(..., 4, 4) -> (..., 9): position then 6D rotation."""
    T = np.asarray(T, dtype=np.float64)
    return np.concatenate([T[..., :3, 3], rot6d_from_mat(T[..., :3, :3])], axis=-1)


def mat_from_rot6d_robust(d6: np.ndarray) -> tuple[np.ndarray, int]:
    """Rotation matrices (..., 3, 3) from 6D (..., 6) by Gram-Schmidt on the two columns (as
    ``common.geometry.mat_from_rot6d``), and how many inputs were degenerate.

    Model outputs can be degenerate (e.g. a random-init network, whose clipped DDIM output is a sign vector):
    a first column of (near) zero norm is replaced by e_x; a second column (nearly) parallel to the first is
    replaced by the basis vector least aligned with it. The result is always a proper rotation.
    """
    d6 = np.asarray(d6, dtype=np.float64)
    a1 = d6[..., :3].reshape(-1, 3).copy()
    a2 = d6[..., 3:6].reshape(-1, 3).copy()
    n1 = np.linalg.norm(a1, axis=-1)
    bad1 = n1 < DEGENERATE_EPS
    a1[bad1] = (1.0, 0.0, 0.0)
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2p = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    bad2 = np.linalg.norm(a2p, axis=-1) < DEGENERATE_EPS
    if np.any(bad2):
        e = np.eye(3)[np.argmin(np.abs(b1[bad2]), axis=-1)]
        a2p[bad2] = e - np.sum(b1[bad2] * e, axis=-1, keepdims=True) * b1[bad2]
    b2 = a2p / np.linalg.norm(a2p, axis=-1, keepdims=True)
    R = np.stack([b1, b2, np.cross(b1, b2)], axis=-1)
    return R.reshape(*d6.shape[:-1], 3, 3), int(np.count_nonzero(bad1 | bad2))


def vec9_to_pose(v: np.ndarray) -> np.ndarray:
    """(..., 9) -> (..., 4, 4); the rotation is re-orthonormalised by (degeneracy-safe) Gram-Schmidt."""
    v = np.asarray(v, dtype=np.float64)
    T = np.zeros((*v.shape[:-1], 4, 4))
    T[..., :3, :3] = mat_from_rot6d_robust(v[..., 3:9])[0]
    T[..., :3, 3] = v[..., :3]
    T[..., 3, 3] = 1.0
    return T


__all__ = [
    "change_frame",
    "mat_from_rot6d_robust",
    "odom_to_ref",
    "points_to_frame",
    "pose_to_vec9",
    "reference_frame",
    "vec9_to_pose",
]
