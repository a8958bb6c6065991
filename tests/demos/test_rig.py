"""Rig geometry (numpy): mount, ultrawide, finger tags, cap, camera sizes."""

from __future__ import annotations

import numpy as np
import pytest
from pydantic import ValidationError

from hommi.data import conventions as cv
from simhuman.rig import CameraSizes, CapRig, GripperRig, scale_intrinsics


@pytest.mark.parametrize("mount", sorted(cv.MOUNTS))
def test_phone_pose_inverts_the_ingest_transform(mount: str) -> None:
    rig = GripperRig(mount=mount)
    T_W_P = np.eye(4)
    T_W_P[:3, :3] = cv.rot6d_to_mat(np.array([0.3, -0.2, 0.9, 0.1, 0.95, 0.2]))
    T_W_P[:3, 3] = (1.0, -2.0, 0.8)
    T_W_I = T_W_P @ rig.T_P_I()
    assert np.allclose(cv.phone_to_tcp(T_W_I, rig.mount_calibration), T_W_P, atol=1e-12)


def test_default_mount_puts_the_phone_above_and_behind_the_fingers() -> None:
    T = GripperRig().T_P_I()
    assert T[1, 3] > 0.1 and T[2, 3] > 0.15  # +y toward the phone, +z back toward the holder
    # the main camera looks forward (-z of our TCP) and 15 deg down toward the fingers
    axis = -T[:3, 2]
    assert axis[2] < -0.9 and np.isclose(np.degrees(np.arctan2(-axis[1], -axis[2])), 15.0, atol=1e-6)


@pytest.mark.parametrize("opening", [0.0, 0.03, 0.085])
def test_tags_follow_the_opening_as_the_ingest_calibration_assumes(opening: float) -> None:
    rig = GripperRig()
    T_U_P = np.linalg.inv(cv.arkit_camera_to_opencv(rig.T_P_U()))  # P -> ultrawide OpenCV frame
    p = [(T_U_P @ rig.T_P_tag(k, opening))[:3, 3] for k in (0, 1)]
    assert np.isclose(p[1][0] - p[0][0], opening + 2 * rig.tag_outset_m)  # x_right - x_left = opening + const
    for q in p:
        assert np.isclose(q[2], rig.mount_calibration.artag_z_m) and np.isclose(q[1], rig.tag_down_m)
    # both tags face the camera
    for k in (0, 1):
        n = (T_U_P @ rig.T_P_tag(k, opening))[:3, 2]
        assert n[2] < -0.9


def test_cap_camera_looks_ahead_pitched_down() -> None:
    T = CapRig(cap_pitch_deg=20.0).T_head_C()
    z = T[:3, 2]  # optical axis in the head frame (x forward, z up)
    assert np.isclose(np.degrees(np.arctan2(-z[2], z[0])), 20.0)
    assert np.isclose(T[:3, 0] @ np.array([0.0, -1.0, 0.0]), 1.0)  # image x = the head's right


def test_camera_sizes_are_validated() -> None:
    CameraSizes(head_main=(1920, 1440), wrist_main=(224, 168))
    for bad in ((641, 480), (640, 360), (8, 6)):
        with pytest.raises(ValidationError):
            CameraSizes(head_main=bad)


def test_intrinsics_scale_with_the_pixel_centre_convention() -> None:
    K = GripperRig.K_main((1920, 1440))
    K4 = scale_intrinsics(K, (1920, 1440), (480, 360))
    # the same ray through pixel centres: (u + 0.5) s - 0.5
    u = 1000.0
    assert np.isclose((u + 0.5) / 4 - 0.5 - K4[0, 2], ((u - K[0, 2]) / 4)) and np.isclose(K4[0, 0], K[0, 0] / 4)


def test_unknown_mount_is_refused() -> None:
    with pytest.raises(ValidationError, match="unknown mount"):
        GripperRig(mount="nope")
