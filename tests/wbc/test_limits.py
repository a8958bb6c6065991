"""The custom QP rows (base-frame velocity box, CoM bound, collision fix, joint sum, position bounds) and the
output gate that rejects a corrupted solution."""

from __future__ import annotations

import copy
import dataclasses
import math

import mink
import mujoco
import numpy as np
import pytest

from common.errors import ModelError
from common.robot_model import BODY_JOINTS, COMMAND_JOINTS
from services.wbc.config import WbcConfig
from services.wbc.controller import WholeBodyController
from services.wbc.ik_model import IkModel
from services.wbc.limits import BaseVelocityLimit, JointBoxLimit, SelfCollisionLimit
from services.wbc.plant import READY_POSE
from services.wbc.tasks import JointSumTask
from tests.wbc.helpers import F64, constant_stream, make, shifted


def _ready(ik: IkModel, base: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> mink.Configuration:
    body = np.array([READY_POSE.get(j, 0.0) for j in BODY_JOINTS])
    return mink.Configuration(ik.model, ik.q_from(np.array(base), body))


def test_base_velocity_box_rows_are_in_the_base_frame(ik: IkModel) -> None:
    yaw = 0.7
    cfg = _ready(ik, (0.0, 0.0, yaw))
    lim = BaseVelocityLimit(ik.nv, ik.base_dofadr, 0.9, 0.9, shape="box")
    G, h = lim.compute_qp_inequalities(cfg, 0.01)
    dq = np.zeros(ik.nv)
    dq[ik.base_dofadr] = [0.004, -0.007, 0.002]  # world dx, dy, dyaw over one tick
    c, s = math.cos(yaw), math.sin(yaw)
    vb = np.array([c * 0.004 + s * -0.007, -s * 0.004 + c * -0.007])  # base-frame displacement
    np.testing.assert_allclose(G @ dq, [vb[0], -vb[0], vb[1], -vb[1], 0.002, -0.002], atol=1e-15)
    np.testing.assert_allclose(h, [0.009] * 6)


def _pull_base(ik: IkModel, yaw: float, goal: tuple[float, float], shape: str) -> tuple[float, float]:
    """One QP pulling the base toward a far world point: (vx, vy) in the base frame."""
    cfg = _ready(ik, (0.0, 0.0, yaw))
    task = mink.FrameTask("base", "body", position_cost=1.0, orientation_cost=1.0)
    task.set_target(mink.SE3.from_translation(np.array([goal[0], goal[1], 0.0])))
    lim = BaseVelocityLimit(ik.nv, ik.base_dofadr, 0.9, 0.9, shape=shape)
    v = mink.solve_ik(cfg, [task], 0.01, "daqp", limits=[lim])
    vx_w, vy_w = v[ik.base_dofadr[:2]]
    c, s = math.cos(yaw), math.sin(yaw)
    return c * vx_w + s * vy_w, -s * vx_w + c * vy_w


@pytest.mark.parametrize("yaw", [0.0, math.pi / 4, 2.0])
def test_base_disc_bounds_speed_in_every_direction(ik: IkModel, yaw: float) -> None:
    for ang in np.linspace(0, 2 * math.pi, 13):
        vb = _pull_base(ik, yaw, (10 * math.cos(ang), 10 * math.sin(ang)), "disc")
        speed = math.hypot(*vb)
        assert 0.9 * math.cos(math.pi / 16) - 1e-9 <= speed <= 0.9 + 1e-9
    vb = _pull_base(ik, yaw, (10 * math.cos(yaw), 10 * math.sin(yaw)), "disc")  # straight ahead
    assert vb[0] == pytest.approx(0.9, rel=1e-6) and abs(vb[1]) < 1e-6


def test_base_box_allows_the_diagonal_of_the_base_frame(ik: IkModel) -> None:
    """Base turned 45 deg, pulled along world x (its diagonal): the base-frame box gives 0.9 on both base axes,
    i.e. 0.9*sqrt(2) along world x; a world-frame box would cap world x at 0.9."""
    vb = _pull_base(ik, math.pi / 4, (10.0, 0.0), "box")
    assert max(abs(vb[0]), abs(vb[1])) <= 0.9 + 1e-9
    assert math.hypot(*vb) == pytest.approx(0.9 * math.sqrt(2.0), rel=1e-6)


def test_base_shape_is_validated(ik: IkModel) -> None:
    with pytest.raises(ValueError, match="'box', 'disc'"):
        BaseVelocityLimit(ik.nv, ik.base_dofadr, 0.9, 0.9, shape="ellipse")
    with pytest.raises(ValueError, match="multiple of 4"):
        BaseVelocityLimit(ik.nv, ik.base_dofadr, 0.9, 0.9, sides=6)


def test_joint_box_is_configuration_bounds_and_velocity_limits_together(ik: IkModel) -> None:
    body = np.array([READY_POSE.get(j, 0.0) for j in BODY_JOINTS])
    body[BODY_JOINTS.index("left_arm_3")] = 0.0174533 - 0.001  # 1 mrad below its upper limit
    cfg = mink.Configuration(ik.model, ik.q_from(np.zeros(3), body))
    vmax = np.full(len(BODY_JOINTS), 2.0)
    lim = JointBoxLimit(ik.nv, ik.body_dofadr, ik.body_qadr, ik.body_lower, ik.body_upper, vmax, 0.95)
    G, h = lim.compute_qp_inequalities(cfg, 0.01)
    n = len(BODY_JOINTS)
    q = cfg.data.qpos[ik.body_qadr]
    np.testing.assert_allclose(h[:n], np.minimum(0.95 * (ik.body_upper - q), 0.02))
    np.testing.assert_allclose(h[n:], np.minimum(0.95 * (q - ik.body_lower), 0.02))
    k = BODY_JOINTS.index("left_arm_3")
    assert h[k] == pytest.approx(0.95e-3) and h[n + k] == pytest.approx(0.02)  # position vs velocity bound
    assert G.shape == (2 * n, ik.nv) and G[0, ik.body_dofadr[0]] == 1.0 and G[n, ik.body_dofadr[0]] == -1.0
    # Same feasible set as mink's two limits: compare the tightest bound per DoF.
    mk_c = mink.ConfigurationLimit(ik.model, gain=0.95).compute_qp_inequalities(cfg, 0.01)
    mk_v = mink.VelocityLimit(ik.model, dict(zip(BODY_JOINTS, vmax, strict=True))).compute_qp_inequalities(cfg, 0.01)
    for row, bound in zip(G, h, strict=True):
        tight = min(float(b) for Gm, hm in (mk_c, mk_v) for r, b in zip(Gm, hm, strict=True) if np.array_equal(r, row))
        assert bound == pytest.approx(tight)


def test_collision_rows_bound_the_per_tick_approach_not_the_approach_per_second(ik: IkModel) -> None:
    cfg = _ready(ik)
    kw = {"gain": 0.85, "minimum_distance_from_collisions": 0.01, "collision_detection_distance": 0.02}
    ours = SelfCollisionLimit(ik.model, ik.collision_pairs(), **kw)
    theirs = mink.CollisionAvoidanceLimit(ik.model, ik.collision_pairs(), **kw)
    _, h = ours.compute_qp_inequalities(cfg, 0.01)
    _, h_mink = theirs.compute_qp_inequalities(cfg, 0.01)
    active = h_mink[np.isfinite(h_mink)]
    assert len(h) == len(active) >= 2  # the two shoulders are within d_inf of the chest
    np.testing.assert_allclose(np.sort(h) * 100.0, np.sort(active))  # mink's bound is 1/dt = 100x looser
    assert np.all(h <= 0.85 * 0.01 + 1e-12)  # at most 85 % of the (< 1 cm) gap closes per tick


def test_joint_sum_row(ik: IkModel) -> None:
    dofs = [ik.dof_of(j) for j in ("torso_1", "torso_2", "torso_3")]
    t = JointSumTask(ik.nv, dofs)
    J = t.compute_jacobian(_ready(ik))
    assert J.shape == (1, ik.nv) and J.sum() == 3.0 and all(J[0, d] == 1.0 for d in dofs)
    with pytest.raises(ValueError, match="distinct"):
        JointSumTask(ik.nv, [dofs[0], dofs[0]])


@pytest.mark.parametrize(
    ("where", "value", "message"),
    [
        ("dq:left_arm_4", 6.0, "velocity"),  # above 0.9 * 360 deg/s
        ("dq:torso_0", 1e-3, "velocity"),  # a frozen joint moving
        ("q:right_arm_3", 0.5, "position"),  # beyond the 1 deg upper limit
        ("dq:torso_2", 0.05, "sum"),  # breaks torso_1 + torso_2 + torso_3 = 0
        ("base:0", 0.95, "base vx"),
        ("base:both", 0.7, "base speed"),  # |(0.7, 0.7)| = 0.99 > 0.9 although each axis is within 0.9
        ("q:left_arm_0", math.nan, "not finite"),
    ],
)
def test_output_check_names_each_violation(ik: IkModel, where: str, value: float, message: str) -> None:
    ctrl = WholeBodyController(WbcConfig(), ik)
    q = np.array([READY_POSE.get(j, 0.0) for j in COMMAND_JOINTS])
    dq = np.zeros(len(COMMAND_JOINTS))
    bv = np.zeros(3)
    assert ctrl.check.violations(q, dq, bv, np.array([0.05, 0.05])) == ()
    kind, name = where.split(":")
    if kind == "base":
        bv[[0, 1] if name == "both" else int(name)] = value
    else:
        (q if kind == "q" else dq)[COMMAND_JOINTS.index(name)] = value
    found = ctrl.check.violations(q, dq, bv, np.array([0.05, 0.05]))
    assert found and any(message in v for v in found), found


def test_corrupted_solution_is_never_forwarded(ik: IkModel, monkeypatch: pytest.MonkeyPatch) -> None:
    ctrl, plant, start = make(ik)
    stream = constant_stream(shifted(start.ee_left, dz=0.05), shifted(start.ee_right, dz=0.05), 1.0)
    ctrl.set_target(stream[0], received_ns=0)
    good = ctrl.step(plant.state(0), 0)
    assert good.mode == "track"
    plant.apply(good, ctrl.dt)
    real_solve = ctrl._solve

    def corrupted(goal: object) -> np.ndarray:
        v = real_solve(goal)  # type: ignore[arg-type]
        assert v is not None
        v = v.copy()
        v[ik.dof_of("right_arm_1")] = 50.0  # rad/s: far beyond the limit
        return v

    monkeypatch.setattr(ctrl, "_solve", corrupted)
    bad = ctrl.step(plant.state(10_000_000), 10_000_000)
    assert bad.mode == "hold" and ctrl.hold_reason == "violation"
    assert ctrl.counters["violations"] == 1
    np.testing.assert_array_equal(bad.q, good.q)  # the last checked command, held
    assert np.all(np.asarray(bad.dq) == 0.0) and np.all(np.asarray(bad.base_velocity) == 0.0)
    assert ctrl.last_info is not None and any("right_arm_1" in v for v in ctrl.last_info.violations)


def test_collision_guard_scales_a_step_that_would_cross_d_safe(ik: IkModel) -> None:
    """The QP rows are linear in the step; the guard checks the exact distance at ``q + dq``."""
    # Left upper arm swung in (left_arm_1 near its -1 deg limit): its elbow is ~13 mm from the chest.
    ctrl, plant, _ = make(ik, plant_kw={"body_q": {**READY_POSE, "left_arm_1": -0.0154}})
    ctrl.step(plant.state(0), 0)
    assert ctrl.guard is not None
    # One tick of -3 rad/s on left_arm_1 would bring it to ~8 mm: inside d_safe.
    v = np.zeros(ik.nv)
    v[ik.dof_of("left_arm_1")] = -3.0
    scaled = ctrl._guard_step(v)
    assert ctrl.counters["collision_scaled"] == 1 and ctrl.counters["collision_stop"] == 0
    assert 0.0 < abs(scaled[ik.dof_of("left_arm_1")]) < 3.0
    ctrl._scratch.qpos[:] = ctrl.configuration.data.qpos + scaled * ctrl.dt
    mujoco.mj_kinematics(ik.model, ctrl._scratch)
    assert not ctrl.guard.worsened(ik.model, ctrl.configuration.data, ctrl._scratch)
    # A harmless step passes unchanged.
    v_ok = np.zeros(ik.nv)
    v_ok[ik.dof_of("left_arm_1")] = +1.0
    np.testing.assert_array_equal(ctrl._guard_step(v_ok), v_ok)


def test_zero_collision_pairs_is_an_error(ik: IkModel) -> None:
    m = copy.deepcopy(ik.model)
    m.geom_conaffinity[:] = 0
    m.geom_contype[:] = 0
    with pytest.raises(ModelError, match="0 geom pairs"):
        WholeBodyController(WbcConfig(), dataclasses.replace(ik, model=m))


def _pull_base_from(
    ik: IkModel, yaw: float, goal: tuple[float, float, float], v_prev: tuple[float, float, float]
) -> F64:
    """One QP pulling the base toward a far world pose with the acceleration rows around ``v_prev``:
    (vx, vy, wz) in the base frame."""
    cfg = _ready(ik, (0.0, 0.0, yaw))
    task = mink.FrameTask("base", "body", position_cost=1.0, orientation_cost=1.0)
    c, s = math.cos(goal[2] / 2), math.sin(goal[2] / 2)
    task.set_target(mink.SE3(wxyz_xyz=np.array([c, 0.0, 0.0, s, goal[0], goal[1], 0.0])))
    lim = BaseVelocityLimit(ik.nv, ik.base_dofadr, 0.9, 0.9, a_max=1.0, alpha_max=2.0)
    lim.set_previous(np.array(v_prev))
    v = mink.solve_ik(cfg, [task], 0.01, "daqp", limits=[lim], primal_tol=1e-12)
    vx_w, vy_w, wz = v[ik.base_dofadr]
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([cy * vx_w + sy * vy_w, -sy * vx_w + cy * vy_w, wz])


@pytest.mark.parametrize("yaw", [0.0, 0.7])
def test_base_acceleration_rows_bound_the_change_from_the_previous_command(ik: IkModel, yaw: float) -> None:
    """Pulled hard in every direction, the base-frame velocity moves from the previous command by at most
    a dt = 0.01 m/s (a 16-gon inside that disc) and alpha dt = 0.02 rad/s, and by almost that much."""
    prev = np.array([0.3, -0.2, 0.1])
    for ang in np.linspace(0.0, 2 * math.pi, 9)[:-1]:
        d = (math.cos(ang + yaw), math.sin(ang + yaw))  # world direction of the pull
        vb = _pull_base_from(ik, yaw, (50 * d[0], 50 * d[1], 3.0), tuple(prev))
        dv = vb - prev
        assert 0.01 * math.cos(math.pi / 16) - 1e-9 <= math.hypot(dv[0], dv[1]) <= 0.01 + 1e-9
        assert dv[2] == pytest.approx(0.02, abs=1e-9)  # yaw pulled positive, at its limit
        assert float(np.dot(dv[:2], [math.cos(ang), math.sin(ang)])) > 0.009  # along the pull (base frame)


def test_base_acceleration_rows_stay_feasible_at_and_beyond_the_velocity_bound(ik: IkModel) -> None:
    # At the bound, pulled further out: stays on the bound (the intersection holds the previous command).
    vb = _pull_base_from(ik, 0.0, (50.0, 0.0, 3.0), (0.9, 0.0, 0.9))
    assert vb[0] == pytest.approx(0.9, abs=1e-9) and vb[2] == pytest.approx(0.9, abs=1e-9)
    # Beyond the bound (limits changed since): still feasible; back inside the velocity bound at once.
    vb = _pull_base_from(ik, 0.0, (50.0, 0.0, 3.0), (1.5, 0.0, 1.5))
    assert math.hypot(vb[0], vb[1]) <= 0.9 + 1e-9 and vb[2] <= 0.9 + 1e-9
    # Pulled backward while moving forward fast: it brakes at the limit instead of reversing.
    vb = _pull_base_from(ik, 0.0, (-50.0, 0.0, 0.0), (0.9, 0.0, 0.0))
    assert vb[0] == pytest.approx(0.89, abs=1e-9)
    lim = BaseVelocityLimit(ik.nv, ik.base_dofadr, 0.9, 0.9, a_max=1.0, alpha_max=2.0, shape="box")
    lim.set_previous(np.array([0.9, 0.9, 0.0]))
    G, h = lim.compute_qp_inequalities(_ready(ik), 0.01)
    assert G is not None and h is not None
    assert G.shape[0] == 4 + 16 + 2  # box rows, the acceleration 16-gon, yaw
    dq = np.zeros(ik.nv)
    dq[ik.base_dofadr] = [0.009, 0.009, 0.0]  # the previous command over one tick (yaw 0): feasible
    assert np.all(G @ dq <= h + 1e-15)


def test_output_check_rejects_a_base_velocity_jump(ik: IkModel) -> None:
    ctrl = WholeBodyController(WbcConfig(), ik)
    q = np.array([READY_POSE.get(j, 0.0) for j in COMMAND_JOINTS])
    dq = np.zeros(len(COMMAND_JOINTS))
    w = np.array([0.05, 0.05])
    prev = np.array([0.5, 0.0, 0.2])
    assert ctrl.check.violations(q, dq, np.array([0.51, 0.0, 0.22]), w, prev) == ()
    found = ctrl.check.violations(q, dq, np.array([0.52, 0.0, 0.2]), w, prev)
    assert any("base velocity change" in v for v in found), found
    found = ctrl.check.violations(q, dq, np.array([0.5, 0.0, 0.25]), w, prev)
    assert any("base wz change" in v for v in found), found
    assert ctrl.check.violations(q, dq, np.array([0.52, 0.0, 0.2]), w) == ()  # no previous command: not checked


def test_collision_rows_demand_separation_inside_d_safe(ik: IkModel) -> None:
    body = np.array([READY_POSE.get(j, 0.0) for j in BODY_JOINTS])
    body[BODY_JOINTS.index("left_arm_1")] = -0.05  # upper arm 7.7 mm from the chest: inside d_safe
    cfg = mink.Configuration(ik.model, ik.q_from(np.zeros(3), body))
    kw = {"gain": 0.85, "minimum_distance_from_collisions": 0.01, "collision_detection_distance": 0.02}
    lim = SelfCollisionLimit(ik.model, ik.collision_pairs(), recovery=0.2, **kw)
    _, h = lim.compute_qp_inequalities(cfg, 0.01)
    assert h is not None
    assert lim.recovering and h.min() < 0.0  # must move apart ...
    assert h.min() >= -0.2 * 0.01 - 1e-12  # ... by at most 20 % of d_safe per tick
    lim.allow_recovery = False
    _, h0 = lim.compute_qp_inequalities(cfg, 0.01)
    assert h0 is not None
    assert not lim.recovering and h0.min() == 0.0  # the fallback: no further approach only
    with pytest.raises(ValueError, match="recovery"):
        SelfCollisionLimit(ik.model, ik.collision_pairs(), recovery=1.0, **kw)


def test_collision_guard_scales_the_body_step_and_keeps_the_base_step(ik: IkModel) -> None:
    ctrl, plant, _ = make(ik, plant_kw={"body_q": {**READY_POSE, "left_arm_1": -0.0154}})
    ctrl.step(plant.state(0), 0)
    v = np.zeros(ik.nv)
    v[ik.dof_of("left_arm_1")] = -3.0  # would cross d_safe (see above)
    v[ik.base_dofadr] = [0.005, -0.003, 0.01]  # a base step within the acceleration limit from rest
    scaled = ctrl._guard_step(v)
    assert ctrl.counters["collision_scaled"] == 1
    np.testing.assert_array_equal(scaled[ik.base_dofadr], v[ik.base_dofadr])  # rigid motion: kept
    assert 0.0 < abs(scaled[ik.dof_of("left_arm_1")]) < 3.0
