"""Closed-loop rollouts on the kinematic test plant: the controller's guarantees, convergence, whole-body
motion, self-collision, and the base-frame velocity bound."""

from __future__ import annotations

import math

import numpy as np
import pytest

from common.robot_model import BODY_JOINTS, COMMAND_JOINTS
from services.wbc.ik_model import IkModel
from services.wbc.invariants import InvariantMonitor
from services.wbc.rollout import rollout
from services.wbc.trajectories import REFERENCE_TRAJECTORIES, targets_for
from tests.wbc.helpers import constant_stream, make, shifted

BY_NAME = {t.name: t for t in REFERENCE_TRAJECTORIES}
TORSO_PITCH = [COMMAND_JOINTS.index(j) for j in ("torso_1", "torso_2", "torso_3")]


def _run(ik: IkModel, names: list[str], preset: str) -> None:
    for name in names:
        traj = BY_NAME[name]
        ctrl, plant, start = make(ik, preset=preset)
        mon = InvariantMonitor(ctrl)
        steps = int(traj.duration_s * 100) + 10
        log = rollout(ctrl, plant, targets_for(traj, start), steps, on_tick=mon)
        r = mon.report
        assert r.total == 0, (name, r.violations, r.examples)
        assert r.max_speed_ratio <= 1.0 + 1e-9
        assert np.all(r.max_base_velocity <= 0.9 + 1e-9) and r.max_base_speed <= 0.9 + 1e-9
        assert r.frozen_motion == 0.0
        assert r.com_excess <= 1e-9
        assert r.min_proxy_distance >= ctrl.cfg.collision.d_safe - 1e-6, name
        if ctrl.cfg.upright == "sum":
            assert r.torso_sum_drift <= 1e-9
        assert log.track_fraction == 1.0, set(log.reason)
        assert ctrl.counters["infeasible"] == 0 and ctrl.counters["violations"] == 0
        assert ctrl.counters["targets_out_of_reach"] == 0, name  # far reaches, walks and bends are reachable


@pytest.mark.parametrize(
    ("preset", "names"),
    [
        ("laundry", ["lift_box", "walk_and_turn", "pick_low", "place_aside", "hands_together"]),
        ("delivery", ["lift_box", "walk_forward_1m", "bend_low"]),
        ("tablescape", ["rotate_box", "reach_far_forward", "pick_low"]),
    ],
)
def test_guarantees_hold_over_reference_trajectories(ik: IkModel, preset: str, names: list[str]) -> None:
    _run(ik, names, preset)


def test_reachable_target_converges(ik: IkModel) -> None:
    ctrl, plant, start = make(ik)
    left = shifted(start.ee_left, dx=0.08, dy=0.05, dz=0.1)
    right = shifted(start.ee_right, dx=0.08, dy=-0.05, dz=0.1)
    log = rollout(ctrl, plant, constant_stream(left, right, 1.5), 150)
    s = plant.state(0)
    np.testing.assert_allclose(s.ee_left[:3], left[:3], atol=2e-4)
    np.testing.assert_allclose(s.ee_right[:3], right[:3], atol=2e-4)
    assert log.pos_err_mm[-1] < 0.2 and log.rot_err_deg[-1] < 0.05
    assert abs(float(np.dot(s.ee_left[3:], left[3:]))) > 1.0 - 1e-8


@pytest.mark.parametrize("preset", ["laundry", "tablescape"])
def test_target_out_of_arm_reach_moves_base_and_torso(ik: IkModel, preset: str) -> None:
    ctrl, plant, start = make(ik, preset=preset)
    q0 = plant.body_q.copy()
    left = shifted(start.ee_left, dx=0.9, dz=-0.35)
    right = shifted(start.ee_right, dx=0.9, dz=-0.35)
    # Approach in 10 Hz steps over 3 s, then hold the goal for 1 s.
    stream = []
    for k in range(40):
        a = min(1.0, (k + 1) / 30)
        stream += constant_stream(
            shifted(start.ee_left, dx=0.9 * a, dz=-0.35 * a),
            shifted(start.ee_right, dx=0.9 * a, dz=-0.35 * a),
            0.1,
            first_seq=k + 1,
            t0_ns=k * 100_000_000,
        )
    mon = InvariantMonitor(ctrl, check_collision=False)
    rollout(ctrl, plant, stream, 400, on_tick=mon)
    assert mon.report.total == 0, mon.report.examples
    assert plant.base[0] > 0.3  # the base carried the hands forward
    torso = np.abs(plant.body_q[1:4] - q0[1:4])
    assert torso.max() > 0.1  # ... and the torso lowered them
    s = plant.state(0)
    assert np.linalg.norm(s.ee_left[:3] - left[:3]) < 2e-3
    assert np.linalg.norm(s.ee_right[:3] - right[:3]) < 2e-3


