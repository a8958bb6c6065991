"""Holds and recoveries: no target, watchdog with base ramp, resume without a jump, hold targets, stale
states, infeasible QPs and starts outside the limits."""

from __future__ import annotations

import math

import mink
import numpy as np
import pytest
from pydantic import ValidationError

from common import codec
from common.robot_model import BODY_JOINTS, COMMAND_JOINTS
from common.schemas import RobotCommand
from services.wbc.config import WbcConfig
from services.wbc.controller import StateError, WholeBodyController
from services.wbc.ik_model import IkModel
from services.wbc.invariants import InvariantMonitor
from services.wbc.plant import READY_POSE
from services.wbc.rollout import rollout
from tests.wbc.helpers import MS, constant_stream, make, shifted, target

N_BODY = len(BODY_JOINTS)
UPRIGHT = ("torso_1", "torso_2", "torso_3")


def test_without_a_target_it_holds_the_initial_pose(ik: IkModel) -> None:
    ctrl, plant, _ = make(ik)
    q0 = plant.body_q.copy()
    log = rollout(ctrl, plant, [], 20)
    assert set(log.mode) == {"hold"} and set(log.reason) == {"no_target"}
    np.testing.assert_array_equal(log.q_cmd[:, :N_BODY], np.tile(q0, (20, 1)))
    assert np.all(log.dq_cmd == 0.0) and np.all(log.base_velocity == 0.0)


def _running_away(start_left: np.ndarray, start_right: np.ndarray, n: int = 15) -> list:
    """Targets every 100 ms moving 1.2 m/s forward: faster than the base, so the robot lags behind."""
    return [
        target(k + 1, k * 100 * MS, shifted(start_left, dx=0.12 * k), shifted(start_right, dx=0.12 * k))
        for k in range(n)
    ]


def test_watchdog_holds_pose_ramps_base_and_resumes_without_a_jump(ik: IkModel) -> None:
    ctrl, plant, start = make(ik, target_step={"mode": "off"})  # a stream faster than the 5 cm step bound
    stream = _running_away(start.ee_left, start.ee_right)
    n = 300  # the watchdog fires at 1.7 s; the base needs < 0.9 s to stop from <= 0.9 m/s at 1 m/s^2
    log = rollout(ctrl, plant, stream, n)
    last_rx = 1400 * MS
    timeout = ctrl.cfg.target_timeout_s * 1e9
    hold = np.array([t - last_rx > timeout for t in log.t_ns])
    assert all(m == "hold" for m, h in zip(log.mode, hold, strict=True) if h)
    assert all(m == "track" for m, h in zip(log.mode, hold, strict=True) if not h)
    assert {r for r, h in zip(log.reason, hold, strict=True) if h} == {"watchdog"}
    assert ctrl.counters["watchdog"] == 1
    i0 = int(np.argmax(hold))
    # Joints held at the last command, velocities zero.
    np.testing.assert_array_equal(log.q_cmd[i0:, :N_BODY], np.tile(log.q_cmd[i0 - 1, :N_BODY], (n - i0, 1)))
    assert np.all(log.dq_cmd[i0:] == 0.0)
    # Base: it was still chasing the target; it ramps down at the base's acceleration limit (1 m/s^2, 0.01 m/s
    # per tick), then stays at 0.
    vx = log.base_velocity[i0 - 1 :, 0]
    assert vx[0] > 0.3
    steps = -np.diff(vx)
    acc = ctrl.cfg.base_max_linear_acc
    assert np.all(steps <= acc * ctrl.dt + 1e-12) and np.all(steps >= -1e-12)
    assert steps.max() == pytest.approx(acc * ctrl.dt)
    assert vx[-1] == 0.0 and np.all(np.abs(log.base_velocity[i0:, 1:]) <= np.abs(log.base_velocity[i0 - 1, 1:]))

    # Resume with the last pose the bridge had, over 1 s. The hands are off it (the base coasted during the
    # ramp); the interpolation restarts from the commanded pose, so motion starts from zero and spreads over
    # the segment instead of snapping to the target.
    t_resume = int(log.t_ns[-1]) + 10 * MS
    again = [target(100, t_resume, stream[-1].ee_left, stream[-1].ee_right, duration_ns=1000 * MS)]
    again += constant_stream(
        stream[-1].ee_left,
        stream[-1].ee_right,
        1.0,
        first_seq=101,
        t0_ns=t_resume + 100 * MS,
        duration_ns=900 * MS,
    )
    before = plant.state(0)
    offset = float(stream[-1].ee_left[0] - before.ee_left[0])
    assert abs(offset) > 0.01  # (the scenario: a resume point away from the hands)
    log2 = rollout(ctrl, plant, again, 1, t0_ns=t_resume)
    after = plant.state(0)
    assert log2.mode[0] == "track"
    # The hands stay where they were on the first resumed tick (joints may move in the null space).
    assert np.linalg.norm(after.ee_left[:3] - before.ee_left[:3]) < 2e-3
    assert np.linalg.norm(after.ee_right[:3] - before.ee_right[:3]) < 2e-3
    hands: list[float] = []
    rollout(
        ctrl,
        plant,
        again[1:],
        30,
        t0_ns=t_resume + 10 * MS,
        on_tick=lambda i, c, p, cmd: hands.append(float(p.state(0).ee_left[0])),
    )
    step = np.abs(np.diff([before.ee_left[0], after.ee_left[0], *hands]))
    assert step.max() < 0.1 * abs(offset)  # spread over the 1 s segment: no tick moves 10 % of the way
    assert ctrl.counters["holds"] == 1


