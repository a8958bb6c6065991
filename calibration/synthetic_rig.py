"""A plausible RB-Y1 camera rig with known geometry, for tests, benchmarks and a first sim calibration file.

Head: two wide-angle pinhole cameras (FLIR BFS-PGE-23S3C: 1920x1200) 0.10 m apart on the neck-tilt link,
slightly toed in; wrists: fisheye cameras (1280x720) on the last arm links looking along the fingers.
Numbers are nominal (CAD-like), not a measurement; ``scale`` shrinks the resolutions for fast tests.
"""

from __future__ import annotations

import numpy as np

from calibration.synthetic import rot_xyz
from common.calibration import (
    TRAINING_VIEWS,
    CalibrationFile,
    CameraIntrinsics,
    CameraMount,
    CameraTiming,
    OutputStream,
    StereoPairCalibration,
)
from common.geometry import T_to_pose7, make_T
from common.robot_model import (
    HEAD_CAMERA_PITCH_DEG,
    HEAD_CAMERA_POS,
    SDK_NAMES,
    WRIST_CAMERA_PITCH_DEG,
    WRIST_CAMERA_POS,
)

#: link frame (x forward, y left, z up) -> OpenCV optical frame (x right, y down, z forward)
R_LINK_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
HEAD_BASELINE_M = 0.10


def head_camera(scale: float = 1.0) -> CameraIntrinsics:
    w, h = round(1920 * scale), round(1200 * scale)
    f = 0.5 * w / np.tan(np.radians(45.0))  # 90 deg horizontal field of view
    return CameraIntrinsics(
        model="pinhole",
        width=w,
        height=h,
        fx=f,
        fy=f * 1.0005,
        cx=(w - 1) / 2 + 3.1 * scale,
        cy=(h - 1) / 2 - 2.4 * scale,
        dist=[-0.12, 0.03, 0.0004, -0.0003, 0.0],
        timing=CameraTiming(stamp="device", latency_ms=-2.5),
    )


def wrist_camera(scale: float = 1.0) -> CameraIntrinsics:
    w, h = round(1280 * scale), round(720 * scale)
    f = 560.0 * scale  # equidistant: the image corners are 75 deg off axis
    return CameraIntrinsics(
        model="fisheye",
        width=w,
        height=h,
        fx=f,
        fy=f,
        cx=(w - 1) / 2 - 1.7 * scale,
        cy=(h - 1) / 2 + 2.2 * scale,
        dist=[0.02, -0.01, 0.002, -0.0005],
        timing=CameraTiming(stamp="receive", latency_ms=35.0),
    )


def T_head_left() -> np.ndarray:
    """Left head camera in the neck-tilt link at the model's nominal position and pitch
    (``common.robot_model.HEAD_CAMERA_POS``/``HEAD_CAMERA_PITCH_DEG``)."""
    return make_T(R_LINK_OPTICAL @ rot_xyz((-HEAD_CAMERA_PITCH_DEG, 0.0, 0.0)), np.array(HEAD_CAMERA_POS))


def T_left_right() -> np.ndarray:
    """Right head camera in the left camera frame: the baseline along +x, 0.4 deg toe-in, a small roll."""
    return make_T(rot_xyz((0.1, -0.4, 0.15)), np.array([HEAD_BASELINE_M, 0.0008, -0.0005]))


def T_wrist() -> np.ndarray:
    """Wrist camera in the last arm link at the model's nominal mount (``common.robot_model.WRIST_CAMERA_POS``),
    looking along the fingers (-z), tilted ``WRIST_CAMERA_PITCH_DEG`` toward them."""
    R = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]]) @ rot_xyz((-WRIST_CAMERA_PITCH_DEG, 0.0, 0.0))
    return make_T(R, np.array(WRIST_CAMERA_POS))


def synthetic_calibration(scale: float = 1.0, robot_id: str = "rby1") -> CalibrationFile:
    names = SDK_NAMES
    head = head_camera(scale)

    def pose(T: np.ndarray) -> list[float]:
        return [float(x) for x in T_to_pose7(T)]

    return CalibrationFile(
        robot_id=robot_id,
        cameras={
            "head_left": head,
            "head_right": head,
            "wrist_left": wrist_camera(scale),
            "wrist_right": wrist_camera(scale),
        },
        stereo={"head": StereoPairCalibration(left="head_left", right="head_right", T_left_right=pose(T_left_right()))},
        mounts={
            "head_left": CameraMount(link=names.head_body, T_link_camera=pose(T_head_left()), method="nominal"),
            "wrist_left": CameraMount(link=names.left_ee_body, T_link_camera=pose(T_wrist()), method="nominal"),
            "wrist_right": CameraMount(link=names.right_ee_body, T_link_camera=pose(T_wrist()), method="nominal"),
        },
        outputs={
            "head": OutputStream(stereo="head", view=TRAINING_VIEWS["head"]),
            "wrist_left": OutputStream(camera="wrist_left", view=TRAINING_VIEWS["wrist_left"]),
            "wrist_right": OutputStream(camera="wrist_right", view=TRAINING_VIEWS["wrist_right"]),
        },
        notes="synthetic nominal rig (calibration.synthetic_rig), not a measurement",
    )
