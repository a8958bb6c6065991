"""The robot sim, started as for evaluating a policy trained on simulated human demonstrations (left wrist rolled
to the human's upright hold, wrist cameras from ``simhuman.robot_views``), sees the fingers from where the phones
saw them."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common.geometry import pose7_to_T
from hommi.data import conventions as cv
from simhuman import generate as G
from simhuman.rig import GripperRig
from simhuman.robot_views import write

LEFT_WRIST_ROLLED = {"left_arm_6": 93.7 - 180.0}


def test_wrist_cameras_and_hands_match_the_phones(tmp_path: Path) -> None:
    from services.sim.config import CameraConfig, CamerasConfig, JointServoConfig, SimConfig
    from services.sim.plant import SimPlant

    path = write(tmp_path / "robot_phone_views.yaml")
    off = CameraConfig(enabled=False)
    cfg = SimConfig(
        scene="laundry",
        seed=0,
        calibration=str(path),
        cameras=CamerasConfig(head=off, wrist_left=CameraConfig(), wrist_right=CameraConfig()),
        joints=JointServoConfig(initial_posture="reach", initial_deg=LEFT_WRIST_ROLLED),
    )
    p = SimPlant(cfg)
    st = p.initial_state
    B = np.linalg.inv(pose7_to_T(st.pose("robot_base")))
    start = G.StartPosture()
    T_P_C = cv.arkit_camera_to_opencv(GripperRig().T_P_I())
    for side in ("left", "right"):
        T_tcp = pose7_to_T(st.pose(f"robot_tcp_{side}"))
        assert np.allclose((B @ T_tcp)[:3, :3], start.tcp(side)[:3, :3], atol=0.01), side  # held upright
        cam = p.model.camera(f"wrist_{side}").id
        T_cam = np.eye(4)
        T_cam[:3, :3] = p.data.cam_xmat[cam].reshape(3, 3) @ cv.R_ARKIT_CAM_OPENCV  # MuJoCo -> OpenCV axes
        T_cam[:3, 3] = p.data.cam_xpos[cam]
        rel = np.linalg.inv(T_tcp) @ T_cam
        assert np.linalg.norm(rel[:3, 3] - T_P_C[:3, 3]) < 0.002, (side, rel[:3, 3], T_P_C[:3, 3])
        assert np.allclose(rel[:3, :3], T_P_C[:3, :3], atol=0.01), side
