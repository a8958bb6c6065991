"""Calibration from rendered ChArUco boards with known geometry (``calibration.synthetic``): intrinsics
(pinhole, fisheye), stereo extrinsics, hand-eye (static board, board on a link), the solve tool end to end
(with the robot model's forward kinematics), refusal to write a poor fit, and the file format.

Stated tolerances (15-18 views, 0.1-0.4 px detection noise from rendering): focal lengths within 0.5 %,
principal point within 2 px, and over the area the board covered the fitted model maps pixels within 1 px RMS
(2.5 px worst) of the true one; stereo rotation within 0.05 deg, baseline within 1 mm; hand-eye rotation within
0.3 deg, translation within 3 mm.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from calibration.__main__ import main as cli
from calibration.board import BoardDetector
from calibration.dataset import write_shot
from calibration.hand_eye import board_on_link, static_board
from calibration.intrinsics import board_pose, calibrate_intrinsics, normalized_points
from calibration.stereo_pair import calibrate_pair
from calibration.synthetic import SyntheticCamera, board_plane, board_views, project, rot_xyz
from calibration.synthetic_rig import T_left_right, head_camera, wrist_camera
from common.calibration import (
    BoardSpec,
    CalibrationFile,
    CameraIntrinsics,
    PoorCalibration,
    load_calibration,
    save_calibration,
)
from common.errors import ConfigError
from common.geometry import T_inv, make_T, pose7_to_T, rotation_angle

SPEC = BoardSpec()
PLANE = board_plane(SPEC, np.eye(4))


def _model_error_px(fit: CameraIntrinsics, true: CameraIntrinsics, dets: list) -> tuple[float, float]:
    """Max distance between where the true and the fitted model put the same rays, over the image area the
    detections covered (a fit says nothing about where the board never was)."""
    seen = np.concatenate([d.pixels for d in dets])
    u, v = np.meshgrid(np.linspace(0, true.width - 1, 40), np.linspace(0, true.height - 1, 40))
    px = np.stack([u.ravel(), v.ravel()], axis=1)
    near = np.min(np.linalg.norm(px[:, None, :] - seen[None, ::4, :], axis=-1), axis=1) < 0.04 * true.width
    px = px[near]
    rays = np.concatenate([normalized_points(true, px), np.ones((px.shape[0], 1))], axis=1)
    err = np.linalg.norm(project(fit, rays) - px, axis=1)
    return float(np.sqrt(np.mean(err**2))), float(err.max())


def _detections(cam: CameraIntrinsics, n: int, seed: int, distance: tuple[float, float]) -> list:
    rng = np.random.default_rng(seed)
    sc = SyntheticCamera(cam, 2)
    det = BoardDetector(SPEC)
    out = []
    for T in board_views(cam, SPEC, n, rng, distance_m=distance):
        d = det.detect(sc.render(T_inv(T), [PLANE]).image)
        if d is not None:
            out.append(d)
    return out


@pytest.mark.parametrize(
    ("cam", "distance"),
    [(head_camera(0.375), (0.3, 0.7)), (wrist_camera(0.375), (0.25, 0.45))],
    ids=["pinhole", "fisheye"],
)
def test_intrinsics_recover_the_camera(cam: CameraIntrinsics, distance: tuple[float, float]) -> None:
    dets = _detections(cam, 18, 0, distance)
    assert len(dets) >= 14
    fit = calibrate_intrinsics(dets, SPEC, cam.model, cam.width, cam.height)
    assert fit.rms_px < 0.5 and fit.views == len(dets) and fit.coverage > 0.3
    assert abs(fit.fx / cam.fx - 1) < 0.005 and abs(fit.fy / cam.fy - 1) < 0.005
    assert abs(fit.cx - cam.cx) < 2.0 and abs(fit.cy - cam.cy) < 2.0
    rms, worst = _model_error_px(fit, cam, dets)
    assert rms < 1.0 and worst < 2.5


@pytest.mark.integration  # renders ~20 views (10-25 s on 2 busy cores)
def test_stereo_extrinsics_recover_the_pair() -> None:
    cam = head_camera(0.375)
    T_lr = T_left_right()
    rng = np.random.default_rng(3)
    L, R = SyntheticCamera(cam, 2), SyntheticCamera(cam, 2)
    det = BoardDetector(SPEC)
    views = []
    for T in board_views(cam, SPEC, 14, rng, distance_m=(0.5, 0.9), min_visible=0.9):  # T = left T board
        dl = det.detect(L.render(T_inv(T), [PLANE]).image)
        dr = det.detect(R.render(T_inv(T_inv(T_lr) @ T), [PLANE]).image)
        if dl is not None and dr is not None:
            views.append((dl, dr))
    pair = calibrate_pair(cam, cam, views, SPEC, ("head_left", "head_right"))
    got = pose7_to_T(np.array(pair.T_left_right))
    assert np.degrees(rotation_angle(got[:3, :3].T @ T_lr[:3, :3])) < 0.05
    assert np.linalg.norm(got[:3, 3] - T_lr[:3, 3]) < 1e-3
    assert pair.rms_px < 0.5 and pair.views >= 8


def _link_poses(n: int, rng: np.random.Generator, spread_deg: float = 25.0) -> list[np.ndarray]:
    T0 = make_T(rot_xyz((0, 30, 0)), np.array([0.3, 0.0, 1.4]))
    return [
        T0 @ make_T(rot_xyz(tuple(rng.uniform(-spread_deg, spread_deg, 3))), rng.uniform(-0.05, 0.05, 3))
        for _ in range(n)
    ]


@pytest.mark.integration  # renders ~20 views (10-25 s on 2 busy cores)
def test_hand_eye_static_board_recovers_the_mount() -> None:
    """Rendered views of a board fixed in the base, seen from a camera on a moving link."""
    cam = head_camera(0.375)
    X = make_T(rot_xyz((-100, 2, -91)), np.array([0.06, 0.05, 0.06]))  # camera in link
    rng = np.random.default_rng(5)
    A0 = _link_poses(1, rng, 0.0)[0]
    centred = make_T(rot_xyz((10, -10, 0)), np.array([-0.18, -0.12, 0.42]))  # the board on the optical axis
    T_base_board = A0 @ X @ centred
    sc = SyntheticCamera(cam, 2)
    det = BoardDetector(SPEC)
    T_link, T_cb = [], []
    for A in _link_poses(20, rng, 8.0):
        T_cam_board = T_inv(A @ X) @ T_base_board
        c = T_cam_board[:3, 3]
        if c[2] < 0.3:
            continue
        d = det.detect(sc.render(T_inv(T_cam_board), [PLANE]).image)
        if d is None or len(d) < 20:
            continue
        T_link.append(A)
        T_cb.append(board_pose(cam, d, SPEC))
    assert len(T_link) >= 10
    res = static_board(T_link, T_cb)
    assert np.degrees(rotation_angle(res.T_link_camera[:3, :3].T @ X[:3, :3])) < 0.3
    assert np.linalg.norm(res.T_link_camera[:3, 3] - X[:3, 3]) < 3e-3
    assert res.rot_rms_deg < 0.3 and res.trans_rms_mm < 3.0


def test_hand_eye_board_on_link_recovers_both_unknowns() -> None:
    """Exact board poses (the rendering path is covered above): camera on the head, board in a gripper."""
    rng = np.random.default_rng(7)
    X = make_T(rot_xyz((-100, 0, -90)), np.array([0.06, 0.05, 0.06]))  # camera in head link
    Y = make_T(rot_xyz((0, 0, 45)), np.array([0.02, -0.1, 0.15]))  # board in gripper link
    heads = _link_poses(15, rng, 15.0)
    grippers = [
        H @ make_T(rot_xyz(tuple(rng.uniform(-30, 30, 3))), np.array([0.6, 0, -0.2]) + rng.uniform(-0.1, 0.1, 3))
        for H in heads
    ]
    T_cb = [T_inv(H @ X) @ G @ Y for H, G in zip(heads, grippers, strict=True)]
    res = board_on_link(heads, grippers, T_cb)
    np.testing.assert_allclose(res.T_link_camera, X, atol=1e-6)
    np.testing.assert_allclose(res.T_other, Y, atol=1e-6)
    assert res.rot_rms_deg < 1e-4 and res.trans_rms_mm < 1e-3


def test_hand_eye_refuses_degenerate_motion() -> None:
    from calibration.intrinsics import CalibrationError

    T = [make_T(np.eye(3), np.array([0.0, 0, z])) for z in (0.0, 0.1, 0.2, 0.3)]
    with pytest.raises(CalibrationError, match=r"rotated at most 0\.0 deg"):
        static_board(T, T)


def test_model_kinematics_agrees_with_the_sim(mjcf_path: Path) -> None:
    """FK of the calibration tool = the sim's head link pose for the same joints."""
    from calibration.kinematics import ModelKinematics
    from common.robot_model import COMMAND_JOINTS
    from services.sim.config import SimConfig
    from services.sim.plant import SimPlant
    from tests.sim.conftest import small_cameras

    plant = SimPlant(SimConfig(cameras=small_cameras()))
    try:
        q = {j: 0.1 * ((i % 5) - 2) for i, j in enumerate(COMMAND_JOINTS)}
        plant.set_joint_positions(q)
        st = plant.state()
        T_sim = T_inv(pose7_to_T(st.base_pose)) @ pose7_to_T(st.head_pose)
        T_fk = ModelKinematics(mjcf_path).T_base_link(q, "link_head_2")
        np.testing.assert_allclose(T_fk, T_sim, atol=1e-6)
        with pytest.raises(ConfigError, match="missing"):
            ModelKinematics(mjcf_path).T_base_link({}, "link_head_2")
    finally:
        plant.close()


