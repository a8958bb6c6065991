"""Simulated cameras: pinhole intrinsics, OpenCV-convention extrinsics, and headless rendering.

Conventions. MuJoCo cameras look along their -z axis with +y up; ``CameraFrame`` uses OpenCV (x right, y down,
z forward), so ``R_cv = R_mujoco @ diag(1, -1, -1)``. MuJoCo renders a symmetric frustum with square pixels:
``fy = fx = (H / 2) / tan(fovy / 2)``; pixel ``(u, v)`` covers ``[u, u + 1)`` so its centre, the integer coordinate
that ``common.pointmap`` uses, puts the principal point at ``((W - 1) / 2, (H - 1) / 2)``.

With ``calibration:`` set in the sim config, cameras are placed from the robot's calibration file
(``calibrated_rig``): the same mounts, stereo baseline and letterboxed training views as the camera driver.

Rendering uses ``mujoco.Renderer`` (``MUJOCO_GL=egl`` headless), one renderer per resolution, always from the
thread that created it (the GL context belongs to that thread).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from common.calibration import View, load_calibration
from common.camera_geometry import letterbox, output_T_link_camera, rectify_pair, view_intrinsics
from common.errors import ModelError
from common.geometry import T_inv, T_to_pose7, make_T, mat_to_quat
from common.schemas import Intrinsics
from services.sim.render_profile import Profile, bilinear_textures, scene_flags

R_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])
R_MJ_TO_CV.setflags(write=False)
_CULL_MARGIN_M = 0.05  # added to every geom's bounding radius before it counts as out of view


def pinhole_intrinsics(width: int, height: int, fovy_deg: float) -> Intrinsics:
    """Intrinsics of a MuJoCo camera rendered at ``width`` x ``height``."""
    f = 0.5 * height / np.tan(np.deg2rad(fovy_deg) / 2.0)
    return Intrinsics(width=width, height=height, fx=f, fy=f, cx=(width - 1) / 2.0, cy=(height - 1) / 2.0)


def T_world_camera_cv(data: mujoco.MjData, cam_id: int) -> np.ndarray:
    """4x4 pose of the camera's OpenCV optical frame in the world (odometry) frame."""
    R = data.cam_xmat[cam_id].reshape(3, 3) @ R_MJ_TO_CV
    return make_T(R, data.cam_xpos[cam_id].copy())


def T_world_body(data: mujoco.MjData, body_id: int) -> np.ndarray:
    return make_T(data.xmat[body_id].reshape(3, 3).copy(), data.xpos[body_id].copy())


def T_base_camera_pose7(data: mujoco.MjData, cam_id: int, base_body: int) -> np.ndarray:
    """The camera's optical frame in the robot base frame, as a 7-vector (what ``CameraFrame`` carries)."""
    return T_to_pose7(T_inv(T_world_body(data, base_body)) @ T_world_camera_cv(data, cam_id))


@dataclass
class RenderResult:
    rgb: np.ndarray | None  # (H, W, 3) uint8
    depth: np.ndarray | None  # (H, W) float32 metres, 0 = no measurement
    ms: float  # wall time spent rendering