def test_hold_target_holds_and_the_next_target_resumes(ik: IkModel) -> None:
    ctrl, plant, start = make(ik)
    goal_l, goal_r = shifted(start.ee_left, dz=0.1), shifted(start.ee_right, dz=0.1)
    stream = constant_stream(goal_l, goal_r, 0.5)
    held = target(6, 500 * MS, goal_l, goal_r, hold=True)
    stream += [held, *constant_stream(goal_l, goal_r, 0.5, first_seq=7, t0_ns=700 * MS)]
    log = rollout(ctrl, plant, stream, 120)
    reasons = log.reason[50:70]
    assert set(reasons) == {"target_hold"}
    assert log.mode[70] == "track"
    assert np.all(log.dq_cmd[50:70] == 0.0)


def _assert_base_stops_at_the_acceleration_limit(ctrl: WholeBodyController, bv: np.ndarray, v0: np.ndarray) -> None:
    """``bv`` (N, 3) ramps from ``v0`` straight to zero as fast as the base can: |d(vx, vy)| = a dt per tick
    along the velocity (direction kept), |d wz| = alpha dt, then zero."""
    a, alpha = ctrl.cfg.base_max_linear_acc * ctrl.dt, ctrl.cfg.base_max_angular_acc * ctrl.dt
    prev = v0
    for v in bv:
        speed = math.hypot(prev[0], prev[1])
        want_lin = prev[:2] * max(0.0, 1.0 - a / speed) if speed > 0 else np.zeros(2)
        want_w = math.copysign(max(0.0, abs(prev[2]) - alpha), prev[2])
        np.testing.assert_allclose(v, [*want_lin, want_w], atol=1e-12)
        prev = v
    assert np.all(bv[-1] == 0.0)


