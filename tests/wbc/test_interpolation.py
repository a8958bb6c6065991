"""Temporal interpolation against hand computations: alpha, lerp, slerp, linear widths, re-seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.wbc.interpolation import HandEye, TargetInterpolator, progress
from tests.wbc.helpers import MS, target


def _yaw_pose(x: float, yaw_deg: float) -> np.ndarray:
    h = math.radians(yaw_deg) / 2.0
    return np.array([x, 0.0, 1.0, math.cos(h), 0.0, 0.0, math.sin(h)])


def test_progress_is_min_one_of_elapsed_fraction() -> None:
    assert progress(0, 0, 100) == 0.0
    assert progress(25, 0, 100) == 0.25
    assert progress(100, 0, 100) == 1.0
    assert progress(250, 0, 100) == 1.0  # min(1, .)
    assert progress(-10, 0, 100) == 0.0  # a segment that has not started yet


def test_positions_lerp_rotations_slerp_widths_linear() -> None:
    it = TargetInterpolator()
    it.push(target(1, 0, _yaw_pose(0.0, 0.0), _yaw_pose(0.0, 0.0), widths=(0.0, 0.1)), now_ns=0)
    it.push(
        target(2, 100 * MS, _yaw_pose(0.4, 90.0), _yaw_pose(-0.2, -60.0), widths=(0.1, 0.0), duration_ns=100 * MS),
        now_ns=100 * MS,
    )
    s = it.sample(125 * MS)  # alpha = 0.25
    assert s.ee_left[0] == pytest.approx(0.1)  # 0.75 * 0 + 0.25 * 0.4
    assert s.ee_right[0] == pytest.approx(-0.05)
    # slerp: a quarter of the way from yaw 0 to yaw 90 deg is yaw 22.5 deg (and -15 deg on the right).
    np.testing.assert_allclose(s.ee_left[3:], _yaw_pose(0, 22.5)[3:], atol=1e-12)
    np.testing.assert_allclose(s.ee_right[3:], _yaw_pose(0, -15.0)[3:], atol=1e-12)
    np.testing.assert_allclose(s.gripper_widths, [0.025, 0.075])
    np.testing.assert_allclose(it.sample(100 * MS).ee_left, _yaw_pose(0.0, 0.0))
    np.testing.assert_allclose(it.sample(400 * MS).ee_left, _yaw_pose(0.4, 90.0))  # alpha saturates at 1


def test_early_target_starts_from_where_the_command_is() -> None:
    it = TargetInterpolator()
    it.push(target(1, 0, _yaw_pose(0.0, 0), _yaw_pose(0.0, 0)), now_ns=0)
    it.push(target(2, 0, _yaw_pose(1.0, 0), _yaw_pose(1.0, 0), duration_ns=100 * MS), now_ns=0)
    mid = it.sample(50 * MS).ee_left[0]
    assert mid == pytest.approx(0.5)
    it.push(target(3, 50 * MS, _yaw_pose(2.0, 0), _yaw_pose(2.0, 0), duration_ns=100 * MS), now_ns=50 * MS)
    assert it.sample(50 * MS).ee_left[0] == pytest.approx(0.5)  # no jump at the switch
    assert it.sample(100 * MS).ee_left[0] == pytest.approx(1.25)


def test_reseed_restarts_the_segment_from_a_given_pose_without_a_jump() -> None:
    it = TargetInterpolator()
    it.push(target(1, 0, _yaw_pose(1.0, 0), _yaw_pose(1.0, 0), duration_ns=100 * MS), now_ns=0)
    here = HandEye(_yaw_pose(0.2, 0), _yaw_pose(0.2, 0), np.zeros(3), np.array([0.05, 0.05]))
    it.reseed(here, now_ns=500 * MS)  # the target is long due: it restarts at 500 ms from ``here``
    assert it.sample(500 * MS).ee_left[0] == pytest.approx(0.2)
    assert it.sample(550 * MS).ee_left[0] == pytest.approx(0.6)
    assert it.sample(600 * MS).ee_left[0] == pytest.approx(1.0)


def test_sampling_without_a_target_is_an_error() -> None:
    with pytest.raises(RuntimeError, match="no target"):
        TargetInterpolator().sample(0)
