"""Exact synthetic images of textured planes (ChArUco boards, random texture) through a known camera model.

For tests and benchmarks: every output pixel's ray is found by undistorting its position with the camera's own
model (pinhole + OpenCV distortion, or fisheye), intersected with each plane, and the plane's texture is sampled
there; ``supersample`` x ``supersample`` rays per pixel are averaged (anti-aliasing). ``depth`` is the true
z-depth at each pixel centre. Nothing here is a fit: the geometry is known exactly, so calibration and stereo
results can be checked against it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from calibration.board import board_image, board_size_m
from common.calibration import BoardSpec, CameraIntrinsics
from common.geometry import T_inv

_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-10)


@dataclass
class Plane:
    """A textured rectangle: the plane z = 0 of ``T_world_plane``, texture pixel (0, 0) at the origin, x along
    the texture's columns, y along its rows, ``size_m`` = (width, height) covered by the texture."""

    T_world_plane: np.ndarray
    texture: np.ndarray  # (H, W) or (H, W, 3) uint8
    size_m: tuple[float, float]


def board_plane(spec: BoardSpec, T_world_board: np.ndarray, px_per_m: float = 6000.0) -> Plane:
    return Plane(T_world_board, board_image(spec, px_per_m), board_size_m(spec))


def random_texture(shape: tuple[int, int], rng: np.random.Generator, blur_px: float = 1.5) -> np.ndarray:
    """Blurred uniform noise (grey, uint8): a texture a block matcher can lock onto."""
    t = rng.uniform(0, 255, shape).astype(np.float32)
    t = cv2.GaussianBlur(t, (0, 0), blur_px)
    t = (t - t.min()) / max(1e-6, float(t.max() - t.min())) * 255.0
    return t.astype(np.uint8)


def pixel_rays(cam: CameraIntrinsics, supersample: int = 1) -> np.ndarray:
    """(H*s, W*s, 3) float64 rays (z = 1) in the camera frame through the centres of the supersampled pixels."""
    s = supersample
    u = (np.arange(cam.width * s) + 0.5) / s - 0.5
    v = (np.arange(cam.height * s) + 0.5) / s - 0.5
    uu, vv = np.meshgrid(u, v)
    pts = np.stack([uu.ravel(), vv.ravel()], axis=-1).reshape(-1, 1, 2)
    if cam.model == "fisheye":
        n = cv2.fisheye.undistortPoints(pts, cam.K(), cam.D(), criteria=_CRITERIA)
    else:
        n = cv2.undistortPoints(pts, cam.K(), cam.D(), R=None, P=None, criteria=_CRITERIA)
    n = n.reshape(cam.height * s, cam.width * s, 2)
    return np.concatenate([n, np.ones((*n.shape[:2], 1))], axis=-1)


def project(cam: CameraIntrinsics, pts_cam: np.ndarray) -> np.ndarray:
    """(N, 3) points in the camera frame -> (N, 2) pixels with the camera's model."""
    p = np.asarray(pts_cam, dtype=np.float64).reshape(-1, 1, 3)
    z = np.zeros(3)
    if cam.model == "fisheye":
        px, _ = cv2.fisheye.projectPoints(p, z, z, cam.K(), cam.D())
    else:
        px, _ = cv2.projectPoints(p, z, z, cam.K(), cam.D())
    return px.reshape(-1, 2)


@dataclass
class Rendered:
    image: np.ndarray  # (H, W, 3) uint8 RGB
    depth: np.ndarray | None  # (H, W) float32 z-depth (m) at pixel centres, 0 = background


@dataclass
class SyntheticCamera:
    """A camera model with its rays cached (undistorting every pixel is the expensive part)."""

    cam: CameraIntrinsics
    supersample: int = 2
    _rays: np.ndarray | None = field(default=None, repr=False)
    _centre_rays: np.ndarray | None = field(default=None, repr=False)

    def rays(self) -> np.ndarray:
        if self._rays is None:
            self._rays = pixel_rays(self.cam, self.supersample)
        return self._rays

    def centre_rays(self) -> np.ndarray:
        if self._centre_rays is None:
            self._centre_rays = self.rays() if self.supersample == 1 else pixel_rays(self.cam, 1)
        return self._centre_rays

    def render(
        self, T_world_cam: np.ndarray, planes: list[Plane], *, background: int = 110, depth: bool = False
    ) -> Rendered:
        img = _shade(self.rays(), T_world_cam, planes, background)
        s = self.supersample
        if s > 1:
            img = cv2.resize(img, (self.cam.width, self.cam.height), interpolation=cv2.INTER_AREA)
        img8 = np.clip(img + 0.5, 0, 255).astype(np.uint8)
        dep = _depth(self.centre_rays(), T_world_cam, planes) if depth else None
        return Rendered(np.repeat(img8[..., None], 3, axis=-1) if img8.ndim == 2 else img8, dep)


