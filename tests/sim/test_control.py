"""The plant follows RobotCommands like the real robot: holonomic base with acceleration limits, joint and
gripper servos, watchdog hold, and the driver's command validation."""

from __future__ import annotations

import numpy as np
import pytest

from common.robot_model import COMMAND_JOINTS, velocity_limits
from services.sim.plant import SimPlant
from tests.sim.conftest import command, sim_config

DT = 0.01
JOINT_TOL_RAD = 1e-3  # steady state after 0.5 s
TRACK_TOL_RAD = 1.5e-3  # 0.1 rad, 0.5 Hz sine with velocity feed-forward (measured 0.7e-3)
ACC_TOL = 1.05  # measured acceleration may exceed the limit by 5 % (servo transient)


def _run(plant: SimPlant, steps: int, **kw: object) -> np.ndarray:
    """Step with a constant command; returns the base-frame velocity after every step."""
    out = []
    for _ in range(steps):
        plant.step(command(plant, **kw))  # type: ignore[arg-type]
        out.append(plant.base_velocity())
    return np.array(out)


@pytest.mark.parametrize(
    ("v", "axis"),
    [((0.6, 0.0, 0.0), 0), ((0.0, -0.6, 0.0), 1), ((0.0, 0.0, 0.8), 2)],
    ids=["vx", "vy", "wz"],
)
def test_base_moves_holonomically_under_acceleration_limits(plant: SimPlant, v: tuple[float, ...], axis: int) -> None:
    """Each base axis alone reaches its commanded velocity, the others stay still, and the acceleration never
    exceeds the configured limit (linear and angular)."""
    vel = _run(plant, 150, v=v)
    np.testing.assert_allclose(vel[-1], v, atol=2e-3)
    acc = np.diff(np.vstack([np.zeros(3), vel]), axis=0) / DT
    lim = plant.cfg.base.max_ang_acc if axis == 2 else plant.cfg.base.max_lin_acc
    assert np.abs(acc[:, axis]).max() <= lim * ACC_TOL
    # It takes v / a to get there: not faster than the limit allows.
    t_reach = (np.argmax(np.abs(vel[:, axis]) >= 0.95 * abs(v[axis])) + 1) * DT
    assert t_reach >= 0.95 * abs(v[axis]) / lim
    others = [i for i in range(3) if i != axis]
    assert np.abs(vel[:, others]).max() < 5e-3


def test_base_velocity_is_in_the_base_frame(plant: SimPlant) -> None:
    """Commanding +vx after turning 90 degrees moves the robot along world +y."""
    plant.set_base_pose(0.0, 0.0, np.pi / 2)
    _run(plant, 200, v=(0.5, 0.0, 0.0))
    x, y = plant.base_pose()[:2]
    assert y > 0.6 and abs(x) < 0.01


def test_base_drives_an_arc_when_translating_and_turning(plant: SimPlant) -> None:
    """vx with wz gives a circle of radius vx / wz (the velocity is rotated by the current yaw every step)."""
    centres = []
    for k in range(400):
        plant.step(command(plant, v=(0.5, 0.0, 0.5)))
        if k >= 100:  # at speed: the centre of curvature (radius 1 to the robot's left) must not move
            x, y, yaw = plant.data.qpos[plant.idx.base_qpos]
            centres.append((x - np.sin(yaw), y + np.cos(yaw)))
    np.testing.assert_allclose(plant.base_velocity(), (0.5, 0.0, 0.5), atol=0.01)
    c = np.array(centres)
    assert np.abs(c - c[0]).max() < 0.01


def test_base_speed_clamped_and_counted(plant: SimPlant) -> None:
    vel = _run(plant, 300, v=(3.0, 4.0, 5.0))
    lin = plant.cfg.base.max_lin_vel
    np.testing.assert_allclose(vel[-1], (0.6 * lin, 0.8 * lin, plant.cfg.base.max_ang_vel), atol=5e-3)
    assert plant.counters["clamped_base"] == 300


def test_joint_targets_are_reached(plant: SimPlant) -> None:
    """A step of +-0.2 rad on every joint is reached within JOINT_TOL_RAD after 0.5 s."""
    q = plant.initial_q + np.where(np.arange(len(COMMAND_JOINTS)) % 2 == 0, 0.2, -0.2)
    q = np.clip(q, plant.limits.q_lo, plant.limits.q_hi)
    for _ in range(50):
        plant.step(command(plant, q=q))
    assert np.abs(plant.q() - q).max() < JOINT_TOL_RAD
    assert np.abs(plant.state().dq).max() < 0.01


