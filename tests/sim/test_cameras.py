"""Camera intrinsics and extrinsics agree with the rendered images: a known plane seen by the head camera is
recovered exactly (rendered depth) or within a stated tolerance (SGBM stereo); conventions are OpenCV."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
import pytest

from common.geometry import T_inv, make_T, pose7_to_T
from common.pointmap import valid_points
from services.sim.cameras import T_base_camera_pose7, add_depth_noise, pinhole_intrinsics
from services.sim.config import READY_POSE_DEG, StereoConfig
from services.sim.frames import CameraImages
from services.sim.plant import SimPlant
from simscene import Scene, StartPose
from tests.sim.conftest import sim_config, small_cameras

WALL_NORMAL = np.array([-0.94, 0.2, 0.28])  # faces the robot, tilted in yaw and pitch
WALL_POINT = np.array([1.1, 0.0, 1.3])  # on the wall's front face
LEVEL_NECK = {"head_1": 0.0}  # look straight ahead: the arms stay out of the head camera's view
DEPTH_EXACT_M = 1e-5  # rendered depth vs ray-plane intersection (float32 depth, reverse-Z; measured 4e-7)
SGBM_MEDIAN_REL = 0.01  # SGBM: median |error| / depth
SGBM_P90_REL = 0.03
SGBM_MIN_VALID = 0.6  # fraction of pixels with a depth (the left border the search cannot cover is empty)


class WallScene(Scene):
    """A large planar wall with random texture in front of the robot (test fixture, not a task)."""

    name = "wall"

    def build(self, spec: mujoco.MjSpec) -> None:
        rng = np.random.default_rng(7)
        tex = spec.add_texture()
        tex.name = "wall_noise"
        tex.type = mujoco.mjtTexture.mjTEXTURE_2D
        tex.width = tex.height = 256
        tex.nchannel = 3
        tex.data = np.repeat(rng.integers(0, 256, (256, 256, 1), dtype=np.uint8), 3, axis=2).tobytes()
        mat = spec.add_material()
        mat.name = "wall_noise"
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        n = WALL_NORMAL / np.linalg.norm(WALL_NORMAL)
        x = np.cross([0.0, 0.0, 1.0], n)
        x /= np.linalg.norm(x)
        R = np.stack([x, np.cross(n, x), n], axis=1)  # box z = wall normal
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, R.ravel())
        g = spec.worldbody.add_geom()
        g.type = mujoco.mjtGeom.mjGEOM_BOX
        g.size = np.array([3.0, 3.0, 0.01])
        g.pos = WALL_POINT - 0.01 * n
        g.quat = q
        g.material = mat.name
        g.contype = g.conaffinity = 0

    def randomize(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> StartPose:
        return StartPose()


def _wall_plant(**kw: object) -> SimPlant:
    cfg = sim_config(**kw)
    cfg.joints.initial_deg.update(LEVEL_NECK)
    return SimPlant(cfg, scene=WallScene())


@pytest.fixture(scope="module")
def wall_plant() -> Iterator[SimPlant]:
    p = _wall_plant(cameras=small_cameras(width=96, height=64, fovy_deg=80.0))
    yield p
    p.close()


def _T_world_camera(plant: SimPlant, img: CameraImages) -> np.ndarray:
    return pose7_to_T(plant.base_pose()) @ pose7_to_T(img.T_base_camera)


def _expected_depth(plant: SimPlant, img: CameraImages) -> np.ndarray:
    """Ray-plane intersection per pixel centre, from the published intrinsics and extrinsics."""
    T = _T_world_camera(plant, img)
    n = WALL_NORMAL / np.linalg.norm(WALL_NORMAL)
    n_c = T[:3, :3].T @ n
    d_c = float(n @ (WALL_POINT - T[:3, 3]))
    K = img.intrinsics
    u, v = np.meshgrid(np.arange(K.width), np.arange(K.height))
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, dtype=float)], axis=-1)
    return d_c / (rays @ n_c)


def test_intrinsics_match_mujoco_projection() -> None:
    K = pinhole_intrinsics(640, 480, 90.0)
    assert K.fy == pytest.approx(240.0) and K.fx == K.fy
    assert (K.cx, K.cy) == (319.5, 239.5)


def test_rendered_depth_of_a_known_plane_is_exact(wall_plant: SimPlant) -> None:
    """Every pixel's depth equals the ray-plane intersection computed from intrinsics + T_base_camera."""
    img = wall_plant.capture("head")[0]
    assert img.depth is not None and img.depth.shape == (64, 96)
    want = _expected_depth(wall_plant, img)
    assert (img.depth > 0).all()
    assert np.abs(img.depth - want).max() < DEPTH_EXACT_M
    # Not a trivial fronto-parallel plane: depth varies by decimetres across the image.
    assert want.max() - want.min() > 0.2


