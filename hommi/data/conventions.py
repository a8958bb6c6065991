"""Frame conventions between the datasets' sources and this robot (numpy; one place for each fact).

- **TCP axes.** This robot's TCP frame (``common.robot_model``: the TCP site on the last arm link, approach
  = -z, the arm on +z) is the convention of every stored ``Episode``. The UMI / iPhUMI / HoMMI-authors TCP has
  z forward (approach), x right, y down. The authors' RB-Y1 controller maps its link frame to that TCP with
  ``TCP = link @ M``, ``M_left = Rx(pi)``, ``M_right = Ry(pi)`` (zerenluo123/rby1-wbc ``frame_transforms.py``,
  notes-data.md section 4), so ``T_ours = T_umi @ M^-1`` with the same rotations (both are self-inverse).
  Derived from their code, not measured on a robot: check it with a real-robot recording before trusting the
  finger-axis (x / y) orientation.
- **Head.** The stored head pose is the head camera's OpenCV optical frame (x right, y down, z forward), as
  the authors' ``gripper_head_eef`` and the wire's ``T_odom_camera['head']``. The wire's ``head_pose`` is the
  neck-tilt link (x forward, z up); ``head_from_camera`` gives a link-like frame at the camera centre for
  sources that have no link (human demos): x = the optical axis, z = up in the image (-y).
"""

from __future__ import annotations

import numpy as np

#: Rotation (3x3) with ``R_ours = R_umi @ UMI_TO_ROBOT_TCP[side]``.
UMI_TO_ROBOT_TCP: dict[str, np.ndarray] = {
    "left": np.diag([1.0, -1.0, -1.0]),  # Rx(pi)
    "right": np.diag([-1.0, 1.0, -1.0]),  # Ry(pi)
}

#: Columns: the head link's axes in the camera optical frame (link x = optical z, y = -optical x, z = -optical y).
R_CAMERA_HEAD_LINK = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])


def _right_multiply(T: np.ndarray, R: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    out = T.copy()
    out[..., :3, :3] = T[..., :3, :3] @ R
    return out


def umi_tcp_to_robot(T_world_umi_tcp: np.ndarray, side: str) -> np.ndarray:
    """(..., 4, 4) UMI-convention TCP poses -> this robot's TCP convention (same origin)."""
    if side not in UMI_TO_ROBOT_TCP:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return _right_multiply(T_world_umi_tcp, UMI_TO_ROBOT_TCP[side])


def robot_tcp_to_umi(T_world_tcp: np.ndarray, side: str) -> np.ndarray:
    """Inverse of ``umi_tcp_to_robot``."""
    if side not in UMI_TO_ROBOT_TCP:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")
    return _right_multiply(T_world_tcp, UMI_TO_ROBOT_TCP[side].T)


def head_from_camera(T_world_camera: np.ndarray) -> np.ndarray:
    """(..., 4, 4) head-camera optical frames -> link-like head frames (x forward, z up) at the camera."""
    return _right_multiply(T_world_camera, R_CAMERA_HEAD_LINK)


__all__ = ["R_CAMERA_HEAD_LINK", "UMI_TO_ROBOT_TCP", "head_from_camera", "robot_tcp_to_umi", "umi_tcp_to_robot"]