def test_joint_trajectory_tracked_with_velocity_feed_forward(plant: SimPlant) -> None:
    """100 Hz targets of a 0.1 rad, 0.5 Hz sine (the WBC's rate), each the position for the end of its step,
    are tracked within TRACK_TOL_RAD."""
    q0 = plant.initial_q
    w = 2 * np.pi * 0.5
    errs = []
    for k in range(150):
        t_end = (k + 1) * DT
        q = q0 + 0.1 * np.sin(w * t_end)
        dq = np.full(len(q0), 0.1 * w * np.cos(w * t_end))
        plant.step(command(plant, q=q, dq=dq))
        errs.append(np.abs(plant.q() - q).max())
    assert max(errs[30:]) < TRACK_TOL_RAD


@pytest.mark.parametrize("width", [0.0, 0.03, 0.08])
def test_gripper_width_follows(plant: SimPlant, width: float) -> None:
    for _ in range(40):
        plant.step(command(plant, widths=(width, plant.cfg.gripper.width_max - width)))
    np.testing.assert_allclose(plant.gripper_widths(), (width, plant.cfg.gripper.width_max - width), atol=1e-3)
    np.testing.assert_allclose(plant.state().gripper_widths, plant.gripper_widths())


def test_watchdog_holds_joints_and_ramps_base_to_zero(plant: SimPlant) -> None:
    """Commands stop: after watchdog_s the base decelerates at the limit to 0 and joints keep the last target."""
    q = plant.initial_q + 0.1
    q = np.clip(q, plant.limits.q_lo, plant.limits.q_hi)
    _run(plant, 120, v=(0.8, 0.0, 0.0), q=q)
    assert plant.base_velocity()[0] == pytest.approx(0.8, abs=2e-3)
    wd_steps = round(plant.cfg.watchdog_s / DT)
    vel = []
    for _ in range(wd_steps + 100):
        plant.step()  # no command
        vel.append(plant.base_velocity()[0])
    vel_a = np.array(vel)
    assert vel_a[: wd_steps - 1].min() > 0.79  # still driving inside the watchdog window
    assert plant.watchdog_active and plant.state().mode == "hold"
    assert plant.counters["watchdog_holds"] == 1
    dec = -np.diff(vel_a) / DT
    assert dec.max() <= plant.cfg.base.max_lin_acc * ACC_TOL  # a ramp, not a jump
    assert abs(vel_a[-1]) < 1e-3
    assert np.abs(plant.q() - q).max() < JOINT_TOL_RAD
    # The next valid command ends the hold.
    plant.step(command(plant, q=q))
    assert not plant.watchdog_active and plant.state().mode == "ok"


def test_hold_mode_command_stops_the_base(plant: SimPlant) -> None:
    _run(plant, 100, v=(0.5, 0.0, 0.0))
    vel = _run(plant, 100, v=(0.5, 0.0, 0.0), mode="hold")
    assert abs(vel[-1, 0]) < 1e-3 and plant.state().mode == "hold"


def test_joint_targets_clamped_to_limits_and_counted(plant: SimPlant) -> None:
    q = plant.initial_q
    q[COMMAND_JOINTS.index("torso_0")] = 1.0  # model range +-0.26
    for _ in range(60):
        plant.step(command(plant, q=q))
    assert plant.counters["clamped_q"] == 60
    assert plant.q()[COMMAND_JOINTS.index("torso_0")] == pytest.approx(plant.limits.q_hi[0], abs=1e-3)


def test_gripper_and_feed_forward_clamped_and_counted(plant: SimPlant) -> None:
    plant.step(command(plant, widths=(0.5, -0.1), dq=np.full(len(COMMAND_JOINTS), 100.0)))
    assert plant.counters["clamped_gripper"] == 1
    assert plant.counters["clamped_dq"] == 1
    c = plant.last_command
    assert c is not None
    np.testing.assert_array_equal(c.gripper_widths, (plant.cfg.gripper.width_max, plant.cfg.gripper.width_min))
    np.testing.assert_array_equal(np.abs(c.dq), velocity_limits())