class _Renderer(mujoco.Renderer):
    """``mujoco.Renderer`` plus RGB and metric depth from one pass: the colour pass fills the depth buffer too,
    so reading both saves the second (segmentation-mode) pass ``render()`` makes for depth. The depth is
    converted exactly as ``render()`` does in depth mode (reverse-Z, float32 frustum coefficients, float64 math);
    where the two differ is only beyond ``far``-range background (``tests/sim/test_cameras.py`` checks the
    result against the two passes bit for bit after the masking ``CameraRenderer`` applies).

    Per frame it reads into scratch buffers of its own (one set per renderer, used on the render thread only) and
    writes each result once, already flipped and C-contiguous, into a fresh array: ``render()`` flips in place
    (an overlapping copy, i.e. two) and the float64 conversion allocates three full-size temporaries; a flipped
    view would be copied again by the encoder."""

    def _scratch(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = getattr(self, "_scratch_buffers", None)
        if s is None:
            h, w = self._height, self._width
            s = (np.empty((h, w, 3), np.uint8), np.empty((h, w), np.float32), np.empty((h, w), np.float64))
            self._scratch_buffers = s
        return s

    def bilinear_textures(self) -> int:
        """Sample every 2D texture bilinearly from its nearest mipmap level (``GL_LINEAR_MIPMAP_NEAREST``) instead
        of the trilinear filter MuJoCo uploads it with; MuJoCo sets a texture's filter only at upload, so this
        holds for the renderer's life. Returns the number of textures changed; raises if GL did not take it."""
        from OpenGL import GL  # mujoco's EGL/OSMesa backends use PyOpenGL: the same library and context

        if self._mjr_context is None:
            raise RuntimeError("bilinear_textures cannot be called after close.")
        if self._gl_context:
            self._gl_context.make_current()
        n = 0
        for t in range(self._model.ntex):
            if self._model.tex_type[t] != mujoco.mjtTexture.mjTEXTURE_2D:
                continue
            GL.glBindTexture(GL.GL_TEXTURE_2D, int(self._mjr_context.texture[t]))
            GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER, GL.GL_LINEAR_MIPMAP_NEAREST)
            got = int(GL.glGetTexParameteriv(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_MIN_FILTER))
            if got != GL.GL_LINEAR_MIPMAP_NEAREST:
                raise RuntimeError(f"texture {self._model.texture(t).name!r}: GL kept min filter {got:#x}")
            n += 1
        GL.glBindTexture(GL.GL_TEXTURE_2D, 0)
        return n

    def _draw(self) -> None:
        if self._mjr_context is None:
            raise RuntimeError("render cannot be called after close.")
        if self._gl_context:
            self._gl_context.make_current()
        mujoco.mjr_render(self._rect, self._scene, self._mjr_context)

    def render_rgb(self) -> np.ndarray:
        """What ``render()`` gives in colour mode (the same pixels), with one copy instead of three."""
        raw, _, _ = self._scratch()
        self._draw()
        mujoco.mjr_readPixels(raw, None, self._rect, self._mjr_context)
        return raw[::-1].copy()  # EGL/OSMesa images come bottom row first, as render() flips

    def render_rgb_depth(self) -> tuple[np.ndarray, np.ndarray]:
        raw_rgb, raw_depth, z64 = self._scratch()
        self._draw()
        mujoco.mjr_readPixels(raw_rgb, raw_depth, self._rect, self._mjr_context)
        extent = self._model.stat.extent
        zfar = np.float32(self._model.vis.map.zfar * extent)
        znear = np.float32(self._model.vis.map.znear * extent)
        c_coef = -(zfar + znear) / (zfar - znear)
        d_coef = -(np.float32(2) * zfar * znear) / (zfar - znear)
        c_coef = np.float32(-0.5) * c_coef - np.float32(0.5)
        d_coef = np.float32(-0.5) * d_coef
        # render()'s d_coef / (depth.astype(float64) + c_coef), cast to float32: the same float64 operations, in place
        np.add(raw_depth, c_coef, out=z64, dtype=np.float64)
        np.divide(d_coef, z64, out=z64, dtype=np.float64)
        depth = np.empty(raw_depth.shape, np.float32)
        np.copyto(depth, z64[::-1], casting="same_kind")
        return raw_rgb[::-1].copy(), depth


