"""The phones' tracking error, clocks and frame times."""

from __future__ import annotations

import numpy as np

from simhuman.arkit import (
    ClockModel,
    TrackingError,
    apply_error,
    draw_clocks,
    frame_times,
    rotvec_to_mat,
    tracking_error,
)


def _angle(R: np.ndarray) -> np.ndarray:
    return np.arccos(np.clip((np.trace(R, axis1=-2, axis2=-1) - 1) / 2, -1, 1))


def test_tracking_error_has_the_papers_mean_magnitude_and_is_smooth() -> None:
    rng = np.random.default_rng(0)
    t = np.arange(0, 600.0, 1 / 60)  # 10 minutes: many drift time constants
    err = TrackingError()
    dp, dr = tracking_error(rng, t, err)
    T = np.tile(np.eye(4), (t.size, 1, 1))
    T_rep = apply_error(T, dp, dr)
    pos = np.linalg.norm(T_rep[:, :3, 3], axis=1)
    rot = np.degrees(_angle(T_rep[:, :3, :3]))
    assert abs(pos.mean() - 0.005) < 0.0008, pos.mean()
    assert abs(rot.mean() - 0.8) < 0.12, rot.mean()
    # frame to frame it is smooth (a drift, not white noise): fake speed p99 < 3 cm/s, fake rotation < 5 deg/s
    v = np.linalg.norm(np.diff(T_rep[:, :3, 3], axis=0), axis=1) * 60
    w = np.degrees(_angle(np.swapaxes(T_rep[1:, :3, :3], 1, 2) @ T_rep[:-1, :3, :3])) * 60
    assert np.percentile(v, 99) < 0.03 and np.percentile(w, 99) < 5.0


def test_zero_error_reports_the_truth() -> None:
    rng = np.random.default_rng(1)
    t = np.arange(0, 2.0, 1 / 60)
    dp, dr = tracking_error(
        rng,
        t,
        TrackingError(mean_position_error_m=0, mean_rotation_error_deg=0, jitter_position_m=0, jitter_rotation_deg=0),
    )
    T = np.tile(np.eye(4), (t.size, 1, 1))
    T[:, :3, 3] = (1.0, 2.0, 3.0)
    assert np.array_equal(apply_error(T, dp, dr), T)


def test_rotvec_to_mat() -> None:
    R = rotvec_to_mat(np.array([[0.0, 0.0, np.pi / 2], [0.0, 0.0, 0.0]]))
    assert np.allclose(R[0], [[0, -1, 0], [1, 0, 0], [0, 0, 1]]) and np.allclose(R[1], np.eye(3))


def test_clocks_and_frame_times() -> None:
    rng = np.random.default_rng(2)
    m = ClockModel()
    cl = draw_clocks(rng, ("left", "right", "head"), m)
    assert min(c.start_delay_s for c in cl.values()) == 0.0
    assert all(abs(c.offset_s) <= m.max_offset_s and c.start_delay_s <= m.max_start_delay_s for c in cl.values())
    t = frame_times(rng, 0.05, 10.05, m, 0.002)
    d = np.diff(t)
    assert np.all(d > 0) and abs(d.mean() - 1 / 60) < 2e-4
    assert np.allclose(t / 0.002, np.round(t / 0.002))  # captured at physics steps
    assert t[0] >= 0.045 and t[-1] < 10.05 + 0.002
