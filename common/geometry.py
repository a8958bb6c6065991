"""SE(3) and rotation helpers shared by every service.

Conventions (used everywhere in this project):
- Quaternions are ``(w, x, y, z)``, unit norm, the MuJoCo order. ``q`` and ``-q`` are the same rotation;
  interpolation takes the short arc.
- A pose on the wire is a 7-vector ``(x, y, z, qw, qx, qy, qz)``; in code we also use 4x4 homogeneous matrices
  ``T_a_b`` = pose of frame ``b`` expressed in frame ``a`` (maps points in ``b`` to ``a``).
- 6D rotation (Zhou et al. 2019, as the HoMMI paper): the **first two columns** of ``R``, concatenated as
  ``(R[0,0], R[1,0], R[2,0], R[0,1], R[1,1], R[2,1])``. Decoding runs Gram-Schmidt on those columns.
  (UMI/pytorch3d use rows; we follow the paper's columns.)
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

WORLD_UP: F64 = np.array([0.0, 0.0, 1.0])
WORLD_UP.setflags(write=False)


def quat_normalize(q: F64) -> F64:
    q = np.asarray(q, dtype=np.float64)
    if q.ndim == 1:  # the per-tick case (slerp, interpolation): scalar math is ~5x cheaper
        n1 = math.sqrt(float(q @ q))
        if n1 < 1e-12:
            raise ValueError(f"quaternion with zero norm: {q}")
        return q / n1
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError(f"quaternion with zero norm: {q}")
    return q / n


def quat_to_mat(q: F64) -> F64:
    """Rotation matrix (..., 3, 3) from unit quaternion(s) (..., 4) in wxyz order."""
    q = quat_normalize(q)
    if q.ndim == 1:  # one quaternion (a pose per tick or request): the same formulas on floats, ~5x cheaper
        w, x, y, z = q.tolist()
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def mat_to_quat(R: F64) -> F64:
    """Unit quaternion (wxyz, w >= 0) from a rotation matrix (3, 3) (Shepperd's method)."""
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        return np.stack([mat_to_quat(r) for r in R.reshape(-1, 3, 3)]).reshape(*R.shape[:-2], 4)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = np.array([(R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s])
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = np.array([(R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s])
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = np.array([(R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s])
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def quat_mul(a: F64, b: F64) -> F64:
    """Hamilton product ``a * b`` (wxyz)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: F64) -> F64:
    return np.asarray(q) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_angle(a: F64, b: F64) -> float:
    """Angle in radians of the rotation taking ``a`` to ``b``."""
    d = abs(float(np.dot(quat_normalize(a), quat_normalize(b))))
    return 2.0 * float(np.arccos(min(1.0, d)))


def slerp(q0: F64, q1: F64, alpha: float) -> F64:
    """Spherical linear interpolation on the short arc; ``alpha`` in [0, 1] gives ``q0`` .. ``q1``."""
    q0 = quat_normalize(q0)
    q1 = quat_normalize(q1)
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1 = -q1
        d = -d
    if d > 0.9995:
        return quat_normalize(q0 + alpha * (q1 - q0))
    theta = np.arccos(d)
    s = np.sin(theta)
    return (np.sin((1.0 - alpha) * theta) / s) * q0 + (np.sin(alpha * theta) / s) * q1


def rot6d_from_mat(R: F64) -> F64:
    """6D rotation (..., 6): first two columns of ``R`` (..., 3, 3), column after column."""
    R = np.asarray(R, dtype=np.float64)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def mat_from_rot6d(d6: F64) -> F64:
    """Rotation matrix (..., 3, 3) from 6D (..., 6) by Gram-Schmidt on the two columns."""
    d6 = np.asarray(d6, dtype=np.float64)
    a1, a2 = d6[..., :3], d6[..., 3:6]
    n1 = np.linalg.norm(a1, axis=-1, keepdims=True)
    if np.any(n1 < 1e-9):
        raise ValueError("degenerate 6D rotation: first column has zero norm")
    b1 = a1 / n1
    a2p = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    n2 = np.linalg.norm(a2p, axis=-1, keepdims=True)
    if np.any(n2 < 1e-9):
        raise ValueError("degenerate 6D rotation: columns are parallel")
    b2 = a2p / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-1)


def make_T(R: F64, p: F64) -> F64:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def pose7_to_T(pose: F64) -> F64:
    """4x4 from ``(x, y, z, qw, qx, qy, qz)``; batched over leading axes."""
    pose = np.asarray(pose, dtype=np.float64)
    T = np.zeros((*pose.shape[:-1], 4, 4))
    T[..., :3, :3] = quat_to_mat(pose[..., 3:7])
    T[..., :3, 3] = pose[..., :3]
    T[..., 3, 3] = 1.0
    return T


def T_to_pose7(T: F64) -> F64:
    T = np.asarray(T, dtype=np.float64)
    if T.shape == (4, 4):
        return np.concatenate([T[:3, 3], mat_to_quat(T[:3, :3])])
    flat = T.reshape(-1, 4, 4)
    return np.stack([T_to_pose7(t) for t in flat]).reshape(*T.shape[:-2], 7)


def T_inv(T: F64) -> F64:
    """Inverse of rigid transform(s) (..., 4, 4)."""
    T = np.asarray(T, dtype=np.float64)
    R = T[..., :3, :3]
    p = T[..., :3, 3]
    Ti = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    Ti[..., :3, :3] = Rt
    Ti[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, p)
    Ti[..., 3, 3] = 1.0
    return Ti


def transform_points(T: F64, pts: F64) -> F64:
    """Apply ``T`` (4, 4) to points (..., 3)."""
    return pts @ T[:3, :3].T + T[:3, 3]


def pose7_interp(a: F64, b: F64, alpha: float) -> F64:
    """Interpolate two 7-vector poses: lerp positions, slerp rotations."""
    p = (1.0 - alpha) * np.asarray(a[:3]) + alpha * np.asarray(b[:3])
    return np.concatenate([p, slerp(a[3:7], b[3:7], alpha)])


def T_interp(T0: F64, T1: F64, alpha: float) -> F64:
    return pose7_to_T(pose7_interp(T_to_pose7(T0), T_to_pose7(T1), alpha))


def look_at_rotation(head_pos: F64, target: F64, R_current: F64, world_up: F64 = WORLD_UP, eps: float = 1e-6) -> F64:
    """The paper's look-at construction.

    ``d = (target - c) / |target - c|``; project the current x-axis on the plane orthogonal to ``d``;
    if that projection is near zero, use ``world_up`` instead of the current x-axis. Returns
    ``R = [x_hat, y_hat, d]`` with ``y_hat = d x x_hat`` (the forward axis is the third column, z).
    """
    v = np.asarray(target, dtype=np.float64) - np.asarray(head_pos, dtype=np.float64)
    n = np.linalg.norm(v)
    if n < eps:
        raise ValueError("look-at target coincides with the head position")
    d = v / n
    x = np.asarray(R_current, dtype=np.float64)[:, 0]
    xp = x - np.dot(x, d) * d
    if np.linalg.norm(xp) < eps:
        up = np.asarray(world_up, dtype=np.float64)
        xp = up - np.dot(up, d) * d
        if np.linalg.norm(xp) < eps:
            raise ValueError("look-at direction is parallel to both the current x-axis and world up")
    xh = xp / np.linalg.norm(xp)
    yh = np.array([d[1] * xh[2] - d[2] * xh[1], d[2] * xh[0] - d[0] * xh[2], d[0] * xh[1] - d[1] * xh[0]])  # d x xh
    return np.stack([xh, yh, d], axis=1)


def yaw_of(R: F64) -> float:
    return float(np.arctan2(R[1, 0], R[0, 0]))


def rot_z(yaw: float) -> F64:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotation_angle(R: F64) -> float:
    """Angle of rotation matrix ``R`` in radians."""
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def point_ahead(pose: F64, axis: tuple[float, float, float] | F64, distance: float = 1.0) -> F64:
    """The point ``distance`` along ``axis`` (given in the frame) of a 7-vector pose, in the pose's parent frame.
    With ``common.robot_model.HEAD_FORWARD_AXIS`` this is the head's current gaze point."""
    pose = np.asarray(pose, dtype=np.float64)
    return pose[:3] + distance * (quat_to_mat(pose[3:7]) @ np.asarray(axis, dtype=np.float64))
