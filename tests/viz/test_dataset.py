"""A dataset episode (UMI/HoMMI replay-buffer layout) drawn step by step, from in-memory arrays."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr

from common.geometry import mat_to_quat
from tests.viz.spy import RecordingSpy, array
from viz import paths
from viz.config import DrawConfig
from viz.dataset import (
    HEAD_RGB,
    LOOK_AT,
    POINTMAP,
    Dataset,
    DatasetError,
    draw_episode,
    episode_layout,
    fit_intrinsics,
    pos_key,
    rot_key,
    rotvec_to_mat,
    width_key,
)

K = np.array([[40.0, 0.0, 32.0], [0.0, 40.0, 32.0], [0.0, 0.0, 1.0]])
N = 30  # steps of episode 1 (episode 0 has 10)


def pointmap(depth_near: float) -> np.ndarray:
    """64x64, pixel-aligned with K: depth rises left to right from ``depth_near`` to 1.5 m."""
    u, v = np.meshgrid(np.arange(64) + 0.5, np.arange(64) + 0.5)
    z = np.linspace(depth_near, 1.5, 64)[None, :].repeat(64, axis=0)
    return np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1).astype(np.float16)


def dataset() -> Dataset:
    total = 10 + N
    data: dict[str, np.ndarray] = {}
    # Head camera (optical frame = the stored head pose) at the origin looking along +z; grippers 0.8 m ahead,
    # approach (+z of the gripper frame in human data) along +z as well: points nearer than 0.8 m are "arm".
    for body, x in (("head", 0.0), ("left", -0.2), ("right", 0.2)):
        p = np.zeros((total, 3), np.float32)
        p[:, 0] = x
        p[:, 2] = 0.0 if body == "head" else 0.8
        p[:, 1] = np.linspace(0, 0.1, total)  # everything drifts down a little
        data[pos_key(body)] = p
        data[rot_key(body)] = np.zeros((total, 3), np.float32)
    data[HEAD_RGB] = np.full((total, 64, 64, 3), 90, np.uint8)
    data["camera_left_main_rgb"] = np.full((total, 32, 32, 3), 30, np.uint8)
    data["camera_right_main_rgb"] = np.full((total, 32, 32, 3), 60, np.uint8)
    data[POINTMAP] = np.stack([pointmap(0.3)] * total)
    data[LOOK_AT] = np.tile(np.array([0.0, 0.0, 1.2], np.float16), (total, 1))
    for s in ("left", "right"):
        data[width_key(s)] = np.linspace(0, 0.08, total, dtype=np.float32)[:, None]
    return Dataset(data, np.array([10, total]))


def test_rotvec_matches_axis_angle() -> None:
    R = rotvec_to_mat(np.array([[0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.0]]))
    np.testing.assert_allclose(R[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(R[1], np.eye(3))
    rv = np.array([0.3, -0.2, 0.5])
    q = mat_to_quat(rotvec_to_mat(rv))
    np.testing.assert_allclose(2 * np.arccos(q[0]), np.linalg.norm(rv), atol=1e-9)


def test_intrinsics_are_fitted_from_the_pointmap() -> None:
    np.testing.assert_allclose(fit_intrinsics(pointmap(0.3).astype(np.float32)), K, atol=0.05)
    assert fit_intrinsics(np.zeros((8, 8, 3), np.float32)) is None


def test_an_episode_draws_cameras_paths_look_at_and_the_arm_mask() -> None:
    ds = dataset()
    spy = RecordingSpy()
    s = draw_episode(spy, ds, 1, DrawConfig(robot=False, image_hz=1000, points_hz=1000, points_grid=32))  # type: ignore[arg-type]
    assert s.steps == N and not s.missing
    assert s.drawn["image/head"] == N and s.drawn["points"] == N
    layout = episode_layout(ds)
    assert layout["head"] == paths.cam("head") and layout["wrist_left"] == "cams/wrist_left"
    # the whole left path of episode 1 (not episode 0) is drawn once, statically
    left = spy.at(f"{paths.PATHS}/left", rr.LineStrips3D)
    assert len(left) == 1 and left[0].static
    np.testing.assert_allclose(array(left[0].entity.strips)[0][:, 1], np.linspace(0, 0.1, 40)[10:], atol=1e-6)
    # the look-at (0, 0, 1.2 m) lies on the optical axis: over the image it is at the principal point
    uv = array(spy.last(f"{paths.cam('head')}/look_at", rr.Points2D).positions)[0]
    np.testing.assert_allclose(uv, K[:2, 2], atol=0.1)
    np.testing.assert_allclose(array(spy.last(f"{paths.TARGETS}/look_at", rr.Points3D).positions)[0][2], 1.2, atol=1e-3)
    masked = array(spy.last(f"{paths.HEAD_POINTS}/arm_masked", rr.Points3D).positions)
    kept = array(spy.last(f"{paths.HEAD_POINTS}/scene", rr.Points3D).positions)
    assert len(masked) > 0 and np.all(masked[:, 2] < 0.8) and np.all(kept[:, 2] >= 0.8)
    # timelines: the step index and time at 60 Hz
    last = spy.at(f"{paths.PLOTS}/gripper/left/measured", rr.Scalars)[-1]
    assert last.time[paths.STEP_TIMELINE] == N - 1
    assert last.time[paths.TIMELINE] == np.timedelta64(round((N - 1) * 1e9 / 60), "ns")


def test_missing_keys_are_reported_not_guessed() -> None:
    ds = dataset()
    del ds.data[POINTMAP]  # type: ignore[attr-defined]
    del ds.data["camera_left_main_rgb"]  # type: ignore[attr-defined]
    spy = RecordingSpy()
    s = draw_episode(spy, ds, 0, DrawConfig(robot=False))  # type: ignore[arg-type]
    assert set(s.missing) == {POINTMAP, "camera_left_main_rgb"}
    assert any(lvl == "WARN" and POINTMAP in text for lvl, text in spy.texts())
    assert episode_layout(ds)["head"] == "cams/head"  # no pointmap: no intrinsics, the head stays a 2D view


def test_episode_index_is_checked() -> None:
    with pytest.raises(DatasetError, match="episode 2 out of range"):
        dataset().bounds(2)
