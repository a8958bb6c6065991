"""Synthetic, physically consistent observation windows and training samples (tests, bench, end-to-end).

The scene: the robot base at the odometry origin facing +x, a table top (z = 0.72 m, x in [0.35, 1.15],
|y| < 0.6) over a floor (z = 0), both grippers above the table with their approach axis (TCP -z, see
``HeadConfig.gripper_forward_axis``) along +x, and the head camera at 1.45 m looking at the table. The head
pointmap is ray-cast from the camera's intrinsics and nearest-downsampled exactly like the bridge does
(``common.pointmap``); rays that hit nothing within 6 m give the "no point" marker (0, 0, 0).
"""

from __future__ import annotations

import numpy as np

from common.geometry import T_to_pose7, make_T
from common.pointmap import depth_to_pointmap, downsample_nearest
from common.schemas import Intrinsics, ObservationWindow
from hommi.config import ModelConfig
from hommi.representation.model_inputs import OdomActions, OdomObservation, make_training_sample

TABLE_Z = 0.72
TABLE_X = (0.35, 1.15)
TABLE_HALF_Y = 0.6
MAX_RANGE_M = 6.0
#: TCP orientation with the approach axis (TCP -z) along odometry +x: R e_z = -e_x.
R_GRIPPER_FORWARD = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def camera_looking_at(
    eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """``T_odom_camera`` (OpenCV: x right, y down, z forward) at ``eye`` looking at ``target``."""
    z = np.asarray(target, dtype=np.float64) - np.asarray(eye, dtype=np.float64)
    z /= np.linalg.norm(z)
    x = np.cross(z, np.asarray(up, dtype=np.float64))
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return make_T(np.stack([x, y, z], axis=1), np.asarray(eye, dtype=np.float64))


def head_intrinsics(size: int = 512) -> Intrinsics:
    f = 0.6 * size
    return Intrinsics(width=size, height=size, fx=f, fy=f, cx=(size - 1) / 2, cy=(size - 1) / 2)


def scene_depth(T_odom_cam: np.ndarray, K: Intrinsics) -> np.ndarray:
    """(H, W) float32 depth (m, 0 = no hit) of the table + floor scene."""
    u, v = np.meshgrid(np.arange(K.width), np.arange(K.height))
    rays_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, dtype=np.float64)], axis=-1)
    R, c = T_odom_cam[:3, :3], T_odom_cam[:3, 3]
    rays = rays_cam @ R.T  # depth = ray parameter, since the camera-frame z of each ray is 1
    best = np.full(rays.shape[:2], np.inf)
    for plane_z, bounded in ((TABLE_Z, True), (0.0, False)):
        with np.errstate(divide="ignore", invalid="ignore"):
            s = (plane_z - c[2]) / rays[..., 2]
        hit = np.isfinite(s) & (s > 0)
        if bounded:
            p = c + s[..., None] * rays
            hit &= (p[..., 0] >= TABLE_X[0]) & (p[..., 0] <= TABLE_X[1]) & (np.abs(p[..., 1]) <= TABLE_HALF_Y)
        best = np.where(hit & (s < best), s, best)
    depth = np.where(np.isfinite(best) & (best * np.linalg.norm(rays_cam, axis=-1) <= MAX_RANGE_M), best, 0.0)
    return depth.astype(np.float32)


def _image(rng: np.random.Generator, size: int, steps: int) -> np.ndarray:
    """A smooth random colour field per step (uint8)."""
    coarse = rng.integers(0, 256, size=(steps, 4, 4, 3)).astype(np.float32)
    reps = int(np.ceil(size / 4))
    img = np.repeat(np.repeat(coarse, reps, axis=1), reps, axis=2)[:, :size, :size]
    noise = rng.normal(0.0, 8.0, size=img.shape)
    return np.clip(img + noise, 0, 255).astype(np.uint8)


