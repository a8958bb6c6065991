"""Geometry of the simulated human's devices (numpy only): the two UMI-style grippers with their phones, and the
cap phone. Every frame change goes through ``hommi.data.conventions`` (the one conventions module).

Frames (``T_a_b`` maps points in ``b`` to ``a``):

- ``P``: our TCP (``conventions``: x = finger opening axis, approach = -z, y toward the phone). The gripper's
  MuJoCo body frame is ``P``, so the task plan's TCP poses drive it directly.
- ``I``: the gripper phone's main camera in ARKit axes (x right, y up, z toward the user; also MuJoCo's camera
  axes). ``T_P_I`` comes from the mount calibration: ``T_I_P = T_I_H @ T_H_P`` (``conventions.phone_to_tcp``).
  The default mount is iPhUMI's measured iPhone 15 Pro mount (Rx(15 deg), 6.4 cm below and 21.1 cm ahead of the
  main camera), the one ``make ingest`` assumes by default.
- ``U``: the ultrawide camera, ``ultrawide_offset_m`` from the main camera (ARKit axes, parallel to ``I``):
  +19.2 mm along x, the offset the HoMMI fork subtracts from the finger tags' x (notes-data.md section 2).
- Finger tags (ArUco frame: x right, y up, z out of the marker toward the camera): 16 mm ``DICT_4X4_50``, the
  bimanual IDs (left gripper 6/7, right gripper 0/1; the first on the -x finger), ``tag_outset_m`` outward of
  each finger's inner face, ``tag_down_m`` below the ultrawide's optical axis and at the mount's nominal tag
  distance ``artag_z_m`` along it, turned +-``tag_tilt_deg`` about the camera's vertical (as the ingest's
  synthetic fixture: ``hommi.data.iphone.synthetic``), so ``x_right - x_left`` of their tvecs grows with the
  opening exactly as the ingest's calibration assumes.
- Cap: the cap phone's main camera, ``cap_forward_m`` ahead of and ``cap_up_m`` above the neck pivot in the head
  frame, pitched down ``cap_pitch_deg`` on the brim. Its OpenCV optical frame is the head camera frame ``C`` of
  the dataset (``conventions.cap_phone_to_head_camera``).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from hommi.data import conventions as cv
from hommi.data.iphone import synthetic as fixture
from hommi.data.iphone.layout import depth_intrinsics

GripperSide = Literal["left", "right"]
GRIPPERS: tuple[GripperSide, ...] = ("left", "right")
#: Bimanual finger tag IDs (iPhUMI docs/usage.md "AR Tag setup"): (finger at -x, finger at +x).
TAG_IDS: dict[str, tuple[int, int]] = {"left": (6, 7), "right": (0, 1)}
#: Native sizes and intrinsics of the iPhone 15 Pro cameras (notes-data.md sections 1-3).
MAIN_NATIVE = (1920, 1440)
ULTRAWIDE_NATIVE = (640, 480)
DEPTH_SIZE = (256, 192)


def _T(R: np.ndarray | None = None, p: np.ndarray | tuple[float, ...] | None = None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def rot_x(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(deg: float) -> np.ndarray:
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def scale_intrinsics(K_native: np.ndarray, native: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """A camera's intrinsics at another resolution of the same sensor (pixel-centre convention)."""
    return depth_intrinsics(np.asarray(K_native, dtype=np.float64), native, size)


