"""The 23-D action layout of the HoMMI paper, as carried by ``ActionChunk.actions`` (one row per step).

| index   | name          | meaning                                                               |
|---------|---------------|-----------------------------------------------------------------------|
| 0:3     | left_pos      | left TCP position (m)                                                 |
| 3:9     | left_rot6d    | left TCP rotation, first two columns of R (``common.geometry``)       |
| 9:12    | right_pos     | right TCP position (m)                                                |
| 12:18   | right_rot6d   | right TCP rotation, first two columns of R                            |
| 18:21   | look_at       | gaze point (m)                                                        |
| 21      | left_width    | left gripper opening (m)                                              |
| 22      | right_width   | right gripper opening (m)                                             |

On the wire every row is in the robot's odometry frame; inside the learned backend the same layout is used in
the left-gripper frame (``23 = 2 x 9 + 3 + 2``).
"""

from __future__ import annotations

import numpy as np

from common.geometry import make_T, mat_from_rot6d, rot6d_from_mat

ACTION_DIM = 23
LEFT_POS = slice(0, 3)
LEFT_ROT6D = slice(3, 9)
RIGHT_POS = slice(9, 12)
RIGHT_ROT6D = slice(12, 18)
LOOK_AT = slice(18, 21)
LEFT_WIDTH = 21
RIGHT_WIDTH = 22
WIDTHS = slice(21, 23)

FIELDS: dict[str, slice] = {
    "left_pos": LEFT_POS,
    "left_rot6d": LEFT_ROT6D,
    "right_pos": RIGHT_POS,
    "right_rot6d": RIGHT_ROT6D,
    "look_at": LOOK_AT,
    "widths": WIDTHS,
}


def pack(T_left: np.ndarray, T_right: np.ndarray, look_at: np.ndarray, widths: np.ndarray) -> np.ndarray:
    """Actions (..., 23) from TCP poses (..., 4, 4), look-at points (..., 3) and widths (..., 2)."""
    T_left = np.asarray(T_left, dtype=np.float64)
    lead = T_left.shape[:-2]
    a = np.empty((*lead, ACTION_DIM))
    a[..., LEFT_POS] = T_left[..., :3, 3]
    a[..., LEFT_ROT6D] = rot6d_from_mat(T_left[..., :3, :3])
    a[..., RIGHT_POS] = np.asarray(T_right)[..., :3, 3]
    a[..., RIGHT_ROT6D] = rot6d_from_mat(np.asarray(T_right)[..., :3, :3])
    a[..., LOOK_AT] = look_at
    a[..., WIDTHS] = widths
    return a


def unpack(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of ``pack``: (T_left, T_right, look_at, widths); rotations re-orthonormalised."""
    a = np.asarray(a, dtype=np.float64)
    if a.shape[-1] != ACTION_DIM:
        raise ValueError(f"action rows must have {ACTION_DIM} values, got {a.shape}")

    def _T(pos: slice, rot: slice) -> np.ndarray:
        R = mat_from_rot6d(a[..., rot])
        T = np.zeros((*a.shape[:-1], 4, 4))
        T[..., :3, :3] = R
        T[..., :3, 3] = a[..., pos]
        T[..., 3, 3] = 1.0
        return T

    return _T(LEFT_POS, LEFT_ROT6D), _T(RIGHT_POS, RIGHT_ROT6D), a[..., LOOK_AT].copy(), a[..., WIDTHS].copy()


__all__ = [
    "ACTION_DIM",
    "FIELDS",
    "LEFT_POS",
    "LEFT_ROT6D",
    "LEFT_WIDTH",
    "LOOK_AT",
    "RIGHT_POS",
    "RIGHT_ROT6D",
    "RIGHT_WIDTH",
    "WIDTHS",
    "make_T",
    "pack",
    "unpack",
]