def synthetic_odom_observation(
    cfg: ModelConfig, *, seed: int = 0, steps: int | None = None, pointmap_grid: int | None = None
) -> OdomObservation:
    """An observation for ``cfg`` (its cameras at their sizes, the head pointmap at one point per patch)."""
    rng = np.random.default_rng(seed)
    t_o = steps or cfg.obs_steps
    jitter = rng.uniform(-0.05, 0.05, size=3)
    drift = np.array([0.01, 0.0, -0.005])  # per step, towards the table
    ks = np.arange(t_o) - (t_o - 1)
    left = [make_T(R_GRIPPER_FORWARD, np.array([0.55, 0.22, 0.92]) + jitter + k * drift) for k in ks]
    right = [make_T(R_GRIPPER_FORWARD, np.array([0.55, -0.22, 0.92]) + jitter * [1, -1, 1] + k * drift) for k in ks]
    head_pos = np.array([0.05, 0.0, 1.45])
    T_head = [make_T(np.eye(3), head_pos) for _ in ks]
    target = np.array([0.75, 0.0, TABLE_Z]) + rng.uniform(-0.1, 0.1, size=3) * [1, 1, 0]
    T_cam = [
        camera_looking_at(head_pos + np.array([0.05, 0.0, 0.05]), target + k * np.array([0.01, 0.0, 0.0])) for k in ks
    ]
    rgb = {cam: _image(rng, cfg.image_size(cam), t_o) for cam in cfg.cameras}
    pointmaps: dict[str, np.ndarray] = {}
    cams: dict[str, np.ndarray] = {}
    head = cfg.head.camera
    if cfg.head.mode != "none":
        cams[head] = np.stack(T_cam)
    if cfg.head.mode == "points3d":
        K = head_intrinsics(cfg.head.image_size)
        g = pointmap_grid or cfg.head.grid
        pointmaps[head] = np.stack(
            [downsample_nearest(depth_to_pointmap(scene_depth(T, K), K), (g, g)) for T in T_cam]
        ).astype(np.float32)
    widths = np.stack([np.array([0.06, 0.05]) + 0.002 * k for k in ks])
    return OdomObservation(
        rgb=rgb,
        T_odom_left=np.stack(left),
        T_odom_right=np.stack(right),
        T_odom_head=np.stack(T_head),
        widths=widths,
        pointmaps=pointmaps,
        T_odom_camera=cams,
    )


def window_from_odom(
    obs: OdomObservation, *, t0_ns: int = 1_000_000_000, dt_ns: int = 50_000_000, request_id: int = 0
) -> ObservationWindow:
    """Wrap an ``OdomObservation`` as the bridge's ``ObservationWindow`` (base at the origin)."""
    t = obs.steps
    ts = t0_ns + dt_ns * np.arange(t, dtype=np.int64)
    base = np.tile(np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), (t, 1))
    return ObservationWindow(
        client_id="synthetic",
        request_id=request_id,
        anchor_ns=int(ts[-1]),
        deadline_ns=int(ts[-1]) + dt_ns,
        dt_ns=dt_ns,
        timestamps_ns=ts,
        rgb={k: np.asarray(v) for k, v in obs.rgb.items()},
        pointmaps={k: np.asarray(v, dtype=np.float32) for k, v in obs.pointmaps.items()},
        T_odom_camera={k: T_to_pose7(v) for k, v in obs.T_odom_camera.items()},
        capture_ns={k: ts.copy() for k in obs.rgb},
        ee_left=T_to_pose7(obs.T_odom_left),
        ee_right=T_to_pose7(obs.T_odom_right),
        gripper_widths=np.asarray(obs.widths, dtype=np.float64),
        base_pose=base,
        head_pose=T_to_pose7(obs.T_odom_head),
    )


def synthetic_window(cfg: ModelConfig, *, seed: int = 0, request_id: int = 0) -> ObservationWindow:
    return window_from_odom(synthetic_odom_observation(cfg, seed=seed), request_id=request_id, dt_ns=cfg.obs_dt_ns)


def synthetic_actions(obs: OdomObservation, horizon: int, *, seed: int = 0) -> OdomActions:
    """A smooth future for ``obs``: grippers move on a seeded straight line, widths ramp, the gaze follows."""
    rng = np.random.default_rng(10_000 + seed)
    s = (np.arange(1, horizon + 1) / horizon)[:, None]
    d_left, d_right = rng.uniform(-0.1, 0.1, size=3), rng.uniform(-0.1, 0.1, size=3)

    def path(T0: np.ndarray, d: np.ndarray) -> np.ndarray:
        T = np.repeat(T0[None], horizon, axis=0)
        T[:, :3, 3] = T0[:3, 3] + s * d
        return T

    T_left = path(obs.T_odom_left[-1], d_left)
    T_right = path(obs.T_odom_right[-1], d_right)
    widths = obs.widths[-1] + s * rng.uniform(-0.03, 0.03, size=2)
    look_at = (T_left[:, :3, 3] + T_right[:, :3, 3]) / 2 + np.array([0.2, 0.0, -0.15])
    T_head = np.repeat(obs.T_odom_head[-1][None], horizon, axis=0)
    return OdomActions(T_left=T_left, T_right=T_right, widths=widths, look_at=look_at, T_head=T_head)


def synthetic_training_samples(cfg: ModelConfig, n: int, *, seed: int = 0) -> list[dict[str, np.ndarray]]:
    """``n`` model-frame training samples built through the real representation code."""
    out = []
    for i in range(n):
        obs = synthetic_odom_observation(cfg, seed=seed + i)
        out.append(make_training_sample(obs, synthetic_actions(obs, cfg.action_horizon, seed=seed + i), cfg))
    return out


__all__ = [
    "R_GRIPPER_FORWARD",
    "camera_looking_at",
    "head_intrinsics",
    "scene_depth",
    "synthetic_actions",
    "synthetic_odom_observation",
    "synthetic_training_samples",
    "synthetic_window",
    "window_from_odom",
]
