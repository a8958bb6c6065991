"""Pointmaps and the two look-at rules on real-shaped data: the iPhone 15 Pro's 256x192 depth with its intrinsics,
a table seen from a standing head, a box edge on the optical axis, 2 mm depth noise (LiDAR-like), and a depth hole.
The numbers these tests bound are in hommi/data/ingest/README.md ("Look-at labels")."""

from __future__ import annotations

import numpy as np

from common.geometry import look_at_rotation
from hommi.data.ingest.head_geometry import intrinsics, look_at_authors, look_at_ray, pointmap_square
from hommi.data.iphone import synthetic as syn
from hommi.data.iphone.layout import depth_intrinsics

KD = depth_intrinsics(syn.main_intrinsics(1920, 1440), (1920, 1440), (256, 192))
K = intrinsics(KD, 256, 192)


def _cam(c, tgt) -> np.ndarray:
    c, tgt = np.asarray(c, float), np.asarray(tgt, float)
    fwd = (tgt - c) / np.linalg.norm(tgt - c)
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    T = np.eye(4)
    T[:3, :3] = look_at_rotation(c, tgt, np.stack([right, np.zeros(3), fwd], 1))
    T[:3, 3] = c
    return T


def _errors(Ts, noise_m: float, rng) -> tuple[np.ndarray, np.ndarray]:
    er, ea = [], []
    for T in Ts:
        d, _ = syn.render_head(T, KD, 256, 192)
        d = d + rng.normal(0, noise_m, d.shape).astype(np.float32)
        zt = (np.linalg.inv(T) @ np.r_[syn.look_at_truth(T), 1])[2]
        er.append(look_at_ray(d, K) - zt)
        ea.append(look_at_authors(pointmap_square(d, K, 512), 50) - zt)
    return np.abs(er) * 1e3, np.asarray(ea) * 1e3


def test_pointmap_letterbox_and_frame() -> None:
    T = _cam([0, 0, 1.4], [0.7, -0.2, syn.TABLE_Z])
    d, _ = syn.render_head(T, KD, 256, 192)
    for res in (256, 512):
        pm = pointmap_square(d, K, res).astype(np.float64)
        s = res // 256
        assert pm.shape == (res, res, 3) and np.all(pm[: 32 * s] == 0) and np.all(pm[-32 * s :] == 0)
        # the centre ray's point, in the camera frame, lies on the optical axis at the true depth
        p = pm[32 * s + int(KD[1, 2]) * s, int(KD[0, 2]) * s]
        want = np.linalg.inv(T) @ np.r_[syn.look_at_truth(T), 1]
        assert np.linalg.norm(p - want[:3]) < 0.01
    # 512 is the 256 map replicated 2x2 (nearest): the loader's 32x32 tokens are the same points
    a, b = pointmap_square(d, K, 256), pointmap_square(d, K, 512)
    assert np.array_equal(np.repeat(np.repeat(a, 2, 0), 2, 1), b)


def test_rules_on_surfaces_and_edges() -> None:
    rng = np.random.default_rng(0)
    table = [_cam([0, 0, 1.4], [0.6 + 0.1 * rng.random(), 0.3 * rng.random() - 0.5, syn.TABLE_Z]) for _ in range(12)]
    er, ea = _errors(table, 0.0, rng)
    assert (
        np.median(er) < 0.5 and np.median(np.abs(ea)) < 3.0
    )  # noise-free: the ray rule is exact (bilinear on a plane)
    er, ea = _errors(table, 0.002, rng)
    assert np.median(er) < 2.0 and np.median(np.abs(ea)) < 3.0
    edge = [
        _cam([0, 0.05, 1.5], [syn.BOX_MIN[0] + 0.002 * rng.normal(), 0.05, syn.BOX_MAX[2] - 0.001]) for _ in range(12)
    ]
    er, ea = _errors(edge, 0.002, rng)
    assert np.median(er) < 2.0  # never blends the two sides of an edge
    assert np.median(ea) > 1.0  # the authors' metric-nearest selection leans toward one side of the edge


def test_hole_on_the_axis() -> None:
    T = _cam([0, 0, 1.4], [0.7, -0.2, syn.TABLE_Z])
    d, _ = syn.render_head(T, KD, 256, 192)
    cx, cy = int(KD[0, 2]), int(KD[1, 2])
    d[cy - 4 : cy + 5, cx - 4 : cx + 5] = 0.0  # no LiDAR return (dark / specular spot)
    assert np.isnan(look_at_ray(d, K))  # no label: filled over time by the ingest, counted by QA
    zt = (np.linalg.inv(T) @ np.r_[syn.look_at_truth(T), 1])[2]
    assert abs(look_at_authors(pointmap_square(d, K, 512), 50) - zt) < 0.02  # the nearest valid ring