@pytest.mark.integration  # renders ~20 views (10-25 s on 2 busy cores)
def test_solve_writes_a_good_file_and_refuses_a_poor_one(tmp_path: Path) -> None:
    """End to end through the CLI: a head-camera dataset (intrinsics only) solves and writes; the same
    dataset with a tight RMS limit writes nothing and exits 1."""
    cam = head_camera(0.375)
    root = tmp_path / "ds"
    root.mkdir()
    (root / "dataset.yaml").write_text(
        json.dumps({"robot_id": "rby1", "board": SPEC.model_dump(), "cameras": {"head_left": "pinhole"}, "outputs": {}})
    )
    rng = np.random.default_rng(11)
    sc = SyntheticCamera(cam, 2)
    for i, T in enumerate(board_views(cam, SPEC, 16, rng, distance_m=(0.3, 0.6))):
        write_shot(root, i, {"head_left": sc.render(T_inv(T), [PLANE]).image}, {})
    out = tmp_path / "rby1.yaml"
    with pytest.raises(SystemExit) as e:
        cli(["solve", str(root), "--out", str(out), "--quiet"])
    assert e.value.code == 0 and out.is_file()
    calib = load_calibration(out)
    assert abs(calib.cameras["head_left"].fx / cam.fx - 1) < 0.005
    bad = tmp_path / "tight.yaml"
    with pytest.raises(SystemExit) as e:
        cli(["solve", str(root), "--out", str(bad), "--quiet", "--set", "limits.max_rms_px=0.01"])
    assert e.value.code == 1 and not bad.exists()