def test_commands_in_another_joint_order_are_reordered(plant: SimPlant) -> None:
    names = tuple(reversed(COMMAND_JOINTS))
    q = plant.initial_q + 0.05
    q = np.clip(q, plant.limits.q_lo, plant.limits.q_hi)
    plant.step(command(plant, q=q[::-1], names=names))
    assert plant.last_command is not None
    np.testing.assert_array_equal(plant.last_command.q, q)


@pytest.mark.parametrize(
    "names",
    [
        COMMAND_JOINTS[:-1],  # neck joint missing
        (*COMMAND_JOINTS[:-1], "tail_0"),  # unknown joint
        (*COMMAND_JOINTS[:-1], COMMAND_JOINTS[0]),  # duplicate
    ],
    ids=["missing", "unknown", "duplicate"],
)
def test_unknown_joint_layouts_rejected_and_counted(plant: SimPlant, names: tuple[str, ...]) -> None:
    """The command is refused, the previous targets stay, and the error names the problem."""
    before = plant.initial_q
    plant.step(command(plant, q=np.full(len(names), 0.3), names=names))
    assert plant.counters["command_rejected_layout"] == 1
    assert "commands_applied" not in plant.counters
    assert plant.last_command is None
    assert "joint layout refused" in plant.last_reject
    assert np.abs(plant.q() - before).max() < 1e-3


def test_plant_protocol_of_the_wbc(plant: SimPlant) -> None:
    """``state(t_ns)`` stamps, ``apply(command, dt_s)`` advances dt_s (common.robot_interface.Plant's protocol)."""
    t0 = plant.t_ns
    plant.apply(command(plant, v=(0.2, 0.0, 0.0)), 0.02)
    assert plant.t_ns == t0 + 20_000_000
    assert plant.state(123).capture_ns == 123 and plant.state().capture_ns == plant.t_ns
    with pytest.raises(ValueError, match="multiple of physics_dt"):
        plant.apply(command(plant), 0.003)


def test_hostile_command_every_joint_at_its_limit_and_50_m_s_cannot_make_the_robot_explode(plant: SimPlant) -> None:
    """A valid RobotCommand from an outside publisher: every joint at its upper limit, base 50 m/s forward.
    Before the slew limit this drove the base to 9.4 m/s, a TCP to 84 m/s and joints to 140 rad/s. The gate
    clamps it to the limits and to v_max dt (+ margin) from the measured state, so the robot moves at most at
    its own speed limits (measured: joints <= 0.93 x limit, base 1.0 m/s, TCP 4.7 m/s, <= 1.4 mrad servo
    overshoot at the joint limits)."""
    n = len(COMMAND_JOINTS)
    hostile = command(plant, q=plant.limits.q_hi.copy(), v=(50.0, 0.0, 0.0))
    vmax = velocity_limits()
    prev = np.asarray(plant.state().ee_left)[:3]
    tcp_speed = base_speed = speed_ratio = overshoot = 0.0
    for _ in range(300):
        plant.step(hostile)
        s = plant.state()
        q = np.asarray(s.q)
        speed_ratio = max(speed_ratio, float(np.max(np.abs(np.asarray(s.dq)) / vmax)))
        overshoot = max(overshoot, float(np.max(np.maximum(q - plant.limits.q_hi, plant.limits.q_lo - q))))
        base_speed = max(base_speed, float(np.hypot(*np.asarray(s.base_velocity)[:2])))
        ee = np.asarray(s.ee_left)[:3]
        tcp_speed = max(tcp_speed, float(np.linalg.norm(ee - prev)) / DT)
        prev = ee
    assert speed_ratio <= 1.0
    assert overshoot < 2e-3
    assert base_speed <= plant.cfg.base.max_lin_vel * 1.01
    assert tcp_speed < 6.0
    assert plant.counters["slew_q"] > 0 and plant.counters["slew_base"] > 0
    assert n == len(plant.limits.q_hi)


def test_without_the_slew_limit_the_hostile_command_explodes() -> None:
    """The reproduction: the same command with ``joints.slew_limit`` off drives joints far past their speed."""
    p = SimPlant(sim_config(joints={"slew_limit": False}))
    try:
        hostile = command(p, q=p.limits.q_hi.copy(), v=(50.0, 0.0, 0.0))
        worst = 0.0
        for _ in range(100):
            p.step(hostile)
            worst = max(worst, float(np.max(np.abs(np.asarray(p.state().dq)) / velocity_limits())))
        assert worst > 5.0
    finally:
        p.close()