def test_pointmap_lies_on_the_plane_in_the_world(wall_plant: SimPlant) -> None:
    """Pointmap (camera frame) -> base (T_base_camera) -> world (base_pose): every point is on the wall."""
    img = wall_plant.capture("head")[0]
    assert img.pointmap is not None and img.pointmap.dtype == np.float32
    assert valid_points(img.pointmap).all()
    T = _T_world_camera(wall_plant, img)
    pts = img.pointmap.reshape(-1, 3).astype(np.float64) @ T[:3, :3].T + T[:3, 3]
    n = WALL_NORMAL / np.linalg.norm(WALL_NORMAL)
    assert np.abs((pts - WALL_POINT) @ n).max() < 1e-4


def test_head_camera_axes_follow_opencv(plant: SimPlant) -> None:
    """At the start posture (neck tilted 30 deg down) the head camera's z looks forward and down, x points to
    the robot's right, y down; the right camera sits one baseline along the left camera's +x."""
    T_left = _T_base_cam(plant, "head")
    z, x, y = T_left[:3, 2], T_left[:3, 0], T_left[:3, 1]
    tilt = np.deg2rad((READY_POSE_DEG | plant.cfg.joints.initial_deg)["head_1"] + plant.cfg.mounts.head_pitch_deg)
    np.testing.assert_allclose(z, (np.cos(tilt), 0.0, -np.sin(tilt)), atol=0.02)
    np.testing.assert_allclose(x, (0.0, -1.0, 0.0), atol=0.02)
    assert y[2] < -0.8
    rel = T_inv(T_left) @ _T_base_cam(plant, "head_right")
    np.testing.assert_allclose(rel[:3, 3], (plant.cfg.stereo.baseline_m, 0.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(rel[:3, :3], np.eye(3), atol=1e-9)


def _T_base_cam(plant: SimPlant, cam: str) -> np.ndarray:
    return pose7_to_T(T_base_camera_pose7(plant.data, plant.idx.cameras[cam], plant.idx.base_body))


@pytest.mark.parametrize(("cam", "tcp"), [("wrist_left", 0), ("wrist_right", 1)])
def test_wrist_camera_looks_along_the_fingers(plant: SimPlant, cam: str, tcp: int) -> None:
    """The TCP (between the fingertips) is in front of the wrist camera, centred left-right, below the centre."""
    img = plant.capture(cam)[0]
    d = plant.data
    T_world_base = make_T(d.xmat[plant.idx.base_body].reshape(3, 3), d.xpos[plant.idx.base_body])
    T_world_cam = T_world_base @ pose7_to_T(img.T_base_camera)
    p = T_inv(T_world_cam) @ np.append(d.site_xpos[plant.idx.tcp_sites[tcp]], 1.0)
    K = img.intrinsics
    u, v = K.fx * p[0] / p[2] + K.cx, K.fy * p[1] / p[2] + K.cy
    assert 0.05 < p[2] < 0.2
    assert abs(u - K.cx) < 0.05 * K.width
    assert K.cy < v < K.height


def test_sgbm_depth_recovers_the_plane() -> None:
    """The stereo path (render the pair, OpenCV SGBM, depth = f B / d) finds the wall within SGBM_* limits."""
    p = _wall_plant(
        cameras=small_cameras(width=320, height=240, fovy_deg=80.0),
        stereo=StereoConfig(depth_source="sgbm", baseline_m=0.12, num_disparities=48, publish_right=True),
    )
    try:
        imgs = p.capture("head")
        left, right = imgs
        assert right.camera_id == "head_right" and right.rgb is not None
        assert left.depth is not None
        want = _expected_depth(p, left)
        ok = left.depth > 0
        assert ok.mean() > SGBM_MIN_VALID
        rel = np.abs(left.depth[ok] - want[ok]) / want[ok]
        assert np.median(rel) < SGBM_MEDIAN_REL
        assert np.percentile(rel, 90) < SGBM_P90_REL
        assert left.pointmap is not None
        np.testing.assert_array_equal(valid_points(left.pointmap), ok)
    finally:
        p.close()


def test_depth_noise_has_the_configured_spread() -> None:
    rng = np.random.default_rng(0)
    depth = np.full((200, 200), 1.5, dtype=np.float32)
    depth[:10] = 0.0  # no measurement stays no measurement
    noisy = add_depth_noise(depth, 0.01, rng)
    assert noisy.dtype == np.float32
    assert (noisy[:10] == 0).all()
    err = noisy[10:] - 1.5
    assert abs(err.std() - 0.01) < 0.0005 and abs(err.mean()) < 0.0005
    assert add_depth_noise(depth, 0.0, rng) is depth


def test_plant_applies_depth_noise() -> None:
    """The configured std (the paper's 10 mm) shows up in the published depth, seeded."""
    p = _wall_plant(cameras=small_cameras(width=96, height=64, fovy_deg=80.0, depth_noise_std_m=0.01))
    try:
        img = p.capture("head")[0]
        assert img.depth is not None
        err = img.depth - _expected_depth(p, img)
        assert 0.008 < err.std() < 0.012
        p.reset()
        again = p.capture("head")[0]
        assert again.depth is not None
        np.testing.assert_array_equal(again.depth, img.depth)  # same seed, same noise
    finally:
        p.close()


def test_one_pass_rgb_and_depth_equal_the_two_passes(plant: SimPlant) -> None:
    """The single-pass RGB + depth is bit for bit what mujoco.Renderer's colour pass and depth pass give."""
    from services.sim.cameras import CameraRenderer

    def both(single: bool) -> tuple[np.ndarray, np.ndarray]:
        r = CameraRenderer(plant.model, plant.cfg.render_profile, single_pass=single)
        try:
            w, h = plant.render_size("head")
            out = r.render(plant.data, "head", w, h, rgb=True, depth=True, max_depth_m=8.0)
            assert out.rgb is not None and out.depth is not None
            return out.rgb, out.depth
        finally:
            r.close()

    def run() -> None:
        (rgb1, d1), (rgb2, d2) = both(True), both(False)
        assert rgb1.tobytes() == rgb2.tobytes() and d1.tobytes() == d2.tobytes()
        assert (d1 > 0).mean() > 0.3  # the scene is in view

    plant._render_pool.submit(run).result()  # GL contexts live on the render thread


def test_culling_geoms_out_of_view_changes_no_pixel() -> None:
    """Leaving out the geoms a camera cannot see (``CameraRenderer(cull=True)``, the light profile's default)
    gives the same RGB and depth bit for bit, in the laundry scene from varied robot postures, while it does
    leave geoms out (else the test would check nothing)."""
    from services.sim.cameras import CameraRenderer, geoms_out_of_view

    p = SimPlant(sim_config(scene="laundry", cameras=small_cameras(width=96, height=72)))
    rng = np.random.default_rng(5)
    culled = 0

    def run() -> None:
        nonlocal culled
        on = CameraRenderer(p.model, "light", cull=True)
        off = CameraRenderer(p.model, "light", cull=False)
        try:
            for k in range(6):
                q = p.initial_q + rng.uniform(-0.4, 0.4, p.initial_q.shape)
                p.set_joint_positions(dict(zip(p.state().joint_names, q, strict=True)))
                p.set_base_pose(float(rng.uniform(-0.3, 0.3)), float(rng.uniform(-0.3, 0.3)), float(k))
                for cam in ("head", "wrist_left", "wrist_right"):
                    w, h = p.render_size(cam)
                    out = geoms_out_of_view(p.model, p.data, p.idx.cameras[cam], w, h)
                    assert out is not None
                    culled += int(out.sum())
                    a = on.render(p.data, cam, w, h, rgb=True, depth=True, max_depth_m=8.0)
                    b = off.render(p.data, cam, w, h, rgb=True, depth=True, max_depth_m=8.0)
                    assert a.rgb is not None and b.rgb is not None and a.depth is not None and b.depth is not None
                    assert a.rgb.tobytes() == b.rgb.tobytes(), (k, cam)
                    assert a.depth.tobytes() == b.depth.tobytes(), (k, cam)
                    assert (b.rgb != b.rgb[0, 0]).any()  # something is in view
        finally:
            on.close()
            off.close()

    try:
        p.on_render_thread(run)
    finally:
        p.close()
    assert culled > 100
    with pytest.raises(ValueError, match="full profile"):
        CameraRenderer(p.model, "full", cull=True)


BILINEAR_MEAN_ABS = 0.5  # mean |RGB difference| per channel vs trilinear (measured 0.13-0.19 at 512x512, laundry)
BILINEAR_FRAC_OFF = 0.01  # pixels off by more than 8 levels in a channel (measured 0.14-0.2 %)
FLOOR_CHECKER_RGB = ((51, 76, 102), (25, 38, 51))  # the model's floor texture (rgb1, rgb2) as texels


def floor_mask(model: mujoco.MjModel, data: mujoco.MjData, cam: str, depth: np.ndarray, near_m: float) -> np.ndarray:
    """Pixels whose rendered depth puts them on the floor plane (world z = 0, within 5 mm) nearer than ``near_m``."""
    from common.pointmap import depth_to_pointmap
    from services.sim.cameras import T_world_camera_cv

    h, w = depth.shape
    K = pinhole_intrinsics(w, h, float(model.cam_fovy[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam)]))
    pts = depth_to_pointmap(depth, K)
    T = T_world_camera_cv(data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, cam))
    z = pts @ T[:3, :3].T[:, 2] + T[2, 3]
    return (depth > 0) & (depth < near_m) & (np.abs(z) < 0.005)