class CameraSizes(BaseModel):
    """Rendered resolutions (pixels, width x height). The layout stays the iPhone's at any size: the JSON carries
    the intrinsics of the size written, and ingest never assumes one (other iPhone models differ too)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    head_main: tuple[int, int] = Field(default=(640, 480), description="cap phone main video (policy: 512^2 letterbox)")
    wrist_main: tuple[int, int] = Field(
        default=(320, 240), description="gripper phones' main video (policy: 224^2 letterbox, 224x168 content)"
    )
    ultrawide: tuple[int, int] = Field(default=ULTRAWIDE_NATIVE, description="ultrawide video (finger tags)")
    depth: tuple[int, int] = Field(default=DEPTH_SIZE, description="LiDAR depth (the app's 256x192 float16)")

    @field_validator("head_main", "wrist_main", "ultrawide", "depth")
    @classmethod
    def _four_three(cls, v: tuple[int, int]) -> tuple[int, int]:
        w, h = v
        if w < 16 or h < 16 or w > 4096 or h > 4096 or w % 2 or h % 2:
            raise ValueError(f"camera size {w}x{h} must be even and within 16..4096 px")
        if abs(w * 3 - h * 4) > 4:
            raise ValueError(f"camera size {w}x{h} is not 4:3 (the iPhone sensors are 4:3)")
        return v


class GripperRig(BaseModel):
    """One UMI-style gripper with its phone (both grippers are built alike)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mount: str = Field(default=cv.MOUNT_IPHUMI_15PRO.name, description="mount calibration name (conventions.MOUNTS)")
    ultrawide_offset_m: tuple[float, float, float] = Field(
        default=(-fixture.UW_X_OFFSET_M, 0.0, 0.0), description="ultrawide camera in the main camera's ARKit frame"
    )
    tag_outset_m: float = Field(default=fixture.TAG_OUTSET_M, ge=0, le=0.05, description="tag centre from the face")
    tag_down_m: float = Field(default=fixture.TAG_DOWN_M, ge=-0.1, le=0.1, description="tag below the ultrawide axis")
    tag_tilt_deg: float = Field(default=12.0, ge=0, le=45, description="each tag turned toward the gripper centre")
    tag_size_m: float = Field(default=0.016, gt=0, description="ArUco marker side, black border included")
    max_opening_m: float = Field(default=fixture.MAX_OPENING_M, gt=0.02, le=0.12, description="finger gap, open")
    squeeze_force_n: float = Field(default=30.0, gt=0, le=200, description="the hand's grip force per finger (N)")
    finger_friction: float = Field(default=1.5, gt=0, description="finger pad friction (rubber-like)")
    finger_torsional_friction_m: float = Field(
        default=0.005,
        ge=0,
        le=0.1,
        description="torsional friction of the pads (m, MuJoCo's friction[1]): a soft fin-ray pad wraps the fold "
        "over a patch and resists twisting about the closing axis",
    )
    finger_bandwidth_hz: float = Field(default=6.0, gt=0, le=40, description="how fast a hand opens/closes")

    @field_validator("mount")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in cv.MOUNTS:
            raise ValueError(f"unknown mount {v!r}; known: {sorted(cv.MOUNTS)}")
        return v

    @property
    def mount_calibration(self) -> cv.MountCalibration:
        return cv.MOUNTS[self.mount]

    def T_P_I(self) -> np.ndarray:
        """The main camera (ARKit axes) in our TCP frame: the inverse of ``conventions.phone_to_tcp``'s."""
        return np.linalg.inv(cv.phone_to_tcp(np.eye(4), self.mount_calibration))

    def T_P_U(self) -> np.ndarray:
        """The ultrawide camera (ARKit axes) in our TCP frame."""
        return self.T_P_I() @ _T(p=self.ultrawide_offset_m)

    def T_P_tag(self, finger: int, opening_m: float = 0.0) -> np.ndarray:
        """Pose of finger ``finger``'s tag (0 = the -x finger) in our TCP frame at opening ``opening_m``."""
        s = -1.0 if finger == 0 else 1.0
        T_P_Ucv = cv.arkit_camera_to_opencv(self.T_P_U())
        x_u = -self.ultrawide_offset_m[0] + s * (opening_m / 2 + self.tag_outset_m)
        p = np.array([x_u, self.tag_down_m, self.mount_calibration.artag_z_m])
        # facing the camera (tag z toward it, image-up = tag y), turned toward the gripper centre
        R = rot_y(s * -self.tag_tilt_deg) @ cv.R_ARKIT_CAM_OPENCV
        return T_P_Ucv @ _T(R, p)

    def tag_ids(self, side: str) -> tuple[int, int]:
        return TAG_IDS[side]

    @staticmethod
    def K_main(size: tuple[int, int]) -> np.ndarray:
        return scale_intrinsics(fixture.main_intrinsics(*MAIN_NATIVE), MAIN_NATIVE, size)

    @staticmethod
    def K_ultrawide(size: tuple[int, int]) -> np.ndarray:
        return scale_intrinsics(fixture.ultrawide_intrinsics(*ULTRAWIDE_NATIVE), ULTRAWIDE_NATIVE, size)


class CapRig(BaseModel):
    """The cap phone on the operator's head."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    cap_forward_m: float = Field(default=0.11, ge=0, le=0.3, description="main camera ahead of the neck pivot")
    cap_up_m: float = Field(default=0.12, ge=-0.1, le=0.3, description="main camera above the neck pivot")
    cap_pitch_deg: float = Field(default=15.0, ge=-10, le=60, description="phone pitched down on the brim")

    def T_head_C(self) -> np.ndarray:
        """The head camera optical frame (OpenCV) in the head frame (x forward, y left, z up, at the neck pivot):
        looking along the head's x, pitched down."""
        R_head_C0 = cv.R_C_L.T  # optical axes of a camera looking along the head's x
        return _T(rot_y(self.cap_pitch_deg) @ R_head_C0, (self.cap_forward_m, 0.0, self.cap_up_m))


__all__ = [
    "DEPTH_SIZE",
    "GRIPPERS",
    "MAIN_NATIVE",
    "TAG_IDS",
    "ULTRAWIDE_NATIVE",
    "CameraSizes",
    "CapRig",
    "GripperRig",
    "GripperSide",
    "rot_x",
    "rot_y",
    "scale_intrinsics",
]
