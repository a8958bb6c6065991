"""A small, analytically known scene for drawing tests.

The base sits at ``(x, 0, 0)`` facing +x. The head camera is 1.5 m up looking along +x (OpenCV: z forward, x to
the robot's right, y down). Both grippers sit 0.5 m ahead of the base at table height with their approach axis
(the TCP's -z, ``common.robot_model.TCP_APPROACH_AXIS``) pointing forward, so every head point nearer than
0.5 m minus the policy's margin (along x) is behind them: the arm mask drops exactly those.
"""

from __future__ import annotations

import numpy as np

from common.geometry import mat_to_quat
from common.robot_model import COMMAND_JOINTS
from common.schemas import CameraFrame, Intrinsics, RobotState

MS = 1_000_000
#: camera axes in the base frame: x_cam = -y_base, y_cam = -z_base, z_cam = +x_base
R_BASE_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: TCP axes in the base frame: approach (-z_tcp) = +x_base, so z_tcp = -x_base
R_BASE_TCP = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
CAM_HEIGHT = 1.5
GRIPPER_X = 0.5


def pose(p: np.ndarray | list[float], R: np.ndarray) -> np.ndarray:
    return np.concatenate([np.asarray(p, dtype=np.float64), mat_to_quat(R)])


def state(t_ns: int, base_x: float = 0.0, seq: int = 0, widths: tuple[float, float] = (0.05, 0.07)) -> RobotState:
    n = len(COMMAND_JOINTS)
    return RobotState(
        seq=seq,
        capture_ns=t_ns,
        joint_names=COMMAND_JOINTS,
        q=np.zeros(n),
        dq=np.zeros(n),
        base_pose=pose([base_x, 0.0, 0.0], np.eye(3)),
        base_velocity=np.zeros(3),
        ee_left=pose([base_x + GRIPPER_X, 0.2, 0.9], R_BASE_TCP),
        ee_right=pose([base_x + GRIPPER_X, -0.2, 0.9], R_BASE_TCP),
        head_pose=pose([base_x, 0.0, CAM_HEIGHT], np.eye(3)),
        gripper_widths=np.array(widths),
    )


def intrinsics(w: int = 32, h: int = 32) -> Intrinsics:
    return Intrinsics(width=w, height=h, fx=16.0, fy=16.0, cx=w / 2, cy=h / 2)


def head_frames(t_ns: int, depths: np.ndarray | None = None, seq: int = 0) -> tuple[CameraFrame, CameraFrame]:
    """(rgb, pointmap) of the head camera: a 32x32 pointmap whose depth grows from 0.2 m (left columns) to 1.0 m
    (right columns); the RGB is red where depth < 0.5 m and green beyond."""
    K = intrinsics()
    h, w = K.height, K.width
    z = np.repeat(np.linspace(0.2, 1.0, w)[None, :], h, axis=0) if depths is None else depths
    u = np.arange(w)[None, :] + 0.5
    v = np.arange(h)[:, None] + 0.5
    pm = np.stack([(u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z, z], axis=-1).astype(np.float32)
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 0] = np.where(z < GRIPPER_X, 255, 0)
    rgb[..., 1] = np.where(z < GRIPPER_X, 0, 255)
    T = pose([0.0, 0.0, CAM_HEIGHT], R_BASE_CAM)
    common = {"camera_id": "head", "seq": seq, "capture_ns": t_ns, "receive_ns": t_ns + 40 * MS, "intrinsics": K}
    return (
        CameraFrame(**common, encoding="rgb8", T_base_camera=T, data=rgb),
        CameraFrame(**common, encoding="xyz32f", T_base_camera=T, data=pm),
    )
