"""Look-at points for the wire when the model does not predict one (numpy, odometry frame).

The wire's look-at point is a gaze target: the WBC turns the head so that it looks at it from where it is
(``common.geometry.look_at_rotation``). A point on the current viewing ray therefore keeps the gaze; its
distance only matters through the small offset between the frame the WBC rotates and the camera.
"""

from __future__ import annotations

import numpy as np

from hommi.config import GazeConfig


def _unit(v: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    return a / np.linalg.norm(a)


def point_ahead(T_odom_frame: np.ndarray, forward_axis: np.ndarray, distance_m: float) -> np.ndarray:
    """Points (..., 3) ``distance_m`` along ``forward_axis`` (in the frame) of poses (..., 4, 4)."""
    T = np.asarray(T_odom_frame, dtype=np.float64)
    return T[..., :3, 3] + distance_m * (T[..., :3, :3] @ _unit(forward_axis))


def held_gaze(
    T_odom_head: np.ndarray, T_odom_head_camera: np.ndarray | None, gaze: GazeConfig
) -> tuple[np.ndarray, str]:
    """The look-at point (3,) that keeps the latest gaze, and which frame it came from.

    ``T_odom_head`` / ``T_odom_head_camera``: (T, 4, 4) head_pose / head camera poses (camera may be None).
    """
    if gaze.prefer_head_camera and T_odom_head_camera is not None:
        return point_ahead(T_odom_head_camera[-1], np.array([0.0, 0.0, 1.0]), gaze.hold_distance_m), "head_camera"
    return point_ahead(T_odom_head[-1], np.asarray(gaze.head_forward_axis), gaze.hold_distance_m), "head_pose"


def look_at_from_head_poses(T_odom_head: np.ndarray, gaze: GazeConfig) -> np.ndarray:
    """Look-at points (T, 3) for predicted 6-DoF head poses (T, 4, 4): along each pose's forward axis."""
    return point_ahead(T_odom_head, np.asarray(gaze.head_forward_axis), gaze.hold_distance_m)


__all__ = ["held_gaze", "look_at_from_head_poses", "point_ahead"]