def test_bilinear_textures_keep_depth_and_nearly_every_pixel() -> None:
    """The light profile samples textures bilinearly from the nearest mipmap level (cheaper on llvmpipe): against
    MuJoCo's trilinear filter the depth is bit for bit the same and RGB within the stated tolerance, from varied
    postures in the laundry scene (textured floor, table and cloth); the floor's checker is still drawn where the
    floor is (floor pixels hold its two colours, both of them); and the filter does change pixels (else the test
    would check nothing)."""
    from services.sim.cameras import CameraRenderer

    p = SimPlant(sim_config(scene="laundry", cameras=small_cameras(width=192, height=144)))
    rng = np.random.default_rng(3)
    changed = 0
    floor_px = {0: 0, 1: 0, "other": 0}

    def run() -> None:
        nonlocal changed
        bi = CameraRenderer(p.model, "light")
        tri = CameraRenderer(p.model, "light", bilinear=False)
        assert bi.bilinear and not tri.bilinear
        try:
            for k in range(5):
                q = p.initial_q + rng.uniform(-0.3, 0.3, p.initial_q.shape) * (np.arange(len(p.initial_q)) >= 6)
                p.set_joint_positions(dict(zip(p.state().joint_names, q, strict=True)))
                p.set_base_pose(float(rng.uniform(-0.4, 0.4)), float(rng.uniform(-0.4, 0.4)), float(k))
                w, h = p.render_size("head")
                a = bi.render(p.data, "head", w, h, rgb=True, depth=True, max_depth_m=8.0)
                b = tri.render(p.data, "head", w, h, rgb=True, depth=True, max_depth_m=8.0)
                assert a.rgb is not None and b.rgb is not None and a.depth is not None and b.depth is not None
                assert a.depth.tobytes() == b.depth.tobytes(), k
                d = np.abs(a.rgb.astype(int) - b.rgb.astype(int))
                assert d.mean() < BILINEAR_MEAN_ABS, (k, d.mean())
                assert (d.max(-1) > 8).mean() < BILINEAR_FRAC_OFF, (k, (d.max(-1) > 8).mean())
                changed += int((d > 0).sum())
                floor = a.rgb[floor_mask(p.model, p.data, "head", a.depth, 2.5)].astype(int)
                near = [np.abs(floor - np.array(c)).max(-1) <= 8 for c in FLOOR_CHECKER_RGB]
                floor_px[0] += int(near[0].sum())
                floor_px[1] += int(near[1].sum())
                floor_px["other"] += int((~near[0] & ~near[1]).sum())
        finally:
            bi.close()
            tri.close()

    try:
        p.on_render_thread(run)
    finally:
        p.close()
    assert changed > 0
    total = sum(floor_px.values())
    assert total > 1000 and floor_px[0] > 0.1 * total and floor_px[1] > 0.1 * total, floor_px
    assert floor_px["other"] < 0.15 * total, floor_px


