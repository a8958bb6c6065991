"""Human (iPhone / UMI) -> robot conventions: every frame change between an iPhUMI recording and this project's
dataset, as one named, tested transform each. The ingest (``hommi.data.ingest``), the simulated-human demo writer
and readers of the authors' replay buffers import them from here; nothing else defines them.

Frames (``T_a_b`` = pose of frame ``b`` in frame ``a``, 4x4, maps points in ``b`` to ``a``):

- **ARKit camera** ``I``: ``ARFrame.camera.transform`` of each phone's main camera, landscape with the port to the
  right: x right, y up, z toward the user (= OpenCV optical x diag(1, -1, -1)). The JSON stores ``T_W_I`` row-major.
- **ARKit world** ``W``: gravity aligned, **y up**, the host phone's origin (all phones share it).
- **Our world** ``O``: the same origin with **z up** (the robot's odometry convention, ``common.geometry.WORLD_UP``):
  ``x_O = -z_W`` (ARKit's initial viewing direction), ``y_O = -x_W``, ``z_O = y_W``. Only the axes change; the
  policy works in the left-gripper frame, so this choice affects nothing it sees except the world-up fallback of
  the look-at construction, which then is right.
- **Authors' TCP** ``H`` (UMI / iPhUMI / HoMMI datasets): between the fingertips, **z = approach** (away from the
  holder), x right (finger opening axis), y down. Given by a per-device *mount calibration* ``T_I_H``.
- **Our TCP** ``P`` (this robot, ``common.robot_model``): the last arm link's axes moved to the fingertips:
  x = finger opening axis, **approach = -z** (``TCP_APPROACH_AXIS``; the arm lies on +z), y toward the wrist camera
  (the sim mounts it on the link's +y, ``services/sim`` ``MountConfig.wrist_pos``; the phone sits above the fingers
  the same way). ``T_H_P = Rx(pi)``: x kept, y and z flipped, for both hands. (The authors' RB-Y1 controller
  uses ``Rx(pi)`` left and ``Ry(pi)`` right, zerenluo123/rby1-wbc ``frame_transforms.py``: there the right link's
  +y points away from the phone side. The two differ by a half turn about the approach axis, which only matters
  for which way up the wrist camera sees; ours follows this project's sim, where both wrist cameras sit on +y.
  A real-robot recording must confirm it before real-robot training.)
- **Head camera optical** ``C``: OpenCV (x right, y down, z forward) at the cap phone's main camera, no offset
  (the authors' ``gripper_head_eef``); pointmaps and look-at points are in this frame, like the robot's head
  camera (``T_odom_camera["head"]``).
- **Head link** ``L`` (``RobotState.head_pose``, the neck-tilt link): x forward, z up, y left. For a cap phone we set
  ``T_C_L`` = rotation only (the offset between a human's eyes and neck is not observable from one phone).

6D rotation and action order: this project uses the paper's **first two columns** of R and the action layout of
``common.action_layout`` ``[L pos, L rot6, R pos, R rot6, look-at, wL, wR]``; the authors' code uses the **first two
rows** and ``[look-at, L pos, L rot6, wL, R pos, R rot6, wR]`` (notes-data.md section 3/4). ``actions_to_authors``
and ``actions_from_authors`` convert both at once.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from common import action_layout
from common.geometry import mat_from_rot6d, rot6d_from_mat

F = np.ndarray

#: OpenCV optical frame in the ARKit camera frame (and back: it is its own inverse).
R_ARKIT_CAM_OPENCV = np.diag([1.0, -1.0, -1.0])

#: Our world (z up) from ARKit world (y up): v_O = R_O_W @ v_W.
R_O_W = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

#: Our TCP in the authors' TCP frame (a half turn about the finger axis x).
R_H_P = np.diag([1.0, -1.0, -1.0])

#: Head link (x forward, y left, z up) in the head camera optical frame (x right, y down, z forward).
R_C_L = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])

for _m in (R_ARKIT_CAM_OPENCV, R_O_W, R_H_P, R_C_L):
    _m.setflags(write=False)


def _T(R: F, p: F | None = None) -> F:
    T = np.eye(4)
    T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def _rx(deg: float) -> F:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


class MountCalibration(BaseModel):
    """Where a gripper's phone sits: ``T_I_H``, the authors' TCP in the phone's ARKit camera frame (metres).

    Per device and mount (iPhUMI keys it by gripper ID and ``deviceIdentifier``); the two published values differ
    (HoMMI fork: diag(1,-1,-1), (0, -0.083, -0.231); iPhUMI iPhone 15 Pro mount: Rx(15 deg) diag(1,-1,-1),
    (0, -0.06441, -0.211397)), so a recording must name the one its hardware used.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(description="label of this calibration (report, episode metadata)")
    T_I_H: list[list[float]] = Field(description="4x4 authors' TCP pose in the ARKit camera frame, row-major, m")
    artag_z_m: float = Field(
        default=0.098079,
        gt=0,
        description="nominal distance of the finger tags from the ultrawide camera along its optical axis (m); "
        "detections farther than tag_z_tolerance_m from it are outliers",
    )

    @field_validator("T_I_H")
    @classmethod
    def _rigid(cls, v: list[list[float]]) -> list[list[float]]:
        T = np.asarray(v, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise ValueError(f"T_I_H must be a finite 4x4 matrix, got shape {T.shape}")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or abs(np.linalg.det(R) - 1.0) > 1e-5:
            raise ValueError("T_I_H rotation is not a proper rotation matrix")
        if not np.allclose(T[3], [0, 0, 0, 1]):
            raise ValueError(f"T_I_H last row must be 0 0 0 1, got {T[3].tolist()}")
        return v

    def matrix(self) -> F:
        return np.asarray(self.T_I_H, dtype=np.float64)


#: The HoMMI fork's constant (``hdp/utils/gripper_util.py iphone_to_tcp_poses``, ``no_mount_rotation=True``).
MOUNT_HOMMI = MountCalibration(
    name="hommi_fork",
    T_I_H=_T(R_ARKIT_CAM_OPENCV, np.array([0.0, -0.083, -0.231])).tolist(),
    artag_z_m=0.11796,
)
#: iPhUMI's iPhone 15 Pro mount (``dp/calibration/gripper_calibration.yaml`` default / "iPhone16,1").
MOUNT_IPHUMI_15PRO = MountCalibration(
    name="iphumi_iphone15pro",
    T_I_H=[
        [1.0, 0.0, 0.0, 0.0],
        [0.0, -0.9659258, 0.25881904, -0.06441],
        [0.0, -0.25881904, -0.9659258, -0.211397],
        [0.0, 0.0, 0.0, 1.0],
    ],
    artag_z_m=0.098079,
)
MOUNTS: dict[str, MountCalibration] = {m.name: m for m in (MOUNT_HOMMI, MOUNT_IPHUMI_15PRO)}


# ----------------------------------------------------------------------------------------------- frames


def arkit_world_to_ours(T_W_X: F) -> F:
    """Poses (..., 4, 4) in the ARKit world (y up) -> our world (z up)."""
    T_W_X = np.asarray(T_W_X, dtype=np.float64)
    return _T(R_O_W) @ T_W_X


def ours_to_arkit_world(T_O_X: F) -> F:
    """Inverse of ``arkit_world_to_ours``."""
    return _T(R_O_W.T) @ np.asarray(T_O_X, dtype=np.float64)


def arkit_camera_to_opencv(T_X_I: F) -> F:
    """ARKit camera poses (..., 4, 4) -> the same camera's OpenCV optical frame (x right, y down, z forward)."""
    return np.asarray(T_X_I, dtype=np.float64) @ _T(R_ARKIT_CAM_OPENCV)


def phone_to_authors_tcp(T_X_I: F, mount: MountCalibration) -> F:
    """Gripper phone's ARKit camera poses -> the authors' TCP (z = approach): ``T_X_H = T_X_I @ T_I_H``."""
    return np.asarray(T_X_I, dtype=np.float64) @ mount.matrix()


def authors_tcp_to_ours(T_X_H: F) -> F:
    """The authors' TCP poses (z approach; what their datasets store) -> our TCP (approach -z)."""
    return np.asarray(T_X_H, dtype=np.float64) @ _T(R_H_P)


def ours_tcp_to_authors(T_X_P: F) -> F:
    """Inverse of ``authors_tcp_to_ours``."""
    return np.asarray(T_X_P, dtype=np.float64) @ _T(R_H_P.T)


def phone_to_tcp(T_X_I: F, mount: MountCalibration) -> F:
    """Gripper phone's ARKit camera poses -> our TCP: ``T_X_P = T_X_I @ T_I_H @ T_H_P``."""
    return authors_tcp_to_ours(phone_to_authors_tcp(T_X_I, mount))


def cap_phone_to_head_camera(T_X_I: F) -> F:
    """Cap phone's ARKit camera poses -> the head camera optical frame (the frame of its pointmaps)."""
    return arkit_camera_to_opencv(T_X_I)


def head_camera_to_head_link(T_X_C: F) -> F:
    """Head camera optical poses -> a head-link-like frame (x forward, z up), rotation only (see module doc)."""
    return np.asarray(T_X_C, dtype=np.float64) @ _T(R_C_L)


# Names used by the dataset readers (``hommi.data.layouts``): the same transforms, per hand.

#: Rotation (3x3) with ``R_ours = R_umi @ UMI_TO_ROBOT_TCP[side]`` (the authors' / UMI TCP -> ours).
UMI_TO_ROBOT_TCP: dict[str, np.ndarray] = {"left": R_H_P, "right": R_H_P}
#: Columns: the head link's axes in the camera optical frame.
R_CAMERA_HEAD_LINK = R_C_L


def _side(side: str) -> None:
    if side not in UMI_TO_ROBOT_TCP:
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")


def umi_tcp_to_robot(T_world_umi_tcp: F, side: str) -> F:
    """(..., 4, 4) authors' / UMI TCP poses (z approach) -> this robot's TCP (approach -z) of that hand."""
    _side(side)
    return authors_tcp_to_ours(T_world_umi_tcp)


def robot_tcp_to_umi(T_world_tcp: F, side: str) -> F:
    """Inverse of ``umi_tcp_to_robot``."""
    _side(side)
    return ours_tcp_to_authors(T_world_tcp)


def head_from_camera(T_world_camera: F) -> F:
    """Alias of ``head_camera_to_head_link``."""
    return head_camera_to_head_link(T_world_camera)


# -------------------------------------------------------------------------------------- 6D and actions

Rot6Order = Literal["columns", "rows"]


def rot6d(R: F, order: Rot6Order = "columns") -> F:
    """6D rotation (..., 6): the paper's first two columns (ours, ``common.geometry``) or the authors' rows."""
    R = np.asarray(R, dtype=np.float64)
    if order == "columns":
        return rot6d_from_mat(R)
    return np.concatenate([R[..., 0, :], R[..., 1, :]], axis=-1)


def rot6d_to_mat(d6: F, order: Rot6Order = "columns") -> F:
    """Inverse of ``rot6d`` (Gram-Schmidt). For rows: orthonormalise the two rows and stack b1, b2, b1 x b2 as
    rows (UMI ``rot6d_to_mat``), i.e. the transpose of the column construction on the same numbers."""
    R = mat_from_rot6d(d6)
    return R if order == "columns" else np.swapaxes(R, -1, -2)


#: The authors' 23-D action layout (``SequenceSampler``): look-at, left 9 (pos + 6D rows), wL, right 9, wR.
AUTHORS_LOOK_AT = slice(0, 3)
AUTHORS_LEFT_POS = slice(3, 6)
AUTHORS_LEFT_ROT6 = slice(6, 12)
AUTHORS_LEFT_WIDTH = 12
AUTHORS_RIGHT_POS = slice(13, 16)
AUTHORS_RIGHT_ROT6 = slice(16, 22)
AUTHORS_RIGHT_WIDTH = 22


def actions_to_authors(a: F, *, tcp: Literal["ours", "authors"] = "ours") -> F:
    """Our action rows (..., 23) (``common.action_layout``) -> the authors' order and 6D rows.

    ``tcp="ours"`` also turns our TCP axes into theirs (approach +z), so the result is what their code trained on;
    positions, look-at and widths are unchanged (same frame origin, metres)."""
    T_l, T_r, look, w = action_layout.unpack(a)
    if tcp == "ours":
        T_l, T_r = ours_tcp_to_authors(T_l), ours_tcp_to_authors(T_r)
    out = np.empty(np.asarray(a).shape)
    out[..., AUTHORS_LOOK_AT] = look
    out[..., AUTHORS_LEFT_POS] = T_l[..., :3, 3]
    out[..., AUTHORS_LEFT_ROT6] = rot6d(T_l[..., :3, :3], "rows")
    out[..., AUTHORS_LEFT_WIDTH] = w[..., 0]
    out[..., AUTHORS_RIGHT_POS] = T_r[..., :3, 3]
    out[..., AUTHORS_RIGHT_ROT6] = rot6d(T_r[..., :3, :3], "rows")
    out[..., AUTHORS_RIGHT_WIDTH] = w[..., 1]
    return out


def actions_from_authors(b: F, *, tcp: Literal["ours", "authors"] = "ours") -> F:
    """The authors' action rows (..., 23) -> ours (``common.action_layout``); inverse of ``actions_to_authors``."""
    b = np.asarray(b, dtype=np.float64)
    if b.shape[-1] != action_layout.ACTION_DIM:
        raise ValueError(f"authors' action rows must have {action_layout.ACTION_DIM} values, got {b.shape}")

    def _pose(pos: slice, rot: slice) -> F:
        T = np.zeros((*b.shape[:-1], 4, 4))
        T[..., :3, :3] = rot6d_to_mat(b[..., rot], "rows")
        T[..., :3, 3] = b[..., pos]
        T[..., 3, 3] = 1.0
        return T

    T_l, T_r = _pose(AUTHORS_LEFT_POS, AUTHORS_LEFT_ROT6), _pose(AUTHORS_RIGHT_POS, AUTHORS_RIGHT_ROT6)
    if tcp == "ours":
        T_l, T_r = authors_tcp_to_ours(T_l), authors_tcp_to_ours(T_r)
    widths = np.stack([b[..., AUTHORS_LEFT_WIDTH], b[..., AUTHORS_RIGHT_WIDTH]], axis=-1)
    return action_layout.pack(T_l, T_r, b[..., AUTHORS_LOOK_AT], widths)


__all__ = [
    "MOUNTS",
    "MOUNT_HOMMI",
    "MOUNT_IPHUMI_15PRO",
    "R_ARKIT_CAM_OPENCV",
    "R_CAMERA_HEAD_LINK",
    "R_C_L",
    "R_H_P",
    "R_O_W",
    "UMI_TO_ROBOT_TCP",
    "MountCalibration",
    "actions_from_authors",
    "actions_to_authors",
    "arkit_camera_to_opencv",
    "arkit_world_to_ours",
    "authors_tcp_to_ours",
    "cap_phone_to_head_camera",
    "head_camera_to_head_link",
    "head_from_camera",
    "ours_tcp_to_authors",
    "ours_to_arkit_world",
    "phone_to_authors_tcp",
    "phone_to_tcp",
    "robot_tcp_to_umi",
    "rot6d",
    "rot6d_to_mat",
    "umi_tcp_to_robot",
]
