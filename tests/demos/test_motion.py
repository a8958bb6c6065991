"""The person's motion from a plan (numpy): gaze, height, lean, hands, walking, the shared sway, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from hommi.data import conventions as cv
from simhuman.motion import MotionConfig, Operator, PlanSamples, human_motion, upsample
from simhuman.rig import CapRig


def _tcp(p: np.ndarray) -> np.ndarray:
    a = np.deg2rad(35.0)
    z = -np.array([np.sin(a), 0.0, -np.cos(a)])
    x = np.array([0.0, -1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = p
    return T


def _plan(hand_z: float = 0.9, walk: bool = True) -> PlanSamples:
    t = np.arange(0, 12.0, 0.01)
    s = np.clip((t - 4.0) / 4.0, 0, 1)
    x = 1.2 * (s * s * (3 - 2 * s)) if walk else np.zeros_like(t)
    base = np.stack([x, np.zeros_like(t), np.zeros_like(t)], axis=1)
    TL = np.stack([_tcp(np.array([xi + 0.45, 0.22, hand_z])) for xi in x])
    TR = np.stack([_tcp(np.array([xi + 0.45, -0.22, hand_z])) for xi in x])
    look = np.where((t < 6)[:, None], np.array([0.9, 0.0, 0.75]), np.array([0.5, 1.5, 0.2]))
    return PlanSamples(t, base, TL, TR, look, np.full((t.size, 2), 0.07), ["p"] * t.size)


def _axis_error_deg(m, plan: PlanSamples) -> np.ndarray:
    T_C = cv.arkit_camera_to_opencv(m.T_cap_I)
    d = plan.look_at - T_C[:, :3, 3]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(d * T_C[:, :3, 2], axis=1), -1, 1)))


@pytest.mark.parametrize("height", [1.67, 1.82])
def test_the_cap_camera_looks_at_the_gaze_point_from_head_height(height: float) -> None:
    plan = _plan()
    m = human_motion(plan, Operator(height_m=height), CapRig(), MotionConfig(), np.random.default_rng(0))
    err = _axis_error_deg(m, plan)
    settled = (plan.t > 2.0) & (np.abs(plan.t - 6.0) > 0.6)  # the gaze point jumps at t = 6 s
    assert np.percentile(err[settled], 95) < 3.5, np.percentile(err[settled], 95)
    z = m.T_cap_I[:, 2, 3]
    assert 0.86 * height < np.median(z) < 0.96 * height  # a cap brim, head tilted down at the table
    # it turns far to look at the bin on the left (no robot neck limit): > 60 deg of yaw
    fwd = cv.arkit_camera_to_opencv(m.T_cap_I)[:, :3, 2]
    yaw = np.degrees(np.arctan2(fwd[:, 1], fwd[:, 0]))
    assert yaw[plan.t > 8].mean() > 60


def test_hands_follow_the_plan_and_the_body_leans_for_low_hands() -> None:
    op = Operator(height_m=1.67)
    hi = human_motion(_plan(0.95, walk=False), op, CapRig(), MotionConfig(), np.random.default_rng(0))
    lo = human_motion(_plan(0.45, walk=False), op, CapRig(), MotionConfig(), np.random.default_rng(0))
    plan = _plan(0.95, walk=False)
    dev = np.linalg.norm(hi.T_left[:, :3, 3] - plan.T_left[:, :3, 3], axis=1)
    assert dev[plan.t > 2.0].max() < 0.005  # tremor only (the sway ends at 1.5 s)
    assert np.allclose(hi.T_left[:, :3, :3], plan.T_left[:, :3, :3])
    assert np.degrees(hi.lean_rad[plan.t > 2].max()) < 5 and np.degrees(lo.lean_rad[plan.t > 2].min()) > 20
    assert lo.T_cap_I[-1, 2, 3] < hi.T_cap_I[-1, 2, 3] - 0.1  # bending lowers the head


def test_walking_bobs_the_head_and_the_start_sway_is_shared() -> None:
    plan = _plan()
    m = human_motion(plan, Operator(height_m=1.82), CapRig(), MotionConfig(), np.random.default_rng(3))
    walking = (plan.t > 5.0) & (plan.t < 7.0)
    standing = plan.t > 10.0
    z = m.T_cap_I[:, 2, 3]
    assert np.ptp(z[walking]) > 0.012 and np.ptp(z[standing]) < 0.02
    # the sync sway moves all three phones together
    sway = plan.t < 1.5
    vh = np.gradient(m.T_cap_I[:, :3, 3], plan.t, axis=0)[sway]
    for T in (m.T_left, m.T_right):
        vg = np.gradient(T[:, :3, 3], plan.t, axis=0)[sway]
        c = (
            np.sum((vh - vh.mean(0)) * (vg - vg.mean(0)))
            / np.linalg.norm(vh - vh.mean(0))
            / np.linalg.norm(vg - vg.mean(0))
        )
        assert c > 0.8


def test_seeded_and_upsampled() -> None:
    plan = _plan()
    a = human_motion(plan, Operator(height_m=1.67), CapRig(), MotionConfig(), np.random.default_rng(5))
    b = human_motion(plan, Operator(height_m=1.67), CapRig(), MotionConfig(), np.random.default_rng(5))
    c = human_motion(plan, Operator(height_m=1.67), CapRig(), MotionConfig(), np.random.default_rng(6))
    assert np.array_equal(a.T_cap_I, b.T_cap_I) and not np.array_equal(a.T_cap_I, c.T_cap_I)
    tf = np.arange(0, plan.t[-1], 0.002)
    f = upsample(a, tf)
    assert f.T_left.shape == (tf.size, 4, 4)
    k = np.searchsorted(tf, plan.t[100:-1:50] - 1e-9)
    assert np.allclose(f.T_left[k, :3, 3], a.T_left[100:-1:50, :3, 3], atol=1e-6)
    R = f.T_cap_I[:, :3, :3]
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-9)


def test_the_head_never_spins_when_looking_straight_down() -> None:
    """A gaze point that passes right under the cap (bending over a bin): no roll flip, bounded angular speed."""
    plan = _plan(walk=False)
    t = plan.t
    s = np.clip((t - 3.0) / 6.0, 0, 1)
    below = np.array([0.12, 0.0, 0.0])  # about under the cap camera (body at the origin, 12 cm ahead)
    # from ahead on the table to straight under the cap and on to the left side (not behind the person)
    a = np.clip(2 * s, 0, 1)[:, None]
    b = np.clip(2 * s - 1, 0, 1)[:, None]
    look = (1 - a) * np.array([1.2, 0.3, 0.5]) + a * below + b * np.array([0.0, 0.5, 0.0])
    plan = PlanSamples(t, plan.base, plan.T_left, plan.T_right, look, plan.widths, plan.phase)
    m = human_motion(plan, Operator(height_m=1.67), CapRig(), MotionConfig(), np.random.default_rng(0))
    R = m.T_cap_I[:, :3, :3]
    dR = np.einsum("nji,njk->nik", R[1:], R[:-1])
    w = np.arccos(np.clip((np.trace(dR, axis1=1, axis2=2) - 1) / 2, -1, 1)) / np.diff(t)
    assert w.max() < 3.0, w.max()  # rad/s (the ingest rejects > 25)
