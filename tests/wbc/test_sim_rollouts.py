"""Closed-loop rollouts of the WBC against the MuJoCo physics sim (``services.sim.SimPlant``, light render
profile, no cameras): issue 4's guarantees measured on a plant with servo dynamics, contacts and an
acceleration-limited base.

Command-side guarantees are exact (the same tolerances as on the kinematic test plant). Quantities measured on
the plant carry a stated physics tolerance: the joint servos (10 Hz bandwidth) lag their references, gravity
and the arms' reaction forces load the locked torso joints, and the base's velocity servo lags its reference.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pytest
from numpy.typing import NDArray

from common.robot_interface import Plant
from common.robot_model import BODY_JOINTS, COMMAND_JOINTS, velocity_limits
from common.schemas import RobotCommand, WbcTarget
from services.sim.config import CameraConfig, CamerasConfig, SimConfig
from services.sim.plant import SimPlant
from services.wbc.config import WbcConfig
from services.wbc.controller import UPRIGHT_JOINTS, WholeBodyController
from services.wbc.ik_model import IkModel
from services.wbc.invariants import InvariantMonitor
from services.wbc.rollout import RolloutLog, rollout
from services.wbc.trajectories import REFERENCE_TRAJECTORIES, Start, rotate_local, targets_for
from tests.wbc.helpers import MS, TARGET_PERIOD_NS, constant_stream, shifted, target

F64 = NDArray[np.float64]
BY_NAME = {t.name: t for t in REFERENCE_TRAJECTORIES}
N_BODY = len(BODY_JOINTS)
FROZEN = [COMMAND_JOINTS.index(j) for j in ("torso_0", "torso_4", "torso_5")]
UPRIGHT = [COMMAND_JOINTS.index(j) for j in UPRIGHT_JOINTS]

# Stated tolerances for quantities measured on the physics plant (worst cases measured in brackets: laundry
# preset, empty scene, seed 0):
FROZEN_TOL = 2e-3  # rad: locked torso joints' deviation from their start (servo deflection) [4e-4]
SUM_TOL = 2e-3  # rad: drift of the measured torso_1 + torso_2 + torso_3 [9e-4]
FULL_ACCEL_TOL = 5e-3  # rad: both of the above while the base accelerates at its limit for ~1 s [3e-3]
COM_TOL = 2e-3  # m: measured torso offset beyond the CoM-over-base bound [inside by 8 cm]
# m: measured proxy distance below d_safe, arms crossing. The damper only starts at d_inf = 2 cm; arms that
# approach at ~0.5 m/s overshoot the commanded stop by their servo lag (~4 mm) and are then pushed back out.
PROXY_TOL = 5e-3  # [4.4e-3]
# m/s, rad/s: measured base velocity beyond its 0.9 bound. The sim's base velocity servo rings around its
# reference (~20 Hz, +-0.1 m/s) when the base turns while translating at full speed with the arms dragging;
# the reference itself never exceeds the command. [0.12 in the base-velocity test; < 0.01 elsewhere]
BASE_MEAS_TOL = 0.15
JOINT_MEAS_RATIO = 1.0  # measured |dq| / (0.9 x limit): the servos may overshoot, but stay under the full limit
TRACK_P95_MM = 1.0  # TCP error vs the previous tick's interpolated target, worse hand [p95 0.62]
TRACK_MAX_MM = 3.0  # [max 1.3 (table_sweep: the hands ask more than the base's acceleration for a moment)]


def _no_cameras() -> CamerasConfig:
    off = CameraConfig(enabled=False)
    return CamerasConfig(head=off, wrist_left=off, wrist_right=off)


@pytest.fixture(scope="module")
def sim() -> Iterator[SimPlant]:
    """One empty-scene physics plant (light render profile, nothing rendered); tests reset it."""
    p = SimPlant(SimConfig(cameras=_no_cameras(), render_profile="light"))
    yield p
    p.close()


@dataclass
class Measured:
    """What the plant did, per tick (read before the tick's command is applied)."""

    q: list[F64] = field(default_factory=list)  # (22,) COMMAND_JOINTS
    dq: list[F64] = field(default_factory=list)
    base_velocity: list[F64] = field(default_factory=list)  # base frame
    base_reference: list[F64] = field(default_factory=list)  # the sim's acceleration-limited reference
    ee: list[tuple[F64, F64]] = field(default_factory=list)

    def arrays(self) -> dict[str, F64]:
        return {k: np.array(getattr(self, k)) for k in ("q", "dq", "base_velocity", "base_reference")}


def _run(
    ctrl: WholeBodyController,
    plant: SimPlant,
    targets: list[WbcTarget],
    steps: int,
    monitor: InvariantMonitor | None = None,
    *,
    t0_ns: int | None = None,
) -> tuple[RolloutLog, Measured]:
    meas = Measured()

    def hook(i: int, c: WholeBodyController, p: Plant, cmd: RobotCommand) -> None:
        s = plant.state()
        meas.q.append(np.asarray(s.q))
        meas.dq.append(np.asarray(s.dq))
        meas.base_velocity.append(np.asarray(s.base_velocity))
        r = plant.base_reference
        meas.base_reference.append(np.array([r.vx, r.vy, r.wz]))
        meas.ee.append((np.asarray(s.ee_left), np.asarray(s.ee_right)))
        if monitor is not None:
            monitor(i, c, p, cmd)

    t0 = plant.t_ns if t0_ns is None else t0_ns
    assert t0 == plant.t_ns, "the sim's clock and the rollout's must agree"
    log = rollout(ctrl, plant, targets, steps, t0_ns=t0, on_tick=hook)
    return log, meas


def _start(plant: SimPlant) -> Start:
    s = plant.state()
    bp = np.asarray(s.base_pose)
    return Start(np.array(s.ee_left), np.array(s.ee_right), np.array([bp[0], bp[1], 0.0]))


def _physics_monitor(
    ctrl: WholeBodyController, *, collision: bool = False, joint_tol: tuple[float, float] = (SUM_TOL, FROZEN_TOL)
) -> InvariantMonitor:
    return InvariantMonitor(
        ctrl,
        sum_tol=joint_tol[0],
        frozen_tol=joint_tol[1],
        com_tol=COM_TOL,
        collision_tol=PROXY_TOL,
        check_collision=collision,
    )


def _assert_base_realisable(ctrl: WholeBodyController, log: RolloutLog, meas: Measured) -> None:
    """Every commanded base velocity is within the acceleration limit of the previous one, and the sim's
    acceleration-limited reference reaches it by the end of the tick (the base can follow every command)."""
    bv = log.base_velocity
    d = np.diff(np.vstack([np.zeros(3), bv]), axis=0)
    a, alpha = ctrl.cfg.base_max_linear_acc * ctrl.dt, ctrl.cfg.base_max_angular_acc * ctrl.dt
    assert np.hypot(d[:, 0], d[:, 1]).max() <= a + 1e-9
    assert np.abs(d[:, 2]).max() <= alpha + 1e-9
    ref = meas.arrays()["base_reference"]  # reference at the start of tick i = where command i - 1 got to
    np.testing.assert_allclose(ref[1:], bv[:-1], atol=1e-9)


@pytest.mark.parametrize("name", ["lift_box", "circle_xz", "walk_and_turn", "pick_low", "table_sweep"])
def test_guarantees_hold_in_closed_loop_against_the_physics_sim(ik: IkModel, sim: SimPlant, name: str) -> None:
    sim.reset()
    traj = BY_NAME[name]
    ctrl = WholeBodyController(WbcConfig(), ik)
    mon = _physics_monitor(ctrl)
    steps = int(traj.duration_s * 100)
    log, meas = _run(ctrl, sim, targets_for(traj, _start(sim), t0_ns=sim.t_ns), steps, mon)
    r = mon.report
    m = meas.arrays()

    # Command side, exact: the controller never asked for anything outside its limits.
    assert r.total == 0, (name, r.violations, r.examples)
    assert log.track_fraction == 1.0, set(log.reason)
    assert ctrl.counters["infeasible"] == 0 and ctrl.counters["violations"] == 0
    assert r.max_speed_ratio <= 1.0 + 1e-9  # |dq| <= 0.9 x limits
    assert r.max_base_speed <= 0.9 + 1e-9 and r.max_base_velocity[2] <= 0.9 + 1e-9
    assert np.all(log.dq_cmd[:, FROZEN] == 0.0)
    assert np.all(log.q_cmd[:, FROZEN] == log.q_cmd[0, FROZEN])
    assert r.cmd_torso_sum_drift <= 1e-9  # commanded torso_1 + torso_2 + torso_3 constant
    assert np.abs(log.dq_cmd[:, UPRIGHT].sum(axis=1)).max() <= 1e-9
    _assert_base_realisable(ctrl, log, meas)
    # The sim accepted every command as it was: nothing clamped (joint velocity, base, positions, widths).
    assert set(sim.counters) == {"commands_applied"}, sim.counters

    # Measured on the plant, within the stated physics tolerances.
    assert r.frozen_motion <= FROZEN_TOL
    assert np.abs(m["q"][:, FROZEN] - m["q"][0, FROZEN]).max() <= FROZEN_TOL
    assert r.torso_sum_drift <= SUM_TOL
    assert r.com_excess <= COM_TOL
    dq_lim = ctrl.check.limits.dq_max[:N_BODY]
    moving = dq_lim > 0
    assert (np.abs(m["dq"][:, :N_BODY][:, moving]) / dq_lim[moving]).max() <= JOINT_MEAS_RATIO
    vb = m["base_velocity"]
    assert np.hypot(vb[:, 0], vb[:, 1]).max() <= 0.9 + BASE_MEAS_TOL
    assert np.abs(vb[:, 2]).max() <= 0.9 + BASE_MEAS_TOL

    # Tracking: the TCPs follow the interpolated targets.
    err = log.pos_err_mm[~np.isnan(log.pos_err_mm)]
    assert len(err) > 0.9 * steps
    assert np.percentile(err, 95) <= TRACK_P95_MM, (name, np.percentile(err, 95))
    assert err.max() <= TRACK_MAX_MM, (name, err.max())


def test_the_sim_command_limits_cover_the_controllers() -> None:
    """The robot interface clamps velocity feed-forward to the robot's per-joint limits, which the WBC's
    commands (0.9 x the same limits, from the same module) never reach, so ``clamped_dq`` stays silent in
    normal operation; base limits and accelerations come from the one robot model too."""
    wbc, sim_cfg = WbcConfig(), SimConfig()
    vmax = dict(zip(COMMAND_JOINTS, velocity_limits(), strict=True))
    assert all(vmax[j] > v * wbc.velocity_scale for j, v in wbc.joint_velocity_limits.items())
    assert sim_cfg.base.max_lin_vel >= wbc.base_max_linear * wbc.velocity_scale
    assert sim_cfg.base.max_ang_vel >= wbc.base_max_angular * wbc.velocity_scale
    assert (wbc.base_max_linear_acc, wbc.base_max_angular_acc) == (sim_cfg.base.max_lin_acc, sim_cfg.base.max_ang_acc)


def test_fast_wrist_motion_is_not_clamped_by_the_sim(ik: IkModel, sim: SimPlant) -> None:
    """A large wrist-roll target jump drives the last-but-one wrist joints at their 0.9 x 360 deg/s limit,
    above the sim's former 3 rad/s clamp: the sim passes the feed-forward on unclamped."""
    sim.reset()
    ctrl = WholeBodyController(WbcConfig(), ik)
    start = _start(sim)
    left = rotate_local(start.ee_left, np.array([0.0, 0.0, 1.0]), 1.2)
    right = rotate_local(start.ee_right, np.array([0.0, 0.0, 1.0]), -1.2)
    stream = constant_stream(left, right, 0.5, t0_ns=sim.t_ns, duration_ns=10 * MS)
    log, _ = _run(ctrl, sim, stream, 50)
    assert np.abs(log.dq_cmd[:, :N_BODY]).max() > 3.0  # faster than the old clamp
    assert ctrl.counters["violations"] == 0
    assert "clamped_dq" not in sim.counters, sim.counters


def _min_proxy_distance(ctrl: WholeBodyController, data: mujoco.MjData) -> float:
    best = math.inf
    fromto = np.zeros(6)
    assert ctrl.collision is not None
    for a, b in ctrl.collision.geom_id_pairs:
        best = min(best, mujoco.mj_geomDistance(ctrl.model, data, a, b, 0.2, fromto))
    return best


def test_arms_crossing_keeps_proxies_at_d_safe_against_the_sim(ik: IkModel, sim: SimPlant) -> None:
    sim.reset()
    ctrl = WholeBodyController(WbcConfig(), ik)
    start = _start(sim)
    mid = 0.5 * (start.ee_left[:3] + start.ee_right[:3])
    stream = []
    for k in range(25):
        a = min(1.0, (k + 1) / 20)
        # Each hand is asked to go 0.15 m past the midline: the arms would have to pass through each other.
        left, right = start.ee_left.copy(), start.ee_right.copy()
        left[:3] = (1 - a) * start.ee_left[:3] + a * (mid + np.array([0.0, -0.15, 0.0]))
        right[:3] = (1 - a) * start.ee_right[:3] + a * (mid + np.array([0.0, 0.15, 0.0]))
        stream.append(target(k + 1, sim.t_ns + k * TARGET_PERIOD_NS, left, right))
    mon = _physics_monitor(ctrl, collision=True)
    cmd_data = mujoco.MjData(ik.model)
    pairs: list[tuple[float, float]] = []  # (measured, commanded) smallest proxy distance per tick

    def hook(i: int, c: WholeBodyController, p: Plant, cmd: RobotCommand) -> None:
        mon(i, c, p, cmd)
        cmd_data.qpos[:] = ik.q_from(c.configuration.data.qpos[ik.base_qadr], np.asarray(cmd.q)[:N_BODY])
        mujoco.mj_kinematics(ik.model, cmd_data)
        pairs.append((mon.min_proxy_distance(), _min_proxy_distance(c, cmd_data)))

    log = rollout(ctrl, sim, stream, 250, t0_ns=sim.t_ns, on_tick=hook)
    r = mon.report
    assert r.total == 0, r.examples
    d_safe = ctrl.cfg.collision.d_safe
    meas, cmd = np.array(pairs).T
    # Command side: from a measured state outside d_safe the command never goes inside it; from one inside
    # (the arms overshot), the command separates the pair again (never deeper).
    outside = meas >= d_safe
    assert np.all(cmd[outside] >= d_safe - 1e-6)
    assert np.all(cmd[~outside] >= meas[~outside] - 1e-9)
    # Measured on the plant: at d_safe within the stated physics tolerance, in contact with the bound (the arms
    # really were pressed together), and back at d_safe once the overshoot is recovered.
    assert d_safe - PROXY_TOL <= r.min_proxy_distance < d_safe + 0.0025
    assert (~outside).any() and meas[-20:].min() >= d_safe - 5e-4
    deep = np.concatenate([[False], meas < d_safe - 1e-3, [False]]).astype(int)
    runs = np.flatnonzero(np.diff(deep) == -1) - np.flatnonzero(np.diff(deep) == 1)
    assert runs.max() <= 30  # every overshoot deeper than 1 mm is pushed back out within 0.3 s
    assert log.track_fraction == 1.0 and ctrl.counters["infeasible"] == 0
    assert np.nanmax(log.pos_err_mm) > 5.0  # the arms blocked each other: the targets could not be tracked
    assert set(sim.counters) == {"commands_applied"}, sim.counters


def test_base_velocity_is_bounded_in_the_base_frame_against_the_sim(ik: IkModel, sim: SimPlant) -> None:
    """Base turned 0.8 rad, both hands dragged 2 m along world x within 1 s (faster than the base may go):
    the commanded speed saturates at 0.9 m/s in the base frame, accelerating at the base's limit; the sim
    follows every command, and its measured base velocity stays within the bound."""
    sim.reset()
    sim.set_base_pose(0.0, 0.0, 0.8)
    ctrl = WholeBodyController(WbcConfig(target_step={"mode": "off"}), ik)  # faster than the step bound
    start = _start(sim)
    stream = []
    for k in range(20):
        a = min(1.0, (k + 1) / 10)
        stream += constant_stream(
            shifted(start.ee_left, dx=2.0 * a),
            shifted(start.ee_right, dx=2.0 * a),
            0.1,
            first_seq=k + 1,
            t0_ns=sim.t_ns + k * TARGET_PERIOD_NS,
        )
    mon = _physics_monitor(ctrl, joint_tol=(FULL_ACCEL_TOL, FULL_ACCEL_TOL))
    log, meas = _run(ctrl, sim, stream, 200, mon)
    assert mon.report.total == 0, mon.report.examples
    speed = np.hypot(log.base_velocity[:, 0], log.base_velocity[:, 1])
    assert 0.85 < speed.max() <= 0.9 + 1e-9  # saturated, not exceeded
    _assert_base_realisable(ctrl, log, meas)
    vb = meas.arrays()["base_velocity"]
    assert np.hypot(vb[:, 0], vb[:, 1]).max() <= 0.9 + BASE_MEAS_TOL
    # The robot drove along world x while turned: the base-frame command had both components.
    assert np.abs(log.base_velocity[:, 1]).max() > 0.3
    assert set(sim.counters) == {"commands_applied"}, sim.counters


def test_watchdog_holds_and_resumes_without_a_jump_against_the_sim(ik: IkModel, sim: SimPlant) -> None:
    """Targets walk the hands forward, then stop arriving: the WBC's watchdog holds the joints and brakes the
    base at its acceleration limit (the sim follows: its own watchdog never fires); fresh targets at the
    hands' pose resume tracking without a jump."""
    sim.reset()
    ctrl = WholeBodyController(WbcConfig(), ik)
    start = _start(sim)
    t0 = sim.t_ns
    # 1.5 s of targets walking forward at ~0.4 m/s; then silence.
    stream = [
        target(
            k + 1, t0 + k * TARGET_PERIOD_NS, shifted(start.ee_left, dx=0.04 * k), shifted(start.ee_right, dx=0.04 * k)
        )
        for k in range(15)
    ]
    n = 300
    log, meas = _run(ctrl, sim, stream, n)
    last_rx = t0 + 1400 * MS
    hold = np.array([t - last_rx > ctrl.cfg.target_timeout_s * 1e9 for t in log.t_ns])
    i0 = int(np.argmax(hold))
    assert hold[i0:].all() and {log.reason[i] for i in range(i0, n)} == {"watchdog"}
    assert all(m == "track" for m in log.mode[:i0]) and ctrl.counters["watchdog"] == 1
    # Joints held at the last command with zero velocity; the base brakes at its acceleration limit.
    np.testing.assert_array_equal(log.q_cmd[i0:, :N_BODY], np.tile(log.q_cmd[i0 - 1, :N_BODY], (n - i0, 1)))
    assert np.all(log.dq_cmd[i0:] == 0.0)
    v_before = float(np.hypot(*log.base_velocity[i0 - 1, :2]))
    assert v_before > 0.15  # it was moving when the watchdog fired (measured 0.195 m/s)
    speed = np.hypot(log.base_velocity[i0 - 1 :, 0], log.base_velocity[i0 - 1 :, 1])
    np.testing.assert_allclose(-np.diff(speed)[: int(v_before / 0.01) - 1], ctrl.cfg.base_max_linear_acc * ctrl.dt)
    assert speed[-1] == 0.0
    _assert_base_realisable(ctrl, log, meas)
    m = meas.arrays()
    assert np.hypot(m["base_velocity"][-1, 0], m["base_velocity"][-1, 1]) < 0.01  # the plant stopped
    assert np.abs(m["dq"][-1, :N_BODY]).max() < 0.05  # ... and holds still
    assert "watchdog_holds" not in sim.counters  # the sim always had a (hold) command

    # Resume: targets where the hands are now, approached over a 1 s segment.
    here = sim.state()
    t_resume = sim.t_ns
    again = constant_stream(
        np.asarray(here.ee_left), np.asarray(here.ee_right), 1.0, first_seq=100, t0_ns=t_resume, duration_ns=100 * MS
    )
    log2, meas2 = _run(ctrl, sim, again, 100)
    assert set(log2.mode) == {"track"} and ctrl.counters["holds"] == 1
    moved = [
        max(np.linalg.norm(a[0][:3] - here.ee_left[:3]), np.linalg.norm(a[1][:3] - here.ee_right[:3])) for a in meas2.ee
    ]
    assert max(moved[:20]) < 2e-3  # the first 0.2 s: the hands stay put (no lurch)
    assert max(moved) < 5e-3
    _assert_base_realisable(ctrl, log2, meas2)
    assert math.isfinite(float(np.nanmax(log2.pos_err_mm))) and np.nanmax(log2.pos_err_mm) < TRACK_MAX_MM


def test_bench_closes_the_loop_on_the_sim(ik: IkModel, sim: SimPlant) -> None:
    """``python -m tools.bench_wbc_on_sim``: the WBC bench's timed loop around the physics plant."""
    from services.wbc.bench import run_trajectory
    from tools.bench_wbc_on_sim import SimPlants

    res = run_trajectory(WbcConfig(), ik, BY_NAME["shake"], plants=SimPlants(None, plant=sim))
    assert res.violations == {} and res.counters["violations"] == 0 and res.plant_counters == {}
    assert len(res.tick_ms) == 320 and max(res.pos_err_mm) < TRACK_MAX_MM


@pytest.mark.parametrize("step_mode", ["clamp", "off"])
def test_a_target_3_m_above_the_hand_keeps_every_joint_within_its_limits(
    ik: IkModel, sim: SimPlant, step_mode: str
) -> None:
    """A valid but hostile target: the left hand 3 m up, held for 4 s. Before: 34 % of the measured states past a
    model joint limit, by up to 14 mrad (limit gain 0.95, no margin). Now the joints approach a limit at gain 0.3
    and stay 1 mrad inside it, so the physical servos never cross it (with and without the target step limit)."""
    sim.reset()
    ctrl = WholeBodyController(WbcConfig(target_step={"mode": step_mode}), ik)
    s = sim.state()
    left = np.array(s.ee_left)
    left[2] += 3.0
    stream = constant_stream(left, np.array(s.ee_right), 4.0, t0_ns=sim.t_ns)
    lo, hi = sim.limits.q_lo, sim.limits.q_hi
    margins: list[float] = []

    def hook(i: int, c: WholeBodyController, p: Plant, cmd: RobotCommand) -> None:
        q = sim.q()
        margins.append(float(np.min(np.minimum(q - lo, hi - q))))

    rollout(ctrl, sim, stream, 400, t0_ns=sim.t_ns, on_tick=hook)
    assert min(margins) >= 0.0, f"a joint went {-min(margins) * 1e3:.3f} mrad past its limit"
    assert ctrl.counters["violations"] == 0
    if step_mode == "clamp":
        assert ctrl.counters["target_step_clamped"] >= 39
