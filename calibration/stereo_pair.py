"""Stereo extrinsics of two calibrated cameras from simultaneous ChArUco views.

Both cameras' corners are first undistorted to normalised coordinates with their own model, so one
``cv2.stereoCalibrate`` (identity K, no distortion, intrinsics fixed) serves pinhole and fisheye pairs alike;
its RMS is converted back to pixels with the cameras' mean focal length.
"""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from calibration.board import Detection
from calibration.intrinsics import CalibrationError, normalized_points
from common.calibration import BoardSpec, CameraIntrinsics, StereoPairCalibration
from common.geometry import T_inv, T_to_pose7, make_T


def calibrate_pair(
    left: CameraIntrinsics,
    right: CameraIntrinsics,
    views: Sequence[tuple[Detection, Detection]],
    spec: BoardSpec,
    names: tuple[str, str] = ("left", "right"),
) -> StereoPairCalibration:
    """``views``: (left detection, right detection) of the same board pose; corners seen by both are used."""
    obj, il, ir = [], [], []
    for dl, dr in views:
        common_ids, a, b = np.intersect1d(dl.ids, dr.ids, return_indices=True)
        if common_ids.shape[0] < 6:
            continue
        obj.append(Detection(common_ids, dl.pixels[a]).object_points(spec).astype(np.float32))
        il.append(normalized_points(left, dl.pixels[a]).astype(np.float32))
        ir.append(normalized_points(right, dr.pixels[b]).astype(np.float32))
    if len(obj) < 3:
        raise CalibrationError(f"stereo {names[0]}/{names[1]} needs >= 3 shared views, got {len(obj)}")
    eye, zero = np.eye(3), np.zeros(5)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)
    rms, *_, R, T, _E, _F = cv2.stereoCalibrate(
        obj, il, ir, eye, zero, eye, zero, (left.width, left.height), flags=cv2.CALIB_FIX_INTRINSIC, criteria=crit
    )
    T_right_left = make_T(R, T.reshape(3))  # p_right = R p_left + T
    f = 0.25 * (left.fx + left.fy + right.fx + right.fy)
    return StereoPairCalibration(
        left=names[0],
        right=names[1],
        T_left_right=T_to_pose7(T_inv(T_right_left)).tolist(),
        rms_px=float(rms) * f,
        views=len(obj),
    )
