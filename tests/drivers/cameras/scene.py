"""A synthetic head scene with known depth: textured planes in front of the synthetic rig's stereo pair."""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from calibration.synthetic import Plane, SyntheticCamera, random_texture, rot_xyz
from calibration.synthetic_rig import T_left_right, synthetic_calibration
from common.calibration import CalibrationFile, CameraIntrinsics
from common.camera_geometry import inner_K, letterbox, rectify_pair
from common.geometry import make_T

SCALE = 0.5  # 960x600 head cameras: fast to render, still finer than the 512 output
WALL_Z_M = 1.2


def planes() -> list[Plane]:
    """In the physical left camera frame: a wall at 1.2 m, a tilted panel at ~0.7 m, a far wall (5 m, beyond
    the 4 m depth range) at the top."""
    rng = np.random.default_rng(1)
    return [
        Plane(make_T(np.eye(3), np.array([-1.6, -0.2, WALL_Z_M])), random_texture((1100, 1600), rng, 1.2), (3.2, 2.2)),
        Plane(
            make_T(rot_xyz((0, 25, 0)), np.array([-0.5, -0.1, 0.7])), random_texture((600, 600), rng, 1.2), (0.4, 0.4)
        ),
        Plane(make_T(np.eye(3), np.array([-8.0, -6.0, 5.0])), random_texture((800, 800), rng, 1.2), (16.0, 5.8)),
    ]


@lru_cache(maxsize=1)
def calib() -> CalibrationFile:
    return synthetic_calibration(SCALE)


@lru_cache(maxsize=1)
def head_images() -> tuple[np.ndarray, np.ndarray]:
    c = calib()
    pl = planes()
    left = SyntheticCamera(c.cameras["head_left"], 1).render(np.eye(4), pl).image
    right = SyntheticCamera(c.cameras["head_right"], 1).render(T_left_right(), pl).image
    return left, right


@lru_cache(maxsize=1)
def head_truth_depth() -> np.ndarray:
    """True z-depth of the published head view (letterboxed, rectified left frame)."""
    c = calib()
    v = c.outputs["head"].view
    K = inner_K(v)
    vc = CameraIntrinsics(
        model="pinhole",
        width=v.width,
        height=v.inner_height,
        fx=K[0, 0],
        fy=K[1, 1],
        cx=K[0, 2],
        cy=K[1, 2],
        dist=[0, 0, 0, 0, 0],
    )
    rect = rectify_pair(c.cameras["head_left"], c.cameras["head_right"], c.stereo["head"])
    d = SyntheticCamera(vc, 1).render(rect.T_left_rect, planes(), depth=True).depth
    assert d is not None
    return letterbox(d, v)
