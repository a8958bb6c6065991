"""Camera-to-link extrinsics (hand-eye) from board poses and link poses of the robot's forward kinematics.

Two setups (``CameraMount.method``):

- ``static_board``: the board stays fixed relative to the robot base while the link carrying the camera moves
  (head: neck and torso; wrist: the arm). ``AX = XB`` with A = ``T_base_link``, B = ``T_camera_board``,
  X = ``T_link_camera`` (``cv2.calibrateHandEye``). Residual: the spread of the implied board pose in the base.
- ``board_on_link``: the board is held by another link (e.g. a gripper in front of the head camera).
  ``T_camera_board = X^-1 T_link_other Y`` with Y the board on the other link (``cv2.calibrateRobotWorldHandEye``).
  Residual: predicted vs measured board pose in the camera.

Residuals are RMS over the views: rotation in degrees, translation in millimetres.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from calibration.intrinsics import CalibrationError
from common.geometry import T_inv, T_to_pose7, make_T, rotation_angle


@dataclass(frozen=True)
class HandEyeResult:
    T_link_camera: np.ndarray  # 4x4
    T_other: np.ndarray  # static_board: T_base_board; board_on_link: T_board_in_other_link
    rot_rms_deg: float
    trans_rms_mm: float
    views: int

    def pose7(self) -> list[float]:
        return [float(x) for x in T_to_pose7(self.T_link_camera)]


def _split(Ts: Sequence[np.ndarray]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    return [T[:3, :3] for T in Ts], [T[:3, 3].reshape(3, 1) for T in Ts]


def _mean_pose(Ts: Sequence[np.ndarray]) -> np.ndarray:
    """Chordal mean rotation (SVD projection of the summed matrices) and mean translation."""
    U, _, Vt = np.linalg.svd(sum(T[:3, :3] for T in Ts))
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    return make_T(R, np.mean([T[:3, 3] for T in Ts], axis=0))


def _rms(errs: Sequence[np.ndarray]) -> tuple[float, float]:
    rot = [np.degrees(rotation_angle(E[:3, :3])) for E in errs]
    tr = [1e3 * np.linalg.norm(E[:3, 3]) for E in errs]
    return float(np.sqrt(np.mean(np.square(rot)))), float(np.sqrt(np.mean(np.square(tr))))


def _check_motion(T_link: Sequence[np.ndarray]) -> None:
    if len(T_link) < 3:
        raise CalibrationError(f"hand-eye needs >= 3 views, got {len(T_link)}")
    spread = max(np.degrees(rotation_angle(T_inv(T_link[0])[:3, :3] @ T[:3, :3])) for T in T_link)
    if spread < 5.0:
        raise CalibrationError(
            f"hand-eye: the camera link rotated at most {spread:.1f} deg between views; move it through >= 5 deg "
            "about at least two different axes"
        )


def static_board(T_base_link: Sequence[np.ndarray], T_camera_board: Sequence[np.ndarray]) -> HandEyeResult:
    """Camera on a moving link, board fixed to the base."""
    if len(T_base_link) != len(T_camera_board):
        raise CalibrationError("hand-eye: one link pose per board pose")
    _check_motion(T_base_link)
    Ra, ta = _split(T_base_link)
    Rb, tb = _split(T_camera_board)
    R, t = cv2.calibrateHandEye(Ra, ta, Rb, tb, method=cv2.CALIB_HAND_EYE_PARK)
    X = make_T(R, t.reshape(3))
    boards = [A @ X @ B for A, B in zip(T_base_link, T_camera_board, strict=True)]
    T_base_board = _mean_pose(boards)
    rot, tr = _rms([T_inv(T_base_board) @ b for b in boards])
    return HandEyeResult(X, T_base_board, rot, tr, len(boards))


def board_on_link(
    T_base_link: Sequence[np.ndarray], T_base_holder: Sequence[np.ndarray], T_camera_board: Sequence[np.ndarray]
) -> HandEyeResult:
    """Camera on ``link``, board held by ``holder`` (both poses from forward kinematics)."""
    n = len(T_camera_board)
    if not len(T_base_link) == len(T_base_holder) == n:
        raise CalibrationError("hand-eye: one pose of each link per board pose")
    rel = [T_inv(A) @ H for A, H in zip(T_base_link, T_base_holder, strict=True)]  # holder in the camera link
    _check_motion(rel)
    # OpenCV: cTw wTb = cTg gTb with w = board, b = holder link, g = camera link.
    Rw, tw = _split(T_camera_board)
    Rb, tb = _split(rel)  # gTb: a point in the holder frame -> the camera link frame
    R_b2w, t_b2w, R_g2c, t_g2c = cv2.calibrateRobotWorldHandEye(Rw, tw, Rb, tb)
    wTb = make_T(R_b2w, t_b2w.reshape(3))  # holder -> board
    cTg = make_T(R_g2c, t_g2c.reshape(3))  # camera link -> camera
    pred = [cTg @ M @ T_inv(wTb) for M in rel]
    rot, tr = _rms([T_inv(p) @ m for p, m in zip(pred, T_camera_board, strict=True)])
    return HandEyeResult(T_inv(cTg), T_inv(wTb), rot, tr, n)