def test_delivery_moves_the_base_but_never_the_torso(ik: IkModel) -> None:
    ctrl, plant, start = make(ik, preset="delivery")
    q0 = plant.body_q.copy()
    log = rollout(ctrl, plant, targets_for(BY_NAME["walk_forward_1m"], start), 560)
    np.testing.assert_array_equal(plant.body_q[:6], q0[:6])
    assert np.all(log.dq_cmd[:, :6] == 0.0)
    assert plant.base[0] > 0.95


def test_arms_crossing_keeps_proxies_at_d_safe(ik: IkModel) -> None:
    ctrl, plant, start = make(ik)
    mid = 0.5 * (start.ee_left[:3] + start.ee_right[:3])
    stream = []
    for k in range(30):
        a = min(1.0, (k + 1) / 20)
        # Each hand is asked to go 0.15 m past the midline: the arms would have to pass through each other.
        left = start.ee_left.copy()
        right = start.ee_right.copy()
        left[:3] = (1 - a) * start.ee_left[:3] + a * (mid + np.array([0.0, -0.15, 0.0]))
        right[:3] = (1 - a) * start.ee_right[:3] + a * (mid + np.array([0.0, 0.15, 0.0]))
        stream += constant_stream(left, right, 0.1, first_seq=k + 1, t0_ns=k * 100_000_000)
    mon = InvariantMonitor(ctrl)
    log = rollout(ctrl, plant, stream, 300, on_tick=mon)
    r = mon.report
    assert r.total == 0, r.examples
    assert ctrl.cfg.collision.d_safe - 1e-6 <= r.min_proxy_distance < 0.0125  # in contact with the bound
    assert log.track_fraction == 1.0
    assert np.nanmax(log.pos_err_mm) > 5.0  # the arms blocked each other: the targets could not be tracked


@pytest.mark.parametrize("shape", ["disc", "box"])
def test_base_velocity_is_bounded_in_the_base_frame(ik: IkModel, shape: str) -> None:
    yaw = 0.8
    ctrl, plant, start = make(
        ik, plant_kw={"base_xyyaw": (0.0, 0.0, yaw)}, base_linear_shape=shape, target_step={"mode": "off"}
    )  # the stream is faster than the 5 cm step bound on purpose
    # Drag both hands 2 m along world x within 1 s: faster than the base may go.
    stream = []
    for k in range(20):
        a = min(1.0, (k + 1) / 10)
        stream += constant_stream(
            shifted(start.ee_left, dx=2.0 * a),
            shifted(start.ee_right, dx=2.0 * a),
            0.1,
            first_seq=k + 1,
            t0_ns=k * 100_000_000,
        )
    mon = InvariantMonitor(ctrl, check_collision=False)
    log = rollout(ctrl, plant, stream, 200, on_tick=mon)
    assert mon.report.total == 0, mon.report.examples
    world = np.diff(log.seed_q[:, ik.base_qadr[:2]], axis=0) / ctrl.dt
    world_speed = np.linalg.norm(world, axis=1).max()
    if shape == "disc":
        assert mon.report.max_base_speed <= 0.9 + 1e-9 and mon.report.max_base_speed > 0.85
        assert world_speed <= 0.9 + 1e-9
    else:
        assert np.abs(log.base_velocity[:, :2]).max() == pytest.approx(0.9, abs=1e-6)  # saturated, not exceeded
        # World-frame speed above 0.9 m/s: the box is in the base frame (a world box would cap world x).
        assert world_speed > 0.95


