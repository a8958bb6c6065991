"""MuJoCo cameras with exact pinhole intrinsics (``mjcf.set_intrinsics``), at the written and at other sizes, and
the depth render as z-depth: what the JSON's intrinsics must describe."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from simhuman.mjcf import set_intrinsics
from simhuman.rig import scale_intrinsics

W, H = 320, 240
K = np.array([[260.0, 0.0, 150.3], [0.0, 258.0, 125.8], [0.0, 0.0, 1.0]])  # off-centre, fx != fy
POINTS = np.array([[0.3, 0.2, 2.0], [-0.45, -0.1, 1.5], [0.0, 0.0, 1.0], [0.5, -0.35, 2.5]])  # OpenCV camera frame


def _scene(with_plane: bool = False) -> tuple[mujoco.MjModel, mujoco.MjData]:
    s = mujoco.MjSpec()
    s.visual.global_.offwidth, s.visual.global_.offheight = 640, 480
    s.stat.extent = 2.0
    s.visual.map.znear = 0.005
    c = s.worldbody.add_camera()
    c.name = "cam"  # MuJoCo camera axes: x right, y up, looking along -z (= ARKit's)
    set_intrinsics(c, K, (W, H))
    light = s.worldbody.add_light()
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.dir = np.array([0.0, 0.0, -1.0])
    if with_plane:
        g = s.worldbody.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = np.array([3.0, 3.0, 0.01])
        g.pos = np.array([0.0, 0.0, -1.7 - 0.01])  # front face 1.7 m ahead
        g.quat = np.array([1.0, 0.0, 0.0, 0.0])
    else:
        for p in POINTS:
            g = s.worldbody.add_geom()
            g.type = mujoco.mjtGeom.mjGEOM_SPHERE
            g.size = np.array([0.012 * p[2], 0.0, 0.0])
            g.pos = np.array([p[0], -p[1], -p[2]])  # OpenCV -> MuJoCo camera axes
            g.rgba = np.array([1.0, 1.0, 1.0, 1.0])
    m = s.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    return m, d


def _blobs(img: np.ndarray) -> np.ndarray:
    """Intensity-weighted centroids of the bright blobs (pixel-centre coordinates)."""
    import cv2

    g = img[..., 0].astype(np.float64)
    n, lab = cv2.connectedComponents((g > 20).astype(np.uint8))
    v, u = np.mgrid[0 : g.shape[0], 0 : g.shape[1]]
    out = []
    for k in range(1, n):
        w = g * (lab == k)
        out.append([(w * u).sum() / w.sum(), (w * v).sum() / w.sum()])
    return np.array(out)


@pytest.mark.parametrize("size", [(W, H), (200, 150), (640, 480)])
def test_spheres_project_where_the_intrinsics_say(size: tuple[int, int]) -> None:
    m, d = _scene()
    with mujoco.Renderer(m, size[1], size[0]) as r:
        r.update_scene(d, camera="cam")
        img = r.render()
    Ks = scale_intrinsics(K, (W, H), size)
    uv = (POINTS @ Ks.T)[:, :2] / POINTS[:, 2:]
    found = _blobs(img)
    assert len(found) == len(POINTS)
    for p in uv:
        err = np.min(np.linalg.norm(found - p, axis=1))
        assert err < 0.25 * size[0] / W + 0.1, (size, p, found)


def test_depth_render_is_z_depth() -> None:
    m, d = _scene(with_plane=True)
    with mujoco.Renderer(m, H, W) as r:
        r.enable_depth_rendering()
        r.update_scene(d, camera="cam")
        depth = r.render()
    # a plane 1.7 m ahead, perpendicular to the optical axis: every pixel's z-depth is 1.7 (not the ray length)
    assert np.allclose(depth, 1.7, atol=1e-3)