def test_full_profile_keeps_trilinear_textures() -> None:
    from services.sim.cameras import CameraRenderer

    p = SimPlant(sim_config(render_profile="full"))
    try:
        assert not CameraRenderer(p.model, "full").bilinear
        with pytest.raises(ValueError, match="trilinear"):
            CameraRenderer(p.model, "full", bilinear=True)
    finally:
        p.close()


def _head_images(p: SimPlant, postures: list[tuple[np.ndarray, tuple[float, float, float]]]) -> list[tuple]:
    """Head RGB, depth and floor mask (within 2.5 m) at each (joint positions, base pose), on the render thread."""
    from services.sim.cameras import CameraRenderer

    def run() -> list[tuple]:
        r = CameraRenderer(p.model, p.cfg.render_profile)
        out = []
        try:
            for q, base in postures:
                p.set_joint_positions(dict(zip(p.state().joint_names, q, strict=True)))
                p.set_base_pose(*base)
                w, h = p.render_size("head")
                img = r.render(p.data, "head", w, h, rgb=True, depth=True, max_depth_m=8.0)
                assert img.rgb is not None and img.depth is not None
                out.append((img.rgb, img.depth, floor_mask(p.model, p.data, "head", img.depth, 2.5)))
        finally:
            r.close()
        return out

    return p.on_render_thread(run)