def test_joint_velocities_saturate_at_090_of_the_limits(ik: IkModel) -> None:
    """A target jump far away: joints run at, never above, 0.9 x their limits."""
    ctrl, plant, start = make(ik)
    left = shifted(start.ee_left, dy=0.2, dz=0.35)
    right = shifted(start.ee_right, dy=-0.2, dz=0.35)
    stream = constant_stream(left, right, 1.0, duration_ns=10_000_000)
    log = rollout(ctrl, plant, stream, 60)
    lim = np.array([ctrl.cfg.joint_velocity_limits[j] for j in BODY_JOINTS]) * 0.9
    ratio = np.abs(log.dq_cmd[:, : len(BODY_JOINTS)]) / lim
    assert ratio.max() <= 1.0 + 1e-9
    assert ratio.max() > 0.99  # the limit is active


def test_proxqp_is_selectable(ik: IkModel) -> None:
    ctrl, plant, start = make(ik, solver="proxqp")
    mon = InvariantMonitor(ctrl, check_collision=False)
    log = rollout(ctrl, plant, targets_for(BY_NAME["lift_box"], start)[:12], 120, on_tick=mon)
    assert mon.report.total == 0 and log.track_fraction == 1.0
    assert np.nanmax(log.pos_err_mm) < 1.0


def test_torso_pitch_sum_is_constant(ik: IkModel) -> None:
    ctrl, plant, start = make(ik)
    log = rollout(ctrl, plant, targets_for(BY_NAME["pick_low"], start), 600)
    sums = log.q_cmd[:, TORSO_PITCH].sum(axis=1)
    assert np.abs(sums - sums[0]).max() <= 1e-9
    assert np.abs(log.q_cmd[:, TORSO_PITCH[0]] - log.q_cmd[0, TORSO_PITCH[0]]).max() > 0.1  # it did bend
    assert math.isclose(float(sums[0]), 0.0, abs_tol=1e-9)


def test_acceleration_limited_base_follows_the_hands_without_overshoot(ik: IkModel) -> None:
    """circle_xz needs the base to swing +-0.25 m/s along x (within its acceleration limit). The one-step QP
    sees no consequence of a base velocity beyond the tick; evaluating the nominal posture where the arms will
    be once the base has braked keeps it from overshooting into a growing bang-bang oscillation (measured
    without it: the base swings at +-0.55 m/s and the hands lose the target by 10 cm)."""
    ctrl, plant, start = make(ik)
    traj = BY_NAME["circle_xz"]
    log = rollout(ctrl, plant, targets_for(traj, start), int(traj.duration_s * 100))
    hand_speed = np.abs(np.diff([t.ee_left[0] for t in targets_for(traj, start)])).max() / 0.1
    base = np.abs(log.base_velocity[:, 0])
    assert 0.5 * hand_speed < base.max() <= 1.3 * hand_speed  # the base does the x motion, no overshoot
    steps = np.abs(np.diff(log.base_velocity, axis=0))
    assert np.hypot(steps[:, 0], steps[:, 1]).max() <= ctrl.cfg.base_max_linear_acc * ctrl.dt + 1e-9
    assert np.nanmax(log.pos_err_mm) < 1.0


def test_the_invariant_monitor_catches_a_misconfigured_controller(ik: IkModel) -> None:
    """The monitor's limits are the robot's x the paper's 0.9, not the controller's: a controller configured
    with velocity_scale 1.0 passes its own output check but is flagged on a fast motion."""
    ctrl, plant, start = make(ik, velocity_scale=1.0, target_step={"mode": "off"})
    mon = InvariantMonitor(ctrl, check_collision=False)
    stream = constant_stream(shifted(start.ee_left, dz=0.3), shifted(start.ee_right, dz=0.3), 1.0)
    rollout(ctrl, plant, stream, 60, on_tick=mon)
    assert ctrl.counters["violations"] == 0  # the controller's own gate accepts its commands
    assert mon.report.violations.get("joint_velocity", 0) > 0
