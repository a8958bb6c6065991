"""Synthetic episodes (tests, benchmarks, examples): the table scene of ``hommi.synthetic`` over time.

Each episode has a seeded *goal*: both grippers move from a start pose towards a goal offset, the widths ramp,
the head camera tilts with them and the look-at point is the ray-cast centre of the head view. The goal is
visible to the policy: it tints the wrist images (red = +x, green = +y, blue = +z component of the goal), so
a policy that uses its observations can tell episodes apart. Pointmaps are ray-cast (``scene_depth``) at
``pointmap_size`` and stored like the authors' (full resolution; the loader nearest-downsamples them).
"""

from __future__ import annotations

import numpy as np

from common.geometry import make_T
from common.pointmap import depth_to_pointmap
from hommi.data.episode import Episode, EpisodeMeta, Steps
from hommi.synthetic import R_GRIPPER_FORWARD, TABLE_Z, camera_looking_at, head_intrinsics, scene_depth


def synthetic_episode(
    n_steps: int,
    *,
    seed: int = 0,
    step_rate_hz: float = 60.0,
    wrist_size: int = 224,
    head_size: int = 512,
    pointmap_size: int | None = None,
    cameras: tuple[str, ...] = ("wrist_left", "wrist_right", "head"),
    origin: str = "sim",
    t0_ns: int = 1_000_000_000,
) -> Episode:
    rng = np.random.default_rng(seed)
    goal = rng.uniform(-0.15, 0.15, size=3)
    s = np.linspace(0.0, 1.0, n_steps)[:, None]
    smooth = 3 * s**2 - 2 * s**3
    start = rng.uniform(-0.03, 0.03, size=3)
    pos_l = np.array([0.55, 0.22, 0.92]) + start + smooth * goal
    pos_r = np.array([0.55, -0.22, 0.92]) + start * [1, -1, 1] + smooth * goal * [1, -1, 1]
    T_left = np.stack([make_T(R_GRIPPER_FORWARD, p) for p in pos_l])
    T_right = np.stack([make_T(R_GRIPPER_FORWARD, p) for p in pos_r])
    head_pos = np.array([0.10, 0.0, 1.50])
    target = np.array([0.75, 0.0, TABLE_Z]) + smooth * np.array([goal[0], goal[1], 0.0])
    T_cam = np.stack([camera_looking_at(head_pos, t) for t in target])
    widths = np.clip(np.array([0.06, 0.05]) + smooth * rng.uniform(-0.04, 0.03, size=2), 0.0, 0.1)
    tint = np.clip(128 + goal / 0.15 * 100, 0, 255)
    rgb: dict[str, np.ndarray] = {}
    for cam in cameras:
        size = head_size if cam == "head" else wrist_size
        yy, xx = np.mgrid[0:size, 0:size] / size
        frames = np.empty((n_steps, size, size, 3), dtype=np.uint8)
        for i in range(n_steps):
            phase = 2 * np.pi * (xx + 0.5 * yy + 0.3 * smooth[i, 0])
            base = 60 * np.sin(phase)[..., None] + (tint if cam != "head" else 128.0)
            frames[i] = np.clip(base, 0, 255).astype(np.uint8)
        rgb[cam] = frames
    pointmaps: dict[str, np.ndarray] = {}
    look_at = np.empty((n_steps, 3))
    pm_size = pointmap_size or head_size
    K = head_intrinsics(pm_size)
    pms = np.empty((n_steps, pm_size, pm_size, 3), dtype=np.float16)
    for i in range(n_steps):
        pm = depth_to_pointmap(scene_depth(T_cam[i], K), K)
        pms[i] = pm.astype(np.float16)
        c = pm[pm_size // 2, pm_size // 2].astype(np.float64)  # the centre ray's hit (camera frame)
        look_at[i] = T_cam[i, :3, :3] @ c + T_cam[i, :3, 3]
    if "head" in cameras:
        pointmaps["head"] = pms
    ts = t0_ns + np.round(np.arange(n_steps) * 1e9 / step_rate_hz).astype(np.int64)
    steps = Steps(
        timestamps_ns=ts,
        T_left=T_left,
        T_right=T_right,
        T_head_camera=T_cam,
        widths=widths,
        look_at=look_at,
        rgb=rgb,
        pointmaps=pointmaps,
    )
    meta = EpisodeMeta(
        name=f"synthetic_{seed:05d}", origin=origin, task="synthetic reach", extra={"goal": goal.tolist()}
    )  # type: ignore[arg-type]
    return Episode(meta=meta, steps=steps)


__all__ = ["synthetic_episode"]