def _hits(rays: np.ndarray, T_world_cam: np.ndarray, plane: Plane) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(z-depth along each ray (inf = miss), plane x, plane y) for one plane."""
    T_pc = T_inv(plane.T_world_plane) @ T_world_cam
    R, o = T_pc[:3, :3], T_pc[:3, 3]
    d = rays @ R.T
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -o[2] / d[..., 2]
    x = o[0] + s * d[..., 0]
    y = o[1] + s * d[..., 1]
    w, h = plane.size_m
    ok = (s > 0) & (x >= 0) & (x <= w) & (y >= 0) & (y <= h)
    z = np.where(ok, s * rays[..., 2], np.inf)
    return z, x, y


def _shade(rays: np.ndarray, T_world_cam: np.ndarray, planes: list[Plane], background: int) -> np.ndarray:
    shape = rays.shape[:2]
    best = np.full(shape, np.inf)
    out = np.full(shape, float(background), dtype=np.float32)
    colour = any(p.texture.ndim == 3 for p in planes)
    if colour:
        out = np.repeat(out[..., None], 3, axis=-1)
    for p in planes:
        z, x, y = _hits(rays, T_world_cam, p)
        near = z < best
        if not near.any():
            continue
        best = np.where(near, z, best)
        th, tw = p.texture.shape[:2]
        mx = (x * (tw / p.size_m[0]) - 0.5).astype(np.float32)
        my = (y * (th / p.size_m[1]) - 0.5).astype(np.float32)
        tex = p.texture
        if colour and tex.ndim == 2:
            tex = np.repeat(tex[..., None], 3, axis=-1)
        sample = cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
        out[near] = sample[near]
    return out


def _depth(rays: np.ndarray, T_world_cam: np.ndarray, planes: list[Plane]) -> np.ndarray:
    best = np.full(rays.shape[:2], np.inf)
    for p in planes:
        best = np.minimum(best, _hits(rays, T_world_cam, p)[0])
    best[~np.isfinite(best)] = 0.0
    return best.astype(np.float32)


def rot_xyz(deg: tuple[float, float, float]) -> np.ndarray:
    """Rotation ``Rx(a) @ Ry(b) @ Rz(c)`` from degrees."""
    a, b, c = np.radians(deg)
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    return Rx @ Ry @ Rz


def board_views(
    cam: CameraIntrinsics,
    spec: BoardSpec,
    n: int,
    rng: np.random.Generator,
    *,
    distance_m: tuple[float, float] = (0.35, 0.8),
    tilt_deg: float = 40.0,
    min_visible: float = 0.8,
) -> list[np.ndarray]:
    """``n`` poses ``T_camera_board`` spread over the image, tilted up to ``tilt_deg``, with at least
    ``min_visible`` of the board's corners projecting inside the image (and in front of the camera)."""
    from calibration.board import board_corners

    corners = board_corners(spec)
    w, h = board_size_m(spec)
    centre = np.array([w / 2, h / 2, 0.0])
    out: list[np.ndarray] = []
    for _ in range(200 * n):
        if len(out) == n:
            break
        z = rng.uniform(*distance_m)
        # aim the board centre at a random pixel
        u, v = rng.uniform(0.15, 0.85) * cam.width, rng.uniform(0.15, 0.85) * cam.height
        from calibration.intrinsics import normalized_points

        ray = np.append(normalized_points(cam, np.array([[u, v]]))[0], 1.0)
        R = rot_xyz((rng.uniform(-tilt_deg, tilt_deg), rng.uniform(-tilt_deg, tilt_deg), rng.uniform(-30, 30)))
        t = ray * z - R @ centre
        pc = corners @ R.T + t
        if np.any(pc[:, 2] < 0.05):
            continue
        px = project(cam, pc)
        inside = (px[:, 0] > 2) & (px[:, 0] < cam.width - 3) & (px[:, 1] > 2) & (px[:, 1] < cam.height - 3)
        if inside.mean() >= min_visible:
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = R, t
            out.append(T)
    if len(out) < n:
        raise RuntimeError(f"found only {len(out)} of {n} board views for the camera")
    return out
