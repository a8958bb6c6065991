"""Intrinsics from ChArUco detections: pinhole + OpenCV distortion (``cv2.calibrateCamera``) or fisheye
(``cv2.fisheye.calibrate``), with the reprojection RMS, the number of views and the image coverage; and board
poses in a calibrated camera (PnP), which stereo and hand-eye build on."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from calibration.board import Detection
from common.calibration import BoardSpec, CameraIntrinsics, CameraModel
from common.errors import HommiError
from common.geometry import make_T


class CalibrationError(HommiError):
    """A calibration step cannot be solved (too few views, degenerate geometry)."""


COVERAGE_GRID = (16, 12)


def coverage(dets: Sequence[Detection], width: int, height: int, grid: tuple[int, int] = COVERAGE_GRID) -> float:
    """Fraction of a ``grid`` of image cells that hold at least one detected corner."""
    gx, gy = grid
    hit = np.zeros((gy, gx), dtype=bool)
    for d in dets:
        ix = np.clip((d.pixels[:, 0] / width * gx).astype(int), 0, gx - 1)
        iy = np.clip((d.pixels[:, 1] / height * gy).astype(int), 0, gy - 1)
        hit[iy, ix] = True
    return float(hit.mean())


def calibrate_intrinsics(
    dets: Sequence[Detection], spec: BoardSpec, model: CameraModel, width: int, height: int
) -> CameraIntrinsics:
    """Fit one camera. Pinhole: k1 k2 p1 p2 k3. Fisheye: k1..k4 (skew fixed at 0)."""
    dets = [d for d in dets if len(d) >= 6]
    if len(dets) < 3:
        raise CalibrationError(f"{model} intrinsics need >= 3 views with >= 6 corners, got {len(dets)}")
    obj = [d.object_points(spec).astype(np.float64) for d in dets]
    img = [d.pixels.astype(np.float64) for d in dets]
    size = (width, height)
    f0 = 0.5 * width  # a 90 deg guess; both solvers start from an initial K
    K0 = np.array([[f0, 0.0, (width - 1) / 2], [0.0, f0, (height - 1) / 2], [0.0, 0.0, 1.0]])
    try:
        if model == "fisheye":
            flags = cv2.fisheye.CALIB_RECOMPUTE_EXTRINSIC | cv2.fisheye.CALIB_FIX_SKEW
            crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-9)
            rms, K, D, _, _ = cv2.fisheye.calibrate(
                [o.reshape(-1, 1, 3) for o in obj],
                [i.reshape(-1, 1, 2) for i in img],
                size,
                K0.copy(),
                np.zeros(4),
                flags=flags | cv2.fisheye.CALIB_USE_INTRINSIC_GUESS,
                criteria=crit,
            )
            dist = D.reshape(-1)[:4]
        else:
            rms, K, D, _, _ = cv2.calibrateCamera(
                [o.astype(np.float32) for o in obj],
                [i.astype(np.float32) for i in img],
                size,
                K0.copy(),
                np.zeros(5),
                flags=cv2.CALIB_USE_INTRINSIC_GUESS,
            )
            dist = D.reshape(-1)[:5]
    except cv2.error as e:
        raise CalibrationError(f"{model} calibration failed: {e}") from e
    return CameraIntrinsics(
        model=model,
        width=width,
        height=height,
        fx=float(K[0, 0]),
        fy=float(K[1, 1]),
        cx=float(K[0, 2]),
        cy=float(K[1, 2]),
        dist=[float(x) for x in dist],
        rms_px=float(rms),
        views=len(dets),
        coverage=coverage(dets, width, height),
    )


def normalized_points(cam: CameraIntrinsics, pixels: np.ndarray) -> np.ndarray:
    """(N, 2) pixels -> (N, 2) undistorted normalised image coordinates (x/z, y/z) with the camera's model."""
    p = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    if cam.model == "fisheye":
        n = cv2.fisheye.undistortPoints(p, cam.K(), cam.D(), criteria=crit)
    else:
        n = cv2.undistortPoints(p, cam.K(), cam.D(), R=None, P=None, criteria=crit)
    return n.reshape(-1, 2)


def board_pose(cam: CameraIntrinsics, det: Detection, spec: BoardSpec) -> np.ndarray:
    """4x4 pose of the board in the camera frame (``T_camera_board``) from one detection (planar PnP + LM)."""
    obj = det.object_points(spec)
    n = normalized_points(cam, det.pixels)
    eye, zero = np.eye(3), np.zeros(5)
    ok, rvec, tvec = cv2.solvePnP(obj, n, eye, zero, flags=cv2.SOLVEPNP_IPPE)
    if not ok:
        raise CalibrationError("board pose: PnP failed")
    rvec, tvec = cv2.solvePnPRefineLM(obj, n, eye, zero, rvec, tvec)
    return make_T(cv2.Rodrigues(rvec)[0], tvec.reshape(3))