def geoms_out_of_view(
    model: mujoco.MjModel, data: mujoco.MjData, cam_id: int, width: int, height: int, margin_m: float = _CULL_MARGIN_M
) -> np.ndarray | None:
    """Per geom: whether its bounding sphere (``geom_rbound`` + ``margin_m``) lies wholly outside the view frustum of
    model camera ``cam_id`` rendered at ``width`` x ``height`` (symmetric, ``cam_fovy``), i.e. it cannot put a
    fragment in the image; planes (``rbound`` 0: infinite) never are. None for a camera whose frustum is not the
    plain ``fovy`` one (sensor size / intrinsics set, orthographic)."""
    if model.cam_sensorsize[cam_id].any() or model.cam_projection[cam_id] != 0:
        return None
    R = data.cam_xmat[cam_id].reshape(3, 3)
    p = (data.geom_xpos - data.cam_xpos[cam_id]) @ R  # camera frame: x right, y up, looking along -z
    depth = -p[:, 2]
    ty = np.tan(np.deg2rad(model.cam_fovy[cam_id]) / 2.0)
    ax, ay = np.arctan(ty * width / height), np.arctan(ty)
    r = model.geom_rbound + margin_m
    # signed distances outside the four side planes (through the optical centre) and the plane of the camera
    out = np.abs(p[:, 0]) * np.cos(ax) - depth * np.sin(ax) > r
    out |= np.abs(p[:, 1]) * np.cos(ay) - depth * np.sin(ay) > r
    out |= depth < -r
    out &= model.geom_rbound > 0
    return out


class CameraRenderer:
    """Renders named model cameras (RGB and/or metric z-depth) with the profile's scene flags.

    ``cull`` (default: on with the light profile): geoms wholly outside a camera's view (``geoms_out_of_view``)
    are left out of its scene, so MuJoCo neither draws them nor llvmpipe transforms their vertices (a wrist
    camera sees ~20 of the ~70 drawn geoms: 3.5 -> 1.7 ms of render-thread CPU per 224x224 frame). A geom that
    cannot reach any pixel changes none, so the images are the same bit for bit (``tests/sim/test_cameras.py``);
    only without shadows and reflections (a geom out of view can cast or mirror into it), i.e. not with the full
    profile. The geoms are left out by moving them to a hidden group for the ``update_scene`` call only, on the
    render thread (nothing else reads ``geom_group`` once the model is built).

    ``bilinear`` (default: on with the light profile, ``render_profile.bilinear_textures``): 2D textures sampled
    bilinearly from the nearest mipmap level instead of trilinearly (nearly the same pixels, see there)."""

    def __init__(
        self,
        model: mujoco.MjModel,
        profile: Profile,
        *,
        single_pass: bool = True,
        cull: bool | None = None,
        bilinear: bool | None = None,
    ) -> None:
        self.model = model
        self.profile = profile
        self.single_pass = single_pass  # RGB + depth from one pass (``_Renderer.render_rgb_depth``)
        self.cull = profile == "light" if cull is None else cull
        if self.cull and profile == "full":
            raise ValueError("culling geoms out of view changes images with shadows and reflections (full profile)")
        self.bilinear = bilinear_textures(profile) if bilinear is None else bilinear
        if self.bilinear and profile == "full":
            raise ValueError("the full profile renders textures as modelled (trilinear)")
        self._renderers: dict[tuple[int, int], _Renderer] = {}

    def _renderer(self, width: int, height: int) -> _Renderer:
        key = (width, height)
        r = self._renderers.get(key)
        if r is None:
            r = _Renderer(self.model, height=height, width=width)
            for flag, on in scene_flags(self.profile).items():
                r.scene.flags[flag] = on
            if self.bilinear:
                r.bilinear_textures()
            self._renderers[key] = r
        return r

    def render(
        self,
        data: mujoco.MjData,
        camera: str,
        width: int,
        height: int,
        *,
        rgb: bool = True,
        depth: bool = False,
        max_depth_m: float = np.inf,
    ) -> RenderResult:
        t0 = time.perf_counter()
        r = self._renderer(width, height)
        self._update_scene(r, data, camera, width, height)
        img = None
        dep = None
        if rgb and depth and self.single_pass:
            img, dep = r.render_rgb_depth()
        elif rgb and not depth and self.single_pass:
            img = r.render_rgb()
        else:
            if rgb:
                r.disable_depth_rendering()
                img = r.render()
            if depth:
                r.enable_depth_rendering()
                dep = r.render()
                r.disable_depth_rendering()
        if dep is not None:
            far = self.model.vis.map.zfar * self.model.stat.extent
            dep[(dep >= far * 0.999) | (dep > max_depth_m) | ~np.isfinite(dep)] = 0.0
        return RenderResult(img, dep, (time.perf_counter() - t0) * 1e3)

    def _update_scene(self, r: _Renderer, data: mujoco.MjData, camera: str, width: int, height: int) -> None:
        out = None
        if self.cull:
            cam_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
            if cam_id < 0:
                raise ModelError(f"the model has no camera {camera!r}")
            out = geoms_out_of_view(self.model, data, cam_id, width, height)
        if out is None or not out.any():
            r.update_scene(data, camera=camera)
            return
        groups = self.model.geom_group
        kept = groups[out].copy()
        groups[out] = int(np.flatnonzero(r._scene_option.geomgroup == 0)[0])
        try:
            r.update_scene(data, camera=camera)
        finally:
            groups[out] = kept

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


