"""The human -> robot frame conventions: each transform against its definition."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from common import action_layout
from common.robot_model import HEAD_FORWARD_AXIS, TCP_APPROACH_AXIS
from hommi.data import conventions as cv


def _rand_T(rng: np.random.Generator, n: int) -> np.ndarray:
    T = np.tile(np.eye(4), (n, 1, 1))
    T[:, :3, :3] = Rotation.random(n, random_state=rng.integers(1 << 30)).as_matrix()
    T[:, :3, 3] = rng.normal(size=(n, 3))
    return T


@pytest.mark.parametrize("R", [cv.R_ARKIT_CAM_OPENCV, cv.R_O_W, cv.R_H_P, cv.R_C_L])
def test_proper_rotations(R: np.ndarray) -> None:
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)


def test_world_up() -> None:
    # ARKit y up -> our z up; ARKit's -z (initial viewing direction) -> our +x
    assert np.allclose(cv.R_O_W @ [0, 1, 0], [0, 0, 1])
    assert np.allclose(cv.R_O_W @ [0, 0, -1], [1, 0, 0])
    T = _rand_T(np.random.default_rng(0), 5)
    assert np.allclose(cv.ours_to_arkit_world(cv.arkit_world_to_ours(T)), T)


def test_tcp_axes_and_mounts() -> None:
    # authors' TCP approach (+z) becomes ours (TCP_APPROACH_AXIS = -z); the finger axis x is kept
    T = _rand_T(np.random.default_rng(1), 4)
    P = cv.authors_tcp_to_ours(T)
    assert np.allclose(P[:, :3, :3] @ TCP_APPROACH_AXIS, T[:, :3, 2])
    assert np.allclose(P[:, :3, 0], T[:, :3, 0])
    assert np.allclose(P[:, :3, 3], T[:, :3, 3])
    assert np.allclose(cv.ours_tcp_to_authors(P), T)
    # published mounts: HoMMI fork 8.3 cm down / 23.1 cm forward; iPhUMI Rx(15 deg), 6.4 / 21.1 cm
    eye = np.eye(4)
    hm = cv.phone_to_authors_tcp(eye, cv.MOUNT_HOMMI)
    assert np.allclose(hm[:3, 3], [0, -0.083, -0.231])
    ip = cv.phone_to_tcp(eye, cv.MOUNT_IPHUMI_15PRO)
    assert np.allclose(ip[:3, 3], [0, -0.06441, -0.211397])
    ang = np.degrees(Rotation.from_matrix(ip[:3, :3]).magnitude())
    assert abs(ang - 15.0) < 1e-4  # ours = ARKit camera axes tilted by the mount's 15 deg
    assert np.allclose(cv.phone_to_tcp(eye, cv.MOUNT_HOMMI)[:3, :3], np.eye(3))  # no mount rotation: same axes
    # approach = the phone's viewing direction (-z of the ARKit camera) up to the mount tilt
    assert ip[:3, :3] @ TCP_APPROACH_AXIS @ np.array([0, 0, -1.0]) > np.cos(np.radians(15.01))
    # the readers' names are the same transforms
    assert np.allclose(cv.umi_tcp_to_robot(T, "right"), P) and np.allclose(cv.robot_tcp_to_umi(P, "left"), T)
    with pytest.raises(ValueError, match="side"):
        cv.umi_tcp_to_robot(T, "head")


def test_mount_validation() -> None:
    bad = np.eye(4)
    bad[0, 0] = 2
    with pytest.raises(ValueError, match="rotation"):
        cv.MountCalibration(name="x", T_I_H=bad.tolist())


def test_head_frames() -> None:
    T_W_I = _rand_T(np.random.default_rng(2), 3)
    C = cv.cap_phone_to_head_camera(T_W_I)
    # the optical axis (+z) is the phone's viewing direction (-z of ARKit); image down (+y) is ARKit -y
    assert np.allclose(C[:, :3, 2], -T_W_I[:, :3, 2]) and np.allclose(C[:, :3, 1], -T_W_I[:, :3, 1])
    L = cv.head_camera_to_head_link(C)
    assert np.allclose(L[:, :3, :3] @ HEAD_FORWARD_AXIS, C[:, :3, 2])  # link x forward = optical axis
    assert np.allclose(L[:, :3, 2], -C[:, :3, 1])  # link z up = image up


def test_rot6d_orders() -> None:
    R = Rotation.random(6, random_state=3).as_matrix()
    assert np.allclose(cv.rot6d(R, "columns")[:, :3], R[:, :, 0])
    assert np.allclose(cv.rot6d(R, "rows")[:, :3], R[:, 0, :])
    for order in ("columns", "rows"):
        assert np.allclose(cv.rot6d_to_mat(cv.rot6d(R, order), order), R)  # type: ignore[arg-type]


def test_actions_to_and_from_authors() -> None:
    rng = np.random.default_rng(4)
    Tl, Tr = _rand_T(rng, 7), _rand_T(rng, 7)
    look, w = rng.normal(size=(7, 3)), rng.uniform(0, 0.08, size=(7, 2))
    ours = action_layout.pack(Tl, Tr, look, w)
    theirs = cv.actions_to_authors(ours)
    assert np.allclose(theirs[:, 0:3], look)  # look-at first
    assert np.allclose(theirs[:, 12], w[:, 0]) and np.allclose(theirs[:, 22], w[:, 1])
    Hl = cv.ours_tcp_to_authors(Tl)
    assert np.allclose(theirs[:, 3:6], Hl[:, :3, 3])
    assert np.allclose(theirs[:, 6:12], np.concatenate([Hl[:, 0, :3], Hl[:, 1, :3]], axis=-1))  # rows of their TCP
    assert np.allclose(cv.actions_from_authors(theirs), ours)
    assert np.allclose(cv.actions_from_authors(cv.actions_to_authors(ours, tcp="authors"), tcp="authors"), ours)
