"""The sim reads the robot's calibration file: same mounts, baseline and letterboxed views as the camera driver,
so a sim frame and a driver frame of the same robot state carry the same geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from calibration.synthetic_rig import synthetic_calibration
from common.calibration import TRAINING_VIEWS, save_calibration
from common.camera_geometry import output_T_link_camera, view_intrinsics
from common.geometry import T_inv, pose7_to_T
from services.drivers.cameras.poses import link_pose_odom
from services.sim.config import StereoConfig
from services.sim.plant import SimPlant
from tests.sim.conftest import sim_config, small_cameras


@pytest.fixture(scope="module")
def calib_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_calibration(synthetic_calibration(0.5), tmp_path_factory.mktemp("cal") / "rby1.yaml", check=False)


@pytest.fixture(scope="module")
def plant(calib_file: Path) -> SimPlant:
    cams = small_cameras(streams=["rgb", "depth", "pointmap"])
    p = SimPlant(sim_config(calibration=str(calib_file), cameras=cams, stereo=StereoConfig(publish_right=True)))
    yield p
    p.close()


def test_sim_frames_have_the_calibrated_views(plant: SimPlant) -> None:
    head, right = plant.capture("head")
    v = TRAINING_VIEWS["head"]
    assert head.intrinsics == view_intrinsics(v) == right.intrinsics
    assert head.rgb.shape == (512, 512, 3) and head.depth.shape == (512, 512)
    for a in (head.rgb, head.depth, head.pointmap, right.rgb):
        assert not a[: v.pad_top].any() and not a[-v.pad_top :].any()
    assert head.depth[v.pad_top : -v.pad_top].max() > 0
    (wrist,) = plant.capture("wrist_left")
    assert wrist.rgb.shape == (224, 224, 3) and wrist.intrinsics == view_intrinsics(TRAINING_VIEWS["wrist_left"])


def test_sim_and_driver_agree_on_camera_poses(plant: SimPlant, calib_file: Path) -> None:
    """The driver's pose for a frame (state link pose @ calibrated mount) = the sim camera's pose."""
    from common.calibration import load_calibration

    calib = load_calibration(calib_file)
    st = plant.state()
    T_base = pose7_to_T(st.base_pose)
    for cam in ("head", "wrist_left", "wrist_right"):
        link, T_link_cam = output_T_link_camera(calib, cam)
        driver = T_inv(T_base) @ link_pose_odom(st, link) @ T_link_cam
        sim = pose7_to_T(plant.capture(cam)[0].T_base_camera)
        np.testing.assert_allclose(sim, driver, atol=1e-6, err_msg=cam)
    head, right = plant.capture("head")
    rel = T_inv(pose7_to_T(head.T_base_camera)) @ pose7_to_T(right.T_base_camera)
    np.testing.assert_allclose(rel[:3, :3], np.eye(3), atol=1e-9)  # a rectified pair
    assert abs(rel[0, 3] - calib.stereo["head"].baseline_m) < 1e-4 and np.abs(rel[1:3, 3]).max() < 1e-9