def test_calibration_file_round_trip_and_validation(tmp_path: Path) -> None:
    from calibration.synthetic_rig import synthetic_calibration

    c = synthetic_calibration(0.5)
    c = c.model_copy(
        update={
            "cameras": {
                k: v.model_copy(update={"rms_px": 0.2, "views": 20, "coverage": 0.6}) for k, v in c.cameras.items()
            },
            "stereo": {"head": c.stereo["head"].model_copy(update={"views": 20})},
        }
    )
    with pytest.raises(PoorCalibration, match=r"mounts.head_left: 0 views|mounts"):
        save_calibration(
            c.model_copy(
                update={
                    "mounts": {
                        "head_left": c.mounts["head_left"].model_copy(
                            update={"method": "static_board", "rot_rms_deg": 2.0}
                        )
                    }
                }
            ),
            tmp_path / "x.yaml",
        )
    p = save_calibration(c, tmp_path / "rby1.yaml")
    assert load_calibration(p) == c
    raw = p.read_text().replace("model: fisheye", "model: fisheyes", 1)
    (tmp_path / "bad.yaml").write_text(raw)
    with pytest.raises(ConfigError, match=r"bad\.yaml' is invalid: cameras\.wrist_left\.model"):
        load_calibration(tmp_path / "bad.yaml")
    with pytest.raises(ValueError, match=r"mounts\.nope: unknown camera"):
        CalibrationFile.model_validate({**c.model_dump(), "mounts": {"nope": c.mounts["head_left"].model_dump()}})
    with pytest.raises(ValueError, match="takes \\(4,\\) coefficients"):
        c.cameras["wrist_left"].model_copy(update={"dist": [0.0] * 5}).model_validate(
            {**c.cameras["wrist_left"].model_dump(), "dist": [0.0] * 5}
        )