def test_stale_state_holds_with_the_base_stopping(ik: IkModel) -> None:
    ctrl, plant, start = make(ik)
    stream = constant_stream(shifted(start.ee_left, dx=0.3), shifted(start.ee_right, dx=0.3), 2.0)
    log = rollout(ctrl, plant, stream[:5], 40)
    v0 = log.base_velocity[-1]
    assert v0[0] > 0.1  # moving when the state goes stale
    old = plant.state(0)  # captured at t = 0
    bv = []
    for k in range(60):
        t = (500 + 10 * k) * MS
        ctrl.set_target(stream[5 + k // 10], received_ns=t)
        cmd = ctrl.step(old, t)  # >= 0.5 s old > state_timeout_s
        assert cmd.mode == "hold" and ctrl.hold_reason == "stale_state"
        bv.append(np.asarray(cmd.base_velocity))
    _assert_base_stops_at_the_acceleration_limit(ctrl, np.array(bv), v0)
    assert ctrl.counters["stale_state"] == 1


def test_state_without_body_joints_is_rejected_by_name(ik: IkModel) -> None:
    ctrl, plant, _ = make(ik)
    s = plant.state(0)
    names = tuple("x" if j == "left_arm_3" else j for j in s.joint_names)
    bad = s.model_copy(update={"joint_names": names})
    with pytest.raises(StateError, match="left_arm_3"):
        ctrl.step(bad, 0)


def test_infeasible_qp_holds_the_last_command_and_recovers(ik: IkModel, monkeypatch: pytest.MonkeyPatch) -> None:
    ctrl, plant, start = make(ik)
    stream = constant_stream(shifted(start.ee_left, dx=0.6), shifted(start.ee_right, dx=0.6), 2.0)
    real = mink.solve_ik
    fail = {"on": False}

    def flaky(*a: object, **k: object) -> np.ndarray:
        if fail["on"]:
            raise mink.NoSolutionFound("daqp")
        return real(*a, **k)  # type: ignore[arg-type]

    monkeypatch.setattr(mink, "solve_ik", flaky)
    log = rollout(ctrl, plant, stream[:5], 50)
    assert log.mode[-1] == "track" and np.abs(log.base_velocity[-1]).max() > 0.05
    fail["on"] = True
    n = round(float(np.linalg.norm(log.base_velocity[-1, :2])) / (ctrl.cfg.base_max_linear_acc * ctrl.dt)) + 5
    log2 = rollout(ctrl, plant, stream[5:], n, t0_ns=500 * MS)
    assert set(log2.reason) == {"infeasible"} and ctrl.counters["infeasible"] == n
    _assert_base_stops_at_the_acceleration_limit(ctrl, log2.base_velocity, log.base_velocity[-1])
    assert np.all(log2.dq_cmd == 0.0)
    np.testing.assert_array_equal(log2.q_cmd, np.tile(log.q_cmd[-1], (n, 1)))
    fail["on"] = False
    t3 = 500 * MS + n * 10 * MS
    log3 = rollout(ctrl, plant, [tg for tg in stream if tg.start_ns >= t3], 30, t0_ns=t3)
    assert log3.mode[0] == "track" and ctrl.counters["infeasible"] == n


def test_start_outside_joint_limits_is_clamped_and_tracks(ik: IkModel) -> None:
    body = dict(READY_POSE)
    body["right_arm_3"] = 0.0175 + 0.05  # 0.05 rad past its upper limit (the notes' infeasible case)
    body["left_arm_1"] = -0.0175 - 0.05
    ctrl, plant, start = make(ik, plant_kw={"body_q": body})
    mon = InvariantMonitor(ctrl, check_collision=False)
    stream = constant_stream(shifted(start.ee_left, dz=0.05), shifted(start.ee_right, dz=0.05), 1.0)
    log = rollout(ctrl, plant, stream, 100, on_tick=mon)
    assert set(log.mode) == {"track"} and ctrl.counters["infeasible"] == 0
    assert ctrl.counters["seed_clamped"] >= 1
    i = COMMAND_JOINTS.index("right_arm_3")
    assert np.all(log.q_cmd[:, i] <= ik.body_upper[BODY_JOINTS.index("right_arm_3")] + 1e-9)
    assert mon.report.violations.get("joint_velocity", 0) == 0


def test_start_outside_the_com_bound_stays_feasible_and_walks_back_inside(ik: IkModel) -> None:
    # Chest upright (pitch sum 0) but shifted 0.095 m forward of r* = (0, 0): outside b_x = 0.08.
    body = {**READY_POSE, "torso_1": 0.6, "torso_2": -0.9, "torso_3": 0.3}
    ctrl, plant, start = make(ik, plant_kw={"body_q": body}, com_offset=(0.0, 0.0))
    stream = constant_stream(start.ee_left, start.ee_right, 1.5)
    offsets: list[float] = []
    log = rollout(
        ctrl,
        plant,
        stream,
        150,
        on_tick=lambda i, c, p, cmd: offsets.append(float(c.torso_offset.value(c.configuration)[0])),
    )
    assert offsets[0] > 0.08 + 0.01
    assert ctrl.counters["infeasible"] == 0 and set(log.mode) == {"track"}
    first_inside = next(i for i, x in enumerate(offsets) if x <= 0.08 + 1e-9)
    assert first_inside < 30
    assert all(abs(x) <= 0.08 + 1e-9 for x in offsets[first_inside:])
    assert np.all(np.diff(offsets[: first_inside + 1]) < 0)  # monotone return


def test_start_in_self_collision_moves_out_not_deeper(ik: IkModel) -> None:
    body = dict(READY_POSE)
    body["left_arm_1"] = -0.0174  # upper arm pressed against the chest beyond d_safe
    ctrl, plant, start = make(ik, plant_kw={"body_q": body})
    mon = InvariantMonitor(ctrl)
    d0 = mon.min_proxy_distance()
    stream = constant_stream(shifted(start.ee_left, dy=-0.05), shifted(start.ee_right, dy=0.05), 1.0)
    rollout(ctrl, plant, stream, 80, on_tick=mon)
    assert ctrl.counters["infeasible"] == 0
    assert mon.report.min_proxy_distance >= min(d0, ctrl.cfg.collision.d_safe) - 1e-6


def test_base_ramp_rate_is_configurable_up_to_the_acceleration_limit(ik: IkModel) -> None:
    ctrl, plant, start = make(ik, hold_base_decel_linear=0.5, target_step={"mode": "off"})
    log = rollout(ctrl, plant, _running_away(start.ee_left, start.ee_right), 400)
    i0 = log.reason.index("watchdog")
    steps = -np.diff(log.base_velocity[i0 - 1 :, 0])
    assert steps.max() == pytest.approx(0.5 * ctrl.dt, abs=1e-9)
    assert math.isclose(float(log.base_velocity[-1, 0]), 0.0)
    ctrl, plant, start = make(ik, base_max_linear_acc=10.0, hold_base_decel_linear=10.0, target_step={"mode": "off"})
    log = rollout(ctrl, plant, _running_away(start.ee_left, start.ee_right), 200)
    steps = -np.diff(log.base_velocity[log.reason.index("watchdog") - 1 :, 0])
    assert steps.max() == pytest.approx(10.0 * ctrl.dt, abs=1e-9)
    with pytest.raises(ValidationError, match="exceeds the base's acceleration limit"):
        WbcConfig(hold_base_decel_linear=2.0)  # the base could not follow


def test_repeated_and_reordered_targets_are_ignored_but_a_restarted_sender_is_accepted(ik: IkModel) -> None:
    ctrl, _, start = make(ik)
    a = target(5, 100 * MS, start.ee_left, start.ee_right)
    assert ctrl.set_target(a, received_ns=100 * MS)
    assert not ctrl.set_target(a, received_ns=110 * MS)  # repeated
    assert not ctrl.set_target(target(4, 50 * MS, start.ee_left, start.ee_right))  # older
    assert ctrl.set_target(target(1, 300 * MS, start.ee_left, start.ee_right))  # the bridge restarted
    assert ctrl.counters["stale_targets"] == 2 and ctrl.counters["targets"] == 2


def test_commands_are_valid_wire_messages(ik: IkModel) -> None:
    ctrl, plant, start = make(ik)
    stream = constant_stream(shifted(start.ee_left, dz=0.05), shifted(start.ee_right, dz=0.05), 0.5)
    log = rollout(ctrl, plant, stream, 30, keep_commands=True)
    for cmd in log.commands:
        back = codec.decode(codec.encode(cmd), RobotCommand)  # validates like every receiver does
        assert back.joint_names == COMMAND_JOINTS and back.seq == cmd.seq
        np.testing.assert_array_equal(back.q, cmd.q)
    assert [c.seq for c in log.commands] == list(range(1, 31))
    assert [c.stamp_ns for c in log.commands] == [i * 10 * MS for i in range(30)]


def test_a_frozen_joint_that_drifts_is_commanded_back_not_followed(ik: IkModel) -> None:
    ctrl, plant, start = make(ik)
    stream = constant_stream(shifted(start.ee_left, dz=0.05), shifted(start.ee_right, dz=0.05), 1.0)
    rollout(ctrl, plant, stream[:3], 30)
    i = BODY_JOINTS.index("torso_0")
    plant.body_q[i] += 0.01  # the joint sagged (a physics plant or the real robot)
    log = rollout(ctrl, plant, stream[3:], 20, t0_ns=300 * MS)
    assert set(log.mode) == {"track"}
    assert np.all(log.q_cmd[:, COMMAND_JOINTS.index("torso_0")] == 0.0)  # its initial position
    assert np.all(log.dq_cmd[:, COMMAND_JOINTS.index("torso_0")] == 0.0)


def test_a_drifted_torso_pitch_sum_is_commanded_back_not_followed(ik: IkModel) -> None:
    """Like the frozen joints: torso_1 + torso_2 + torso_3 is commanded at its initial sum, so a sum that drifted
    on the robot (physics, servo error) is pulled back; the velocities still sum to zero."""
    ctrl, plant, start = make(ik)
    stream = constant_stream(shifted(start.ee_left, dz=0.05), shifted(start.ee_right, dz=0.05), 1.0)
    log0 = rollout(ctrl, plant, stream[:3], 30)
    pitch = [COMMAND_JOINTS.index(j) for j in ("torso_1", "torso_2", "torso_3")]
    s0 = float(log0.q_cmd[0, pitch].sum())
    plant.body_q[BODY_JOINTS.index("torso_2")] += 0.01  # the measured sum drifted by 10 mrad
    log = rollout(ctrl, plant, stream[3:], 20, t0_ns=300 * MS)
    assert set(log.mode) == {"track"}
    np.testing.assert_allclose(log.q_cmd[:, pitch].sum(axis=1), s0, atol=1e-12)
    assert np.abs(log.dq_cmd[:, pitch].sum(axis=1)).max() <= 1e-12
    assert np.all(log.q_cmd[:, pitch] >= ik.body_lower[[BODY_JOINTS.index(j) for j in UPRIGHT]] - 1e-12)
