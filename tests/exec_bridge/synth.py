"""Synthetic, analytically known sensor streams and chunks for bridge tests."""

from __future__ import annotations

import numpy as np

from common import action_layout as al
from common.geometry import make_T, mat_to_quat, rot_z
from common.robot_model import COMMAND_JOINTS
from common.schemas import ActionChunk, CameraFrame, Intrinsics, PolicyMeta, RobotState

MS = 1_000_000
DT = 50 * MS


def pose_at(t_ns: int, offset: float = 0.0) -> np.ndarray:
    """A TCP moving at 1 m/s along x and turning at 1 rad/s about z (so interpolation is checkable)."""
    t = t_ns / 1e9
    return np.concatenate([[t + offset, offset, 1.0], mat_to_quat(rot_z(t))])


def state_at(t_ns: int, seq: int) -> RobotState:
    n = len(COMMAND_JOINTS)
    return RobotState(
        seq=seq,
        capture_ns=t_ns,
        joint_names=COMMAND_JOINTS,
        q=np.zeros(n),
        dq=np.zeros(n),
        base_pose=np.concatenate([[t_ns / 1e9, 0.0, 0.0], [1, 0, 0, 0]]),
        base_velocity=np.zeros(3),
        ee_left=pose_at(t_ns, 0.0),
        ee_right=pose_at(t_ns, 0.5),
        head_pose=np.array([0, 0, 1.5, 1, 0, 0, 0.0]),
        gripper_widths=np.array([t_ns / 1e9, 2 * t_ns / 1e9]),
    )


def frame_at(
    cam: str, kind: str, capture_ns: int, latency_ns: int, seq: int, hw: tuple[int, int] = (16, 16)
) -> CameraFrame:
    h, w = hw
    K = Intrinsics(width=w, height=h, fx=10.0, fy=10.0, cx=w / 2, cy=h / 2)
    if kind == "rgb":
        data = np.full((h, w, 3), seq % 256, np.uint8)
        enc = "rgb8"
    else:
        data = np.zeros((h, w, 3), np.float32)
        data[..., 2] = 1.0 + seq  # a plane whose depth encodes the frame number
        enc = "xyz32f"
    return CameraFrame(
        camera_id=cam,
        seq=seq,
        capture_ns=capture_ns,
        receive_ns=capture_ns + latency_ns,
        encoding=enc,
        intrinsics=K,
        T_base_camera=np.array([0.1, 0, 1.2, 1, 0, 0, 0.0]),
        data=data,
    )


def meta(obs_spec: dict[str, list[int]] | None = None, horizon: int = 32) -> PolicyMeta:
    spec = obs_spec or {"rgb/head": [16, 16, 3], "pointmap/head": [4, 4, 3]}
    return PolicyMeta(
        model_id="synthetic",
        backend="test",
        dt_ns=DT,
        obs_steps=2,
        action_horizon=horizon,
        obs_spec=spec | {"obs_dt_ns": [DT]},
        ready=True,
    )


def actions_line(times_ns: np.ndarray, x0: float = 0.0) -> np.ndarray:
    """Actions whose left TCP x equals the action time in seconds + x0 (identity rotations)."""
    n = len(times_ns)
    T = np.repeat(make_T(np.eye(3), np.zeros(3))[None], n, axis=0)
    T[:, 0, 3] = times_ns / 1e9 + x0
    return al.pack(T, T, np.tile([2.0, 0.0, 1.0], (n, 1)), np.full((n, 2), 0.05))


def chunk(request_id: int, anchor_ns: int, horizon: int = 32, x0: float = 0.0, client: str = "bridge") -> ActionChunk:
    times = anchor_ns + DT * np.arange(1, horizon + 1, dtype=np.int64)
    return ActionChunk(
        client_id=client,
        request_id=request_id,
        model_id="synthetic",
        anchor_ns=anchor_ns,
        dt_ns=DT,
        actions=actions_line(times, x0),
    )
