"""Pointmaps and the two look-at rules on real-shaped data: the iPhone 15 Pro's 256x192 depth with its intrinsics,
a table seen from a standing head, a box edge on the optical axis, 2 mm depth noise (LiDAR-like), and a depth hole.
The numbers these tests bound are in hommi/data/ingest/README.md ("Look-at labels")."""

from __future__ import annotations

import cv2
import numpy as np

from common.geometry import look_at_rotation
from common.pointmap import depth_to_pointmap
from hommi.data.ingest.head_geometry import (
    intrinsics,
    look_at_authors,
    look_at_ray,
    pointmap_square,
    to_float16,
    valid_depth,
)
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


def test_to_float16_is_numpys_cast_bit_for_bit() -> None:
    """At every rounding boundary: each finite float16 value and each midpoint between neighbours, +-3 float32
    ulps of both, the overflow edge (65520 rounds to inf), signed zeros and subnormals; and random patterns."""
    h = np.unique(np.arange(1 << 16, dtype=np.uint32).astype(np.uint16).view(np.float16).astype(np.float32))
    h = h[np.isfinite(h)]
    mid = ((h[:-1].astype(np.float64) + h[1:]) / 2).astype(np.float32)
    edge = np.array([65504, 65519.99, 65520, 65520.01, 1e6, np.inf, -np.inf, 0.0, -0.0, 1e-40], np.float32)
    base = np.concatenate([h, mid, edge, -edge]).view(np.uint32).astype(np.int64)
    bits = np.concatenate([base + k for k in range(-3, 4)])
    rnd = np.random.default_rng(0).integers(0, 1 << 32, size=1 << 20, dtype=np.int64)
    x = np.concatenate([bits[(bits >= 0) & (bits < 1 << 32)], rnd]).astype(np.uint32).view(np.float32)
    x = x[~np.isnan(x)]
    x = x[: x.size // 768 * 768].reshape(-1, 256, 3)
    with np.errstate(over="ignore"):
        want = x.astype(np.float16)
    np.testing.assert_array_equal(to_float16(x).view(np.uint16), want.view(np.uint16))


def test_pointmap_square_is_the_float32_letterbox_cast_bit_for_bit() -> None:
    """The pointmap cast before padding equals padding (and resizing) in float32 and casting last, the way it
    was written: float16 and float32 depth with holes (0, negative, NaN, inf), tiny and far values."""
    rng = np.random.default_rng(1)
    T = _cam([0, 0, 1.4], [0.7, -0.2, syn.TABLE_Z])
    d, _ = syn.render_head(T, KD, 256, 192)
    d = d + rng.normal(0, 0.002, d.shape).astype(np.float32)
    d[rng.random(d.shape) < 0.05] = 0.0
    d[:3, :5] = [-1.0, np.nan, np.inf, 1e-7, 3000.0]
    for depth in (d, d.astype(np.float16)):
        for res in (256, 384, 512):
            f = depth.astype(np.float32)
            ok = valid_depth(f)
            pm = depth_to_pointmap(np.where(ok, f, 0.0).astype(np.float32), K)
            pm[~ok] = 0.0
            ref = cv2.copyMakeBorder(pm, 32, 32, 0, 0, cv2.BORDER_CONSTANT, value=(0.0, 0.0, 0.0))
            if res != 256:
                ref = cv2.resize(ref, (res, res), interpolation=cv2.INTER_NEAREST)
            got = pointmap_square(depth, K, res)
            assert got.dtype == np.float16 and got.shape == (res, res, 3)
            np.testing.assert_array_equal(got.view(np.uint16), ref.astype(np.float16).view(np.uint16))