def add_depth_noise(depth: np.ndarray, std_m: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise on valid pixels; a pixel pushed to <= 0 becomes 'no measurement' (0)."""
    if std_m <= 0:
        return depth
    out = depth.copy()
    valid = out > 0
    out[valid] += rng.normal(0.0, std_m, int(valid.sum())).astype(np.float32)
    out[out < 0] = 0.0
    return out


# ------------------------------------------------------------------------------------------ calibrated rig
@dataclass(frozen=True)
class RigCamera:
    """A sim camera placed from the robot's calibration file: rendered at ``width`` x ``height`` (the view's
    content rows) with a symmetric frustum, published letterboxed to ``view`` with ``view_intrinsics``."""

    name: str
    body: str
    T_body_camera: np.ndarray  # OpenCV optical frame in the body frame
    view: View

    @property
    def width(self) -> int:
        return self.view.width

    @property
    def height(self) -> int:
        return self.view.inner_height

    @property
    def fovy_deg(self) -> float:
        return self.view.vfov_deg

    def intrinsics(self) -> Intrinsics:
        return view_intrinsics(self.view)

    def letterbox(self, a: np.ndarray | None) -> np.ndarray | None:
        return None if a is None else letterbox(a, self.view)


def calibrated_rig(path: str, head_right: str = "head_right") -> dict[str, RigCamera]:
    """Camera id -> placement from a calibration file (``common.calibration``): the outputs ``head`` (the
    rectified left camera of its stereo pair; ``head_right`` = the rectified right one, ``baseline`` along +x),
    ``wrist_left`` and ``wrist_right``. Sim and robot then share mounts, baseline and published geometry."""
    calib = load_calibration(path)
    rig: dict[str, RigCamera] = {}
    for name in ("head", "wrist_left", "wrist_right"):
        link, T = output_T_link_camera(calib, name)
        o = calib.output(name)
        rig[name] = RigCamera(name, link, T, o.view)
        if o.stereo is not None:
            pair = calib.pair(o.stereo)
            rect = rectify_pair(calib.camera(pair.left), calib.camera(pair.right), pair)
            rig[head_right] = RigCamera(
                head_right, link, T @ make_T(np.eye(3), np.array([rect.baseline_m, 0, 0])), o.view
            )
    return rig


def add_rig_cameras(spec: mujoco.MjSpec, rig: dict[str, RigCamera]) -> None:
    """Add the rig's cameras to the model (MuJoCo cameras look along their -z: ``R_mj = R_cv @ diag(1,-1,-1)``)."""
    for cam in rig.values():
        body = spec.body(cam.body)
        if body is None:
            raise ModelError(f"calibration mounts camera {cam.name!r} on {cam.body!r}, which the model lacks")
        c = body.add_camera()
        c.name = cam.name
        c.pos = cam.T_body_camera[:3, 3].copy()
        c.quat = mat_to_quat(cam.T_body_camera[:3, :3] @ R_MJ_TO_CV)
        c.fovy = cam.fovy_deg
        c.resolution = np.array([cam.width, cam.height], dtype=float)
