"""A robot camera calibration file whose wrist cameras see what the simulated phones saw: for evaluating, in the
robot sim, a policy trained on simulated human demonstrations (``python -m tools.demos --robot-calibration F``,
then ``make eval ... EVAL_ARGS="--set sim:calibration=F ..."``).

- wrists: each wrist camera's optical frame at the phone main camera's pose relative to the TCP
  (``GripperRig.T_P_I``: 11.7 cm toward the phone side, 18.8 cm back from the fingertips, 15 deg toward them),
  in the last arm link (the TCP is the link's axes moved to the fingertips, ``common.robot_model``);
- views: the policy's training views (``common.calibration.TRAINING_VIEWS``: the iPhone main camera's 4:3 frame,
  72.8 deg wide, letterboxed to 224^2 for the wrists and 512^2 for the head);
- head: the nominal neck stereo pair of ``calibration.synthetic_rig`` (the robot's own head is the embodiment
  gap the policy's 3D head tokens and look-at point are meant to bridge, so it is not made to look like a cap).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calibration.synthetic_rig import synthetic_calibration
from common.calibration import CalibrationFile, CameraMount, save_calibration
from common.geometry import T_to_pose7, make_T
from common.robot_model import SDK_NAMES, NameMap
from hommi.data import conventions as cv
from simhuman.rig import GripperRig


def T_link_wrist_camera(rig: GripperRig, names: NameMap = SDK_NAMES) -> np.ndarray:
    """The phone main camera's OpenCV optical frame in the robot's last arm link."""
    T_link_P = make_T(np.eye(3), np.array(names.tcp_offset))
    return T_link_P @ cv.arkit_camera_to_opencv(rig.T_P_I())


def phone_matched_calibration(rig: GripperRig | None = None, robot_id: str = "rby1") -> CalibrationFile:
    rig = rig or GripperRig()
    cal = synthetic_calibration(robot_id=robot_id)
    pose = [float(x) for x in T_to_pose7(T_link_wrist_camera(rig))]
    mounts = dict(cal.mounts)
    for cam, link in (("wrist_left", SDK_NAMES.left_ee_body), ("wrist_right", SDK_NAMES.right_ee_body)):
        mounts[cam] = CameraMount(link=link, T_link_camera=pose, method="nominal")
    return cal.model_copy(
        update={
            "mounts": mounts,
            "notes": f"wrist cameras at the simulated phones' main cameras ({rig.mount} mount), training views; "
            "head: calibration.synthetic_rig (simhuman.robot_views)",
        }
    )


def write(path: str | Path, rig: GripperRig | None = None) -> Path:
    """Write the file (nominal values, not a fit: the quality limits, which judge fits, are not checked)."""
    return save_calibration(phone_matched_calibration(rig), path, check=False)


__all__ = ["T_link_wrist_camera", "phone_matched_calibration", "write"]
