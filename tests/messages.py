"""Valid example messages of every type (for round-trip, fuzz and replay tests)."""

from __future__ import annotations

import numpy as np

from common.robot_model import COMMAND_JOINTS
from common.schemas import (
    ActionChunk,
    CameraFrame,
    Clock,
    ClockAck,
    Health,
    Intrinsics,
    Message,
    ObservationWindow,
    PolicyMeta,
    RobotCommand,
    RobotState,
    SceneObjects,
    SceneSnapshot,
    SceneStatus,
    SimReset,
    StreamHealth,
    WbcTarget,
)

POSE = np.array([0.1, -0.2, 0.3, 1.0, 0.0, 0.0, 0.0])


def examples() -> dict[str, Message]:
    rng = np.random.default_rng(0)
    K = Intrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=4.0, cy=3.0)
    n = len(COMMAND_JOINTS)
    a = np.zeros((4, 23))
    a[:, 3] = a[:, 7] = a[:, 12] = a[:, 16] = 1.0  # identity rot6d columns
    return {
        "CameraFrame": CameraFrame(
            camera_id="head",
            seq=3,
            capture_ns=10,
            receive_ns=12,
            encoding="rgb8",
            intrinsics=K,
            T_base_camera=POSE,
            data=rng.integers(0, 255, (6, 8, 3), dtype=np.uint8),
        ),
        "CameraFrameDepth": CameraFrame(
            camera_id="head",
            seq=3,
            capture_ns=10,
            receive_ns=12,
            encoding="depth32f",
            intrinsics=K,
            T_base_camera=POSE,
            data=rng.random((6, 8), dtype=np.float32),
        ),
        "CameraFramePointmap": CameraFrame(
            camera_id="head",
            seq=3,
            capture_ns=10,
            receive_ns=12,
            encoding="xyz32f",
            intrinsics=K,
            T_base_camera=POSE,
            data=rng.random((6, 8, 3), dtype=np.float32),
        ),
        "RobotState": RobotState(
            seq=1,
            capture_ns=5,
            joint_names=COMMAND_JOINTS,
            q=rng.random(n),
            dq=rng.random(n),
            base_pose=POSE,
            base_velocity=np.zeros(3),
            ee_left=POSE,
            ee_right=POSE,
            head_pose=POSE,
            gripper_widths=[0.05, 0.06],
        ),
        "ObservationWindow": ObservationWindow(
            client_id="bridge",
            request_id=7,
            anchor_ns=150,
            deadline_ns=900,
            dt_ns=50,
            timestamps_ns=np.array([100, 150]),
            rgb={"head": np.zeros((2, 6, 8, 3), np.uint8)},
            pointmaps={"head": np.ones((2, 2, 2, 3), np.float32)},
            T_odom_camera={"head": np.stack([POSE, POSE])},
            capture_ns={"head": np.array([100, 150])},
            ee_left=np.stack([POSE, POSE]),
            ee_right=np.stack([POSE, POSE]),
            gripper_widths=np.zeros((2, 2)),
            base_pose=np.stack([POSE, POSE]),
            head_pose=np.stack([POSE, POSE]),
        ),
        "ActionChunk": ActionChunk(
            client_id="bridge",
            request_id=7,
            model_id="m",
            anchor_ns=150,
            dt_ns=50,
            actions=a,
            timings_ms={"infer_ms": 1.5},
        ),
        "PolicyMeta": PolicyMeta(
            model_id="m",
            backend="scripted",
            dt_ns=50,
            obs_steps=2,
            action_horizon=32,
            obs_spec={"rgb/head": [512, 512, 3]},
        ),
        "WbcTarget": WbcTarget(
            seq=1,
            start_ns=0,
            duration_ns=100,
            ee_left=POSE,
            ee_right=POSE,
            look_at=[1, 0, 1],
            gripper_widths=[0.01, 0.02],
        ),
        "RobotCommand": RobotCommand(
            seq=2,
            stamp_ns=3,
            joint_names=COMMAND_JOINTS,
            q=np.zeros(n),
            dq=np.zeros(n),
            base_velocity=[0.1, 0, 0],
            gripper_widths=[0.0, 0.0],
        ),
        "Clock": Clock(t_ns=10, step=1, seqs={"a/b": 3}),
        "ClockAck": ClockAck(service="wbc", t_ns=10, step=1),
        "Health": Health(
            service="wbc",
            state="ready",
            uptime_s=1.0,
            t_ns=1,
            streams={"s": StreamHealth(received=1)},
            counters={"x": 1},
            metrics={"m": 0.5},
        ),
        "SceneStatus": SceneStatus(scene="laundry", seed=0, t_ns=1, success=False, detail={"d": 1.0}),
        "SceneObjects": scene_objects(),
        "SimReset": SimReset(episode=1, seed=3),
    }


def scene_objects(capture_ns: int = 1, episode: int = 0) -> SceneObjects:
    snap = SceneSnapshot(poses={"cloth": POSE, "robot_base": POSE}, joints={"mat_fold": 3.1}, speeds={"cloth": 0.0})
    return SceneObjects(
        seq=0,
        capture_ns=capture_ns,
        scene="laundry",
        seed=2,
        episode=episode,
        episode_start_ns=0,
        state=snap,
        initial=snap,
        success=False,
        detail={"cloth_bin_dx": 0.5},
        collisions=0,
        collision_steps=0,
        furniture_contact=False,
        object_contact=True,
    )
