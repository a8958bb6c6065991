"""Frame conversions between the robot's odometry frame and the policy's reference frame (numpy, float64).

The reference frame ``ref`` is the left-gripper (TCP) frame of the latest observation step:
``T_odom_ref = ee_left[-1]``. Poses in code are 4x4 matrices ``T_a_b`` (``common.geometry``); pose vectors
inside the model are 9 values: position, then the 6D rotation (first two columns of R).
"""

from __future__ import annotations

import numpy as np

from common.geometry import T_inv, mat_from_rot6d, rot6d_from_mat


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


def vec9_to_pose(v: np.ndarray) -> np.ndarray:
    """(..., 9) -> (..., 4, 4); the rotation is re-orthonormalised by Gram-Schmidt."""
    v = np.asarray(v, dtype=np.float64)
    T = np.zeros((*v.shape[:-1], 4, 4))
    T[..., :3, :3] = mat_from_rot6d(v[..., 3:9])
    T[..., :3, 3] = v[..., :3]
    T[..., 3, 3] = 1.0
    return T


__all__ = ["change_frame", "odom_to_ref", "points_to_frame", "pose_to_vec9", "reference_frame", "vec9_to_pose"]
