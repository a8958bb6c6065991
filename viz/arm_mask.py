"""The policy's arm mask, applied to the viewer's head points (the rule is the policy's, never a copy of it).

The HoMMI policy drops head points more than ``arm_mask_margin_m`` behind either gripper before they become
tokens (``hommi.representation.head_points.arm_keep_mask``, defaults of ``hommi.config.HeadConfig``: the authors'
0.13 m margin along the TCP's approach axis). The viewer marks the same points so a person sees what the policy
ignores.
"""

from __future__ import annotations

import numpy as np

from hommi.config import HeadConfig
from hommi.representation.head_points import arm_keep_mask

_HEAD = HeadConfig()
#: The robot TCP's approach axis (the policy's ``gripper_forward_axis``; ``common.robot_model.TCP_APPROACH_AXIS``).
ROBOT_FORWARD_AXIS = np.asarray(_HEAD.gripper_forward_axis, dtype=np.float64)
MARGIN_M = float(_HEAD.arm_mask_margin_m)


def arm_points(
    points_odom: np.ndarray,
    T_odom_left: np.ndarray,
    T_odom_right: np.ndarray,
    forward_axis: np.ndarray = ROBOT_FORWARD_AXIS,
    margin_m: float = MARGIN_M,
) -> np.ndarray:
    """(N,) True where a point (N, 3, odometry) is masked as arm/body by the policy's rule."""
    pts = np.asarray(points_odom, dtype=np.float64)
    return ~arm_keep_mask(pts, T_odom_left, T_odom_right, forward_axis, margin_m=margin_m)
