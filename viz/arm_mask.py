"""The policy's arm mask, applied to the viewer's head points (the rule is the policy's, never a copy of it).

The HoMMI policy drops head points behind either gripper before they become tokens (``arm_keep_mask``). The viewer
marks the same points so a person sees what the policy ignores. The rule lives in the policy's numpy-only
representation code; it is imported from there (``services/policy_server/hommi/head_points.py`` until the policy
becomes a top-level library, issue 11: then this import moves with it).
"""

from __future__ import annotations

import numpy as np

from common.robot_model import TCP_APPROACH_AXIS
from services.policy_server.hommi.head_points import arm_keep_mask

#: The robot TCP's approach axis (``common.robot_model``): the policy's ``gripper_forward_axis`` default.
ROBOT_FORWARD_AXIS = np.asarray(TCP_APPROACH_AXIS, dtype=np.float64)
#: The approach axis of the human-demonstration gripper frame (UMI/HoMMI datasets: TCP z forward).
DATASET_FORWARD_AXIS = np.array([0.0, 0.0, 1.0])


def arm_points(
    points_odom: np.ndarray,
    T_odom_left: np.ndarray,
    T_odom_right: np.ndarray,
    forward_axis: np.ndarray = ROBOT_FORWARD_AXIS,
) -> np.ndarray:
    """(N,) True where a point (N, 3, odometry) is masked as arm/body by the policy's rule."""
    return ~arm_keep_mask(np.asarray(points_odom, dtype=np.float64), T_odom_left, T_odom_right, forward_axis)