def test_plain_floor_keeps_depth_and_draws_one_colour() -> None:
    """``floor: plain`` draws the same floor box without its texture: depth bit for bit the textured floor's,
    the floor where it was, and there in one colour (the checker's mean, lit) instead of the checker's two."""
    cams = small_cameras(width=160, height=120)
    textured = SimPlant(sim_config(scene="laundry", cameras=cams))
    plain = SimPlant(sim_config(scene="laundry", cameras=cams, floor="plain"))
    rng = np.random.default_rng(4)
    q0 = textured.initial_q
    postures = [
        (q0 + rng.uniform(-0.2, 0.2, q0.shape) * (np.arange(len(q0)) >= 6), (0.1 * k, -0.1 * k, 0.7 * k))
        for k in range(4)
    ]
    try:
        a, b = _head_images(textured, postures), _head_images(plain, postures)
    finally:
        textured.close()
        plain.close()
    mean = (np.array(FLOOR_CHECKER_RGB[0]) + FLOOR_CHECKER_RGB[1]) / 2.0
    for (rgb_t, d_t, floor_t), (rgb_p, d_p, floor_p) in zip(a, b, strict=True):
        assert d_t.tobytes() == d_p.tobytes()
        assert floor_t.sum() > 500 and np.array_equal(floor_t, floor_p)
        px = rgb_p[floor_p].astype(float)
        assert np.abs(px - np.median(px, axis=0)).max(-1).mean() < 2.0  # one colour
        assert np.all(np.abs(np.median(px, axis=0) / mean - 1.0) < 0.35)  # the checker's mean, lit
        for c in FLOOR_CHECKER_RGB:
            assert (np.abs(px - np.array(c)).max(-1) <= 3).mean() < 0.01  # neither checker colour
        checker = rgb_t[floor_t].astype(float)
        assert np.abs(checker - np.median(checker, axis=0)).max(-1).mean() > 5.0  # where the textured one has two
