"""The whole-body controller core (no zenoh): ``set_target(WbcTarget)`` and ``step(RobotState, t_ns)``.

One tick (paper "Constraint-Aware Whole-body Controller"):

1. seed the IK from the measured state, clamped into the joint limits;
2. interpolate the hand-eye target (``services.wbc.interpolation``);
3. one mink ``solve_ik``: costs = bimanual SE(3) FrameTasks (w_p, w_o) + nominal posture (w_nom) + current
   posture / damping (w_curr, w_base_pos, w_base_ori) + CoM-over-base (w_com); inequalities = configuration
   bounds, joint velocity limits x 0.9, base velocity x 0.9 in the base frame intersected with the base's
   acceleration limit around the previous command, CoM-over-base bound, self-collision (d_safe, d_inf);
   equalities = torso_0/4/5 frozen, torso_1+2+3 velocity sum zero (or each zero);
4. the collision guard checks the exact proxy distances at ``q + v dt`` and scales the body's step down if the
   linearised collision rows were overrun (``services.wbc.limits.CollisionGuard``; the base step is kept: it
   moves every proxy rigidly and must respect the base's acceleration limit);
5. the neck points the head at the look-at point outside the IK (``services.wbc.neck``);
6. the command ``q + v dt`` / ``v`` passes the output check (``services.wbc.output_check``) or is replaced by a
   hold.

Holds keep the last command (joint velocities zero): no target yet, a ``hold`` target, the target watchdog
(base ramps to zero at ``hold_base_decel_*``), a stale state, an infeasible QP or a failed output check (base
ramps to zero at the base's acceleration limit: as fast as it can stop). Every commanded base velocity is
within the base's acceleration limit of the previous one, so the base can follow it. Leaving a hold re-seeds
the interpolation from the commanded pose, so tracking resumes without a jump.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Literal

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

from common.errors import HommiError, ModelError, options
from common.logging import RepeatedWarnings
from common.robot_model import (
    BODY_JOINTS,
    COMMAND_JOINTS,
    GRIPPER_WIDTH_MAX,
    HEAD,
    HEAD_CAMERA_PITCH_DEG,
    HEAD_CAMERA_POS,
    HEAD_SITE,
    TCP_LEFT_SITE,
    TCP_RIGHT_SITE,
    ArmReach,
    arm_reach,
)
from common.schemas import RobotCommand, RobotState, WbcTarget
from common.stats import Window
from services.wbc.config import WbcConfig
from services.wbc.ik_model import IkModel, build_ik_model
from services.wbc.interpolation import HandEye, TargetInterpolator
from services.wbc.limits import (
    BaseVelocityLimit,
    CollisionGuard,
    JointBoxLimit,
    SelfCollisionLimit,
    TorsoOverBaseLimit,
)
from services.wbc.neck import NeckController, NeckLimits
from services.wbc.output_check import OutputCheck, OutputLimits
from services.wbc.qp import QpAssembler, limit_rows
from services.wbc.target_step import exceeds, limit_pose_step
from services.wbc.tasks import (
    CurrentPostureTask,
    JointSumTask,
    NominalPostureTask,
    TorsoOffset,
    TorsoOverBaseTask,
)

log = logging.getLogger("hommi.wbc")
F64 = NDArray[np.float64]
HoldReason = Literal["no_target", "target_hold", "watchdog", "stale_state", "infeasible", "violation"]
UPRIGHT_JOINTS = ("torso_1", "torso_2", "torso_3")
COUNTERS = (
    "ticks",
    "track_ticks",
    "hold_ticks",
    "holds",
    "infeasible",
    "violations",
    "watchdog",
    "stale_state",
    "targets",
    "stale_targets",
    "seed_clamped",
    "lookat_degenerate",
    "step_overruns",
    "collision_scaled",
    "collision_stop",
    "collision_recovery_dropped",
    "target_step_clamped",
    "target_step_rejected",
    "targets_out_of_reach",
    "head_task_ticks",
    "head_pose_ignored",
)
#: Step scales the collision guard tries before it stops the body for a tick.
GUARD_SCALES = (0.5, 0.25, 0.125)
#: Damping (m, rad) of the least-squares arm motion that absorbs the base's braking displacement.
BRAKE_DLS_DAMPING = 0.01
#: Below this remaining base travel (m, rad) the braking shift of the nominal posture is skipped (negligible).
BRAKE_MIN_SHIFT = 1e-6


class StateError(HommiError):
    """A RobotState the controller cannot use (missing joints, non-finite values)."""


@dataclass(frozen=True)
class StepInfo:
    """What one ``step`` did (for tests, the bench and health)."""

    mode: Literal["track", "hold"]
    reason: str
    solve_ms: float
    step_ms: float
    pos_err_mm: float  # TCP position error vs the previous tick's interpolated target (nan if none)
    rot_err_deg: float
    violations: tuple[str, ...] = ()
    goal: HandEye | None = None  # the interpolated target of this tick (tracking only)
    v: F64 | None = None  # the QP's tangent velocity (nv,), tracking only


@dataclass(frozen=True)
class _Tracked:
    """Outcome of the tracking path of one tick."""

    command: RobotCommand | None = None
    reason: HoldReason | None = None
    solve_ms: float = 0.0
    goal: HandEye | None = None
    v: F64 | None = None
    violations: tuple[str, ...] = ()


@dataclass
class _LastCommand:
    body_q: F64  # (20,) BODY_JOINTS
    neck_q: F64  # (2,)
    base_velocity: F64  # (3,) base frame
    widths: F64  # (2,)


@dataclass
class _StateIndex:
    body: NDArray[np.int64]
    neck: NDArray[np.int64] | None


@dataclass(frozen=True)
class ControllerStats:
    """Windows over the last ticks (``WbcConfig.stats_window``)."""

    solve_ms: Window
    step_ms: Window
    pos_err_mm: Window
    rot_err_deg: Window

    @staticmethod
    def create(size: int) -> ControllerStats:
        return ControllerStats(Window(size), Window(size), Window(size), Window(size))


def _pose7(xpos: F64, xmat: F64) -> F64:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, xmat)
    return np.concatenate([xpos, quat])


def _dist(a: F64, b: F64) -> float:
    d = a - b
    return math.sqrt(float(d @ d))


def _angle(qa: F64, qb: F64) -> float:
    """Rotation angle between two unit quaternions (rad)."""
    return 2.0 * math.acos(min(1.0, abs(float(qa @ qb))))


def _yaw(quat_wxyz: F64) -> float:
    w, x, y, z = float(quat_wxyz[0]), float(quat_wxyz[1]), float(quat_wxyz[2]), float(quat_wxyz[3])
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class WholeBodyController:
    """The paper's constraint-aware differential IK plus look-at neck, one ``step`` per tick."""

    def __init__(self, cfg: WbcConfig, ik: IkModel | None = None) -> None:
        self.cfg = cfg
        self.ik = ik if ik is not None else build_ik_model(cfg.mjcf, keep_neck=cfg.head_task.enabled)
        self.has_neck = self.ik.neck_dofadr is not None
        if self.has_neck != cfg.head_task.enabled:
            raise ModelError(
                f"head_task.enabled={cfg.head_task.enabled} needs an IK model "
                f"{'with' if cfg.head_task.enabled else 'without'} the neck joints (build_ik_model(keep_neck=...))"
            )
        self.dt = cfg.dt
        model = self.ik.model
        self.model = model
        self.configuration = mink.Configuration(model)
        self._scratch = mujoco.MjData(model)
        self._site_left = int(model.site(TCP_LEFT_SITE).id)
        self._site_right = int(model.site(TCP_RIGHT_SITE).id)
        self._site_head = int(model.site(HEAD_SITE).id)
        #: The sphere around the base each TCP can never leave (from the model's kinematic chain).
        self.reach: dict[str, ArmReach] = {
            "left": arm_reach(model, self.ik.names.base_body, TCP_LEFT_SITE),
            "right": arm_reach(model, self.ik.names.base_body, TCP_RIGHT_SITE),
        }
        self.tasks = self._build_costs()
        self.constraints = self._build_equalities()
        self.limits = self._build_inequalities()
        self._build_neck_and_gate()
        self._build_head_task()
        self._qp = self._assembler(self.tasks, self.limits, self.constraints)
        self._qp_head = (
            self._assembler([*self.tasks, self.head_task], self.limits_head, self.constraints_head)
            if self.head_task is not None
            else None
        )
        self._jac = np.zeros((2, 6, self.ik.nv))  # one site Jacobian per hand (braking-aware nominal posture)
        self._brake_shift = np.zeros(self.ik.nv)  # only the base entries are ever set
        self._arm_chains: list[tuple[int, NDArray[np.int64], NDArray[np.int64]]] = []
        for site, side in ((self._site_left, "left"), (self._site_right, "right")):
            arm = np.array([k for k, j in enumerate(BODY_JOINTS) if j.startswith(f"{side}_arm_")])
            self._arm_chains.append((site, self.ik.body_dofadr[arm], self.ik.body_qadr[arm]))
        self._brake_damping = (BRAKE_DLS_DAMPING**2) * np.eye(6)
        self._base_dofs = tuple(int(i) for i in self.ik.base_dofadr)  # (x, y, yaw) as Python ints
        self._base_yaw_qadr = int(self.ik.base_qadr[2])
        self._brake_acc = (float(self.base_acc[0]), float(self.base_acc[1]))
        self._q_lower = np.full(self.ik.nq, -np.inf)
        self._q_upper = np.full(self.ik.nq, np.inf)
        self._q_lower[self.ik.body_qadr] = self.ik.body_lower
        self._q_upper[self.ik.body_qadr] = self.ik.body_upper
        tol = cfg.qp_primal_tolerance
        self._solver_kwargs: dict[str, Any] = (
            {"primal_tol": tol} if cfg.solver == "daqp" else {"eps_abs": tol, "compute_preconditioner": False}
        )
        self._seq = 0  # RobotCommand.seq: monotonic for the controller's life (a reset does not restart it)
        self.reset()

    # ------------------------------------------------------------------------------------------ setup
    def _build_costs(self) -> list[mink.Task]:
        """C_ee (two FrameTasks), C_nominal, C_current and C_com."""
        cfg, w, model, nv = self.cfg, self.cfg.weights, self.model, self.ik.nv
        body_dofs = self.ik.body_dofadr
        is_torso = np.array([j.startswith("torso_") for j in BODY_JOINTS])
        self.ee_left = mink.FrameTask(TCP_LEFT_SITE, "site", w.w_p, w.w_o, gain=cfg.ee_gain)
        self.ee_right = mink.FrameTask(TCP_RIGHT_SITE, "site", w.w_p, w.w_o, gain=cfg.ee_gain)
        nom_cost = np.zeros(nv)
        nom_cost[body_dofs] = np.where(is_torso, w.w_nom_torso, w.w_nom_arm)
        self.nominal = NominalPostureTask(model, cost=nom_cost, gain=cfg.posture_gain)
        cur_cost = np.zeros(nv)
        cur_cost[body_dofs] = w.w_curr
        cur_cost[self.ik.base_dofadr[:2]] = w.w_base_pos
        cur_cost[self.ik.base_dofadr[2]] = w.w_base_ori
        if self.ik.neck_dofadr is not None:
            cur_cost[self.ik.neck_dofadr] = w.w_curr  # damps the neck in head-task mode (frozen otherwise)
        self.current = CurrentPostureTask(model, cost=cur_cost)
        self.torso_offset = TorsoOffset(self.ik)
        self.com = TorsoOverBaseTask(self.torso_offset, w.w_com, np.zeros(2), gain=cfg.com_gain)
        return [self.ee_left, self.ee_right, self.nominal, self.current, self.com]

    def _build_equalities(self) -> list[mink.Task]:
        """Frozen torso joints (DofFreezingTask) and the upright zero-sum row, both exact."""
        cfg = self.cfg
        frozen = list(cfg.frozen_torso_joints)
        if cfg.upright == "fixed":
            frozen += [j for j in UPRIGHT_JOINTS if j not in frozen]
        self.frozen_joints = tuple(frozen)
        frozen_dofs = [self.ik.dof_of(j) for j in frozen]
        self._frozen_dofs = np.array(frozen_dofs, dtype=np.int64)
        self._frozen_body = np.array([BODY_JOINTS.index(j) for j in frozen], dtype=np.int64)
        constraints: list[mink.Task] = [mink.DofFreezingTask(self.model, frozen_dofs)]
        self.upright_dofs: tuple[int, ...] = ()
        self._upright_dof_index = np.zeros(0, dtype=np.int64)
        self._upright_body = np.zeros(0, dtype=np.int64)
        if cfg.upright == "sum":
            overlap = [j for j in UPRIGHT_JOINTS if j in frozen]
            if overlap:
                raise ModelError(f"upright 'sum' joints {overlap} are also frozen; use upright='fixed' instead")
            self.upright_dofs = tuple(self.ik.dof_of(j) for j in UPRIGHT_JOINTS)
            self._upright_dof_index = np.array(self.upright_dofs, dtype=np.int64)
            self._upright_body = np.array([BODY_JOINTS.index(j) for j in UPRIGHT_JOINTS], dtype=np.int64)
            constraints.append(JointSumTask(self.ik.nv, list(self.upright_dofs)))
        return constraints

    def _build_inequalities(self) -> list[mink.Limit]:
        """Configuration bounds, joint and base velocity limits, the CoM bound and self-collision."""
        cfg, model, nv = self.cfg, self.model, self.ik.nv
        body_dofs = self.ik.body_dofadr
        frozen = self.frozen_joints
        vmax = np.array([cfg.joint_velocity_limits[j] for j in BODY_JOINTS]) * cfg.velocity_scale
        vmax[[BODY_JOINTS.index(j) for j in frozen]] = 0.0
        self.body_vmax = vmax  # (20,) what the command may carry
        self.base_vmax = np.array([cfg.base_max_linear, cfg.base_max_linear, cfg.base_max_angular]) * cfg.velocity_scale
        qp_vmax = {j: cfg.joint_velocity_limits[j] * cfg.velocity_scale for j in BODY_JOINTS if j not in frozen}
        lower = np.full(nv, -np.inf)
        upper = np.full(nv, np.inf)
        margin = cfg.joint_limit_margin
        lower[body_dofs] = self.ik.body_lower + margin
        upper[body_dofs] = self.ik.body_upper - margin
        qadr_of_dof = np.zeros(nv, dtype=np.int64)
        qadr_of_dof[body_dofs] = self.ik.body_qadr
        qadr_of_dof[self.ik.base_dofadr] = self.ik.base_qadr
        moves, speeds = self._elementary_moves(nv, qp_vmax)
        self.base_acc = np.array([cfg.base_max_linear_acc, cfg.base_max_angular_acc])
        self.base_limit = BaseVelocityLimit(
            nv,
            self.ik.base_dofadr,
            self.base_vmax[0],
            self.base_vmax[2],
            shape=cfg.base_linear_shape,
            a_max=cfg.base_max_linear_acc,
            alpha_max=cfg.base_max_angular_acc,
        )
        self.com_limit = TorsoOverBaseLimit(
            self.torso_offset,
            np.zeros(2),
            cfg.weights.b_xy,
            cfg.com_limit_gain,
            cfg.com_recovery_fraction,
            moves,
            speeds,
            lower,
            upper,
            qadr_of_dof,
            cfg.config_limit_gain,
        )
        free = np.array([k for k, j in enumerate(BODY_JOINTS) if j not in frozen], dtype=np.int64)
        limits: list[mink.Limit] = [
            JointBoxLimit(
                nv,
                body_dofs[free],
                self.ik.body_qadr[free],
                self.ik.body_lower[free] + margin,
                self.ik.body_upper[free] - margin,
                vmax[free],
                cfg.config_limit_gain,
            ),
            self.base_limit,
            self.com_limit,
        ]
        self.collision: SelfCollisionLimit | None = None
        self.guard: CollisionGuard | None = None
        if cfg.collision.enabled:
            self.collision = SelfCollisionLimit(
                model,
                self.ik.collision_pairs(),
                gain=cfg.collision.gain,
                recovery=cfg.collision.recovery,
                minimum_distance_from_collisions=cfg.collision.d_safe,
                collision_detection_distance=cfg.collision.d_inf,
            )
            if not self.collision.geom_id_pairs:
                raise ModelError(
                    "self-collision avoidance has 0 geom pairs (contype/conaffinity filtered them all out)"
                )
            limits.append(self.collision)
            self.guard = CollisionGuard(model, self.collision.geom_id_pairs, cfg.collision.d_safe)
        return limits

    def _build_neck_and_gate(self) -> None:
        """The look-at neck controller and the output check over every commanded value."""
        cfg = self.cfg
        nr = self.ik.neck.range
        neck_lo = np.maximum(nr[:, 0], [cfg.neck.head_0_range[0], cfg.neck.head_1_range[0]]) + cfg.joint_limit_margin
        neck_hi = np.minimum(nr[:, 1], [cfg.neck.head_0_range[1], cfg.neck.head_1_range[1]]) - cfg.joint_limit_margin
        if np.any(neck_lo >= neck_hi):
            raise ModelError(f"neck limits are empty after intersecting config and model: {neck_lo}..{neck_hi}")
        neck_vmax = np.array(cfg.neck.max_velocity) * cfg.velocity_scale
        self.neck = NeckController(
            NeckLimits(neck_lo, neck_hi, neck_vmax),
            self.dt,
            camera_pos=HEAD_CAMERA_POS if cfg.neck.aim_from_camera else (0.0, 0.0, 0.0),
            camera_pitch=math.radians(HEAD_CAMERA_PITCH_DEG) if cfg.neck.aim_from_camera else 0.0,
        )
        cmd_index = {j: i for i, j in enumerate(COMMAND_JOINTS)}
        self.check = OutputCheck(
            OutputLimits(
                q_lower=np.concatenate([self.ik.body_lower, neck_lo]),
                q_upper=np.concatenate([self.ik.body_upper, neck_hi]),
                dq_max=np.concatenate([self.body_vmax, neck_vmax]),
                base_max=self.base_vmax,
                base_speed_max=self.base_vmax[0] if cfg.base_linear_shape == "disc" else None,
                width_max=GRIPPER_WIDTH_MAX,
                zero_sum=tuple(cmd_index[j] for j in UPRIGHT_JOINTS) if cfg.upright == "sum" else (),
                base_step_max=self.base_acc * self.dt,
            ),
            cfg.output_tolerance,
        )

    def _build_head_task(self) -> None:
        """Head-task mode (``head_task``): a FrameTask on the head and the neck's box limit, used on ticks whose
        goal has a head pose; on every other tick the neck DoFs are frozen in the QP (look-at controller)."""
        self.head_task: mink.FrameTask | None = None
        self.constraints_head = self.constraints
        self.limits_head = self.limits
        ik = self.ik
        if ik.neck_dofadr is None or ik.neck_qadr is None:
            return
        hc = self.cfg.head_task
        self.head_task = mink.FrameTask(HEAD_SITE, "site", hc.position_cost, hc.orientation_cost, gain=self.cfg.ee_gain)
        lim = self.neck.limits
        box = JointBoxLimit(
            ik.nv, ik.neck_dofadr, ik.neck_qadr, lim.lower, lim.upper, lim.max_velocity, self.cfg.config_limit_gain
        )
        self.constraints_head = list(self.constraints)
        self.constraints = [*self.constraints, mink.DofFreezingTask(self.model, list(ik.neck_dofadr))]
        self.limits_head = [*self.limits, box]

    def _assembler(self, tasks: list[mink.Task], limits: list[mink.Limit], constraints: list[mink.Task]) -> QpAssembler:
        return QpAssembler(self.ik.nv, tasks, limits, constraints, self.cfg.damping, [limit_rows(x) for x in limits])

    def _elementary_moves(self, nv: int, qp_vmax: dict[str, float]) -> tuple[F64, F64]:
        """Feasible unit directions for the CoM bound's reachable step: single free DoFs, and pairwise
        differences within the zero-sum group (those respect both equality constraints)."""
        in_sum = set(UPRIGHT_JOINTS) if self.cfg.upright == "sum" else set()
        rows: list[F64] = []
        speeds: list[float] = []
        for j, v in qp_vmax.items():
            if j in in_sum:
                continue
            u = np.zeros(nv)
            u[self.ik.dof_of(j)] = 1.0
            rows.append(u)
            speeds.append(v)
        group = [j for j in UPRIGHT_JOINTS if j in in_sum]
        for a in range(len(group)):
            for b in range(a + 1, len(group)):
                u = np.zeros(nv)
                u[self.ik.dof_of(group[a])] = 1.0
                u[self.ik.dof_of(group[b])] = -1.0
                rows.append(u)
                speeds.append(min(qp_vmax[group[a]], qp_vmax[group[b]]))
        return np.array(rows), np.array(speeds)

    def reset(self) -> None:
        """Forget targets and the initial pose (the next ``step`` re-initialises from its state)."""
        self.interp = TargetInterpolator()
        self._initialized = False
        self._last: _LastCommand | None = None
        self._mode: Literal["track", "hold"] = "hold"
        self._reason: str = "no_target"
        self._last_target_seq = -1
        self._last_target_start_ns = -1
        self._last_target_rx_ns: int | None = None
        self._hold_target = False
        self._resume_ns = 0
        self._prev_goal: HandEye | None = None
        self._unchecked: WbcTarget | None = None
        self._head_active = False
        self._state_index: dict[tuple[str, ...], _StateIndex] = {}
        self.q_nominal: F64 | None = None
        self._frozen_q0 = np.zeros(len(self._frozen_body))
        self._upright_sum0 = 0.0
        self.com_target = np.zeros(2)
        self.counters: dict[str, int] = dict.fromkeys(COUNTERS, 0)
        self.warnings = RepeatedWarnings(log)
        self.stats = ControllerStats.create(self.cfg.stats_window)
        self.last_info: StepInfo | None = None

    # ------------------------------------------------------------------------------------------ inputs
    def set_target(self, target: WbcTarget, received_ns: int | None = None) -> bool:
        """Accept a hand-eye target (``received_ns`` feeds the watchdog; default its ``start_ns``).
        A target must be newer than the last accepted one in ``seq`` or in ``start_ns``: repeated and
        reordered older targets are counted (``stale_targets``) and ignored, while a restarted sender (``seq``
        starting over, times moving on) is accepted."""
        if target.seq <= self._last_target_seq and target.start_ns <= self._last_target_start_ns:
            self.counters["stale_targets"] += 1
            return False
        now = target.start_ns if received_ns is None else received_ns
        if not target.hold:
            if self._initialized:
                self._check_reach(target, now)
            else:
                self._unchecked = target  # checked against the measured robot at the first tick
        limited = self._step_limited(target, now)
        if limited is None:
            return False
        target = limited
        self._last_target_seq = target.seq
        self._last_target_start_ns = target.start_ns
        self._last_target_rx_ns = now
        self.counters["targets"] += 1
        self._hold_target = target.hold
        if not target.hold:
            self.interp.push(target, now)
        return True

    def _step_limited(self, target: WbcTarget, now_ns: int) -> WbcTarget | None:
        """The incremental target safety (``target_step``) against the current hand command: where the
        interpolated command is now (the start of the new segment), or the measured hands before the first
        target. None = rejected."""
        ts = self.cfg.target_step
        if ts.mode == "off" or not self._initialized or target.hold:
            return target
        max_m, max_rad = ts.max_translation_m, math.radians(ts.max_rotation_deg)
        if self.interp.active and self._mode == "track":
            now = self.interp.sample(now_ns)
            cur_l, cur_r = now.ee_left, now.ee_right
        else:
            cur_l, cur_r = self.tcp_poses()
        want = (np.asarray(target.ee_left), np.asarray(target.ee_right))
        if ts.mode == "reject":
            if exceeds(want[0], cur_l, max_m, max_rad) or exceeds(want[1], cur_r, max_m, max_rad):
                self.counters["target_step_rejected"] += 1
                return None
            return target
        left, cl = limit_pose_step(want[0], cur_l, max_m, max_rad)
        right, cr = limit_pose_step(want[1], cur_r, max_m, max_rad)
        if not (cl or cr):
            return target
        self.counters["target_step_clamped"] += 1
        return target.model_copy(update={"ee_left": left, "ee_right": right})

    def _check_first_target(self, target: WbcTarget, t_ns: int) -> None:
        """A target that arrived before the first state was taken unchecked: check its reach and bound its step
        now, against the measured robot (or drop it when rejected)."""
        self._unchecked = None
        self._check_reach(target, t_ns)
        if self.cfg.target_step.mode == "off" or self.interp.goal is None or not self.interp.active:
            return
        limited = self._step_limited(target, t_ns)
        self.interp.clear()
        if limited is not None:
            self.interp.push(limited, t_ns)

    def _check_reach(self, target: WbcTarget, now_ns: int) -> bool:
        """True if both hands of ``target`` can be reached at all by the end of its segment: each TCP target
        within its arm's reach sphere (``common.robot_model.arm_reach``) around where the base is now, grown by
        what the base can travel until the segment ends (its speed limits, plus one tick: the base pose is the
        last state's). Otherwise counted (``targets_out_of_reach``, once per target) and logged (rate-limited).
        The target itself is still taken: the step bound (``target_step``), the QP's velocity limits and the
        output check keep the robot inside its limits while it goes as far toward it as it can."""
        data = self.configuration.data
        bid = self.ik.base_body_id
        base_pos, base_rot = data.xpos[bid], data.xmat[bid].reshape(3, 3)
        horizon_s = max(0, target.start_ns + target.duration_ns - now_ns) / 1e9 + self.dt
        far: list[dict[str, object]] = []
        for side, pose in (("left", target.ee_left), ("right", target.ee_right)):
            reach = self.reach[side]
            lever = math.hypot(reach.centre[0], reach.centre[1])  # how far a base turn moves the centre
            allowance = horizon_s * (self.cfg.base_max_linear + self.cfg.base_max_angular * lever)
            limit = reach.radius + allowance
            dist = _dist(np.asarray(pose[:3], dtype=np.float64), reach.centre_in(base_pos, base_rot))
            if dist > limit:
                far.append({"hand": side, "distance_m": round(dist, 3), "reach_m": round(limit, 3)})
        if not far:
            return True
        self.counters["targets_out_of_reach"] += 1
        self.warnings.warn(
            "targets_out_of_reach",
            "target out of reach: tracking toward it within the step and velocity limits",
            seq=target.seq,
            hands=far,
        )
        return False

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def hold_reason(self) -> str:
        return self._reason if self._mode == "hold" else ""

    # ------------------------------------------------------------------------------------------ state
    def _index_for(self, names: tuple[str, ...]) -> _StateIndex:
        idx = self._state_index.get(names)
        if idx is None:
            pos = {n: i for i, n in enumerate(names)}
            model_names = [self.ik.names.joint(j) for j in BODY_JOINTS]
            missing = [j for j in model_names if j not in pos]
            if missing:
                raise StateError(f"RobotState lacks joints {missing}; it has {options(names)}")
            neck_names = [self.ik.names.joint(j) for j in HEAD]
            neck = np.array([pos[j] for j in neck_names]) if all(j in pos for j in neck_names) else None
            idx = _StateIndex(np.array([pos[j] for j in model_names]), neck)
            self._state_index[names] = idx
        return idx

    def read_state(self, state: RobotState) -> tuple[F64, F64, F64 | None]:
        """(base x, y, yaw), body joints (BODY_JOINTS order), neck angles or None."""
        idx = self._index_for(state.joint_names)
        q = np.asarray(state.q)
        bp = np.asarray(state.base_pose)
        base = np.array([bp[0], bp[1], _yaw(bp[3:7])])
        body = q[idx.body].astype(np.float64, copy=False)  # fancy indexing already copied
        neck = q[idx.neck].astype(np.float64, copy=False) if idx.neck is not None else None
        if not (np.isfinite(body).all() and np.isfinite(base).all()):
            raise StateError("RobotState holds non-finite joint positions or base pose")
        return base, body, neck

    def _initialize(self, body: F64, neck: F64 | None, widths: F64) -> None:
        cfg = self.cfg
        q_nom_body = body.copy()
        if cfg.nominal_posture:
            for j, v in cfg.nominal_posture.items():
                q_nom_body[BODY_JOINTS.index(j)] = v
            q_nom_body = np.clip(q_nom_body, self.ik.body_lower, self.ik.body_upper)
        self.q_nominal = q_nom_body
        self._nominal_q0 = self.ik.q_from(np.zeros(3), q_nom_body)
        self._nominal_q = self._nominal_q0.copy()
        self.nominal.set_target(self._nominal_q0)
        if cfg.com_offset is not None:
            self.com_target = np.array(cfg.com_offset, dtype=np.float64)
        else:
            self.com_target = self.torso_offset.value(self.configuration)
        self.com.set_target(self.com_target)
        self.com_limit.set_target(self.com_target)
        lim = self.neck.limits
        neck0 = np.clip(neck if neck is not None else np.zeros(2), lim.lower, lim.upper)
        self._last = _LastCommand(body.copy(), neck0, np.zeros(3), np.clip(widths, 0.0, GRIPPER_WIDTH_MAX))
        self._frozen_q0 = body[self._frozen_body].copy()
        self._upright_sum0 = float(body[self._upright_body].sum()) if self._upright_body.size else 0.0
        self._initialized = True

    # ------------------------------------------------------------------------------------------ tick
    def step(self, state: RobotState, t_ns: int) -> RobotCommand:
        """One control tick at robot time ``t_ns``: the command to publish (always checked)."""
        t_start = time.perf_counter()
        self.counters["ticks"] += 1
        base, seed, neck_meas = self._seed(state)
        if self._unchecked is not None:
            self._check_first_target(self._unchecked, t_ns)
        pos_err, rot_err = self._tracking_error()
        reason = self._hold_reason(state, t_ns)
        tracked = self._track(t_ns, base, seed, neck_meas) if reason is None else _Tracked(reason=reason)
        if tracked.command is not None:
            cmd = tracked.command
            self._prev_goal = tracked.goal
        else:
            assert tracked.reason is not None
            cmd = self._hold(t_ns, tracked.reason, seed)
            self._prev_goal = None
        step_ms = (time.perf_counter() - t_start) * 1e3
        if step_ms > self.dt * 1e3:
            self.counters["step_overruns"] += 1
        self.stats.step_ms.add(step_ms)
        if tracked.solve_ms:
            self.stats.solve_ms.add(tracked.solve_ms)
        self.last_info = StepInfo(
            mode=self._mode,
            reason=self._reason if self._mode == "hold" else "",
            solve_ms=tracked.solve_ms,
            step_ms=step_ms,
            pos_err_mm=pos_err,
            rot_err_deg=rot_err,
            violations=tracked.violations,
            goal=self._prev_goal,
            v=tracked.v,
        )
        return cmd

    def _seed(self, state: RobotState) -> tuple[F64, F64, F64 | None]:
        """Read the state, clamp the body joints into their limits, run FK; initialise on the first call."""
        base, body_meas, neck_meas = self.read_state(state)
        # np.minimum(np.maximum(...)) is np.clip's arithmetic (NaN propagates alike) without its Python wrapper.
        seed = np.minimum(np.maximum(body_meas, self.ik.body_lower), self.ik.body_upper)
        if (np.abs(seed - body_meas) > self.cfg.output_tolerance).any():
            self.counters["seed_clamped"] += 1
        self.configuration.update(self.ik.q_from(base, seed, self._neck_seed(neck_meas)))
        if not self._initialized:
            self._initialize(seed, neck_meas, np.asarray(state.gripper_widths))
        return base, seed, neck_meas

    def _neck_seed(self, neck_meas: F64 | None) -> F64 | None:
        """The neck angles the IK model (with the neck) is evaluated at: measured, clamped into the limits."""
        if not self.has_neck:
            return None
        lim = self.neck.limits
        if neck_meas is not None:
            return np.clip(neck_meas, lim.lower, lim.upper)
        return self._last.neck_q.copy() if self._last is not None else np.clip(np.zeros(2), lim.lower, lim.upper)

    def _head_mode(self, goal: HandEye) -> bool:
        if goal.head_pose is None:
            return False
        if self.head_task is None:
            self.counters["head_pose_ignored"] += 1
            return False
        return True

    def _track(self, t_ns: int, base: F64, seed: F64, neck_meas: F64 | None) -> _Tracked:
        """Interpolate, solve, guard, add the neck, check. ``command`` is None when the tick must hold."""
        if self._mode != "track":
            self.interp.reseed(self._commanded_hand_eye(base), t_ns)
            self._resume_ns = t_ns
        self._ramp_gains(t_ns)
        goal = self.interp.sample(t_ns)
        t_qp = time.perf_counter()
        v = self._solve(goal)
        solve_ms = (time.perf_counter() - t_qp) * 1e3
        if v is None:
            self.counters["infeasible"] += 1
            return _Tracked(reason="infeasible", solve_ms=solve_ms, goal=goal)
        v = self._guard_step(v)
        parts = self._track_command(base, seed, neck_meas, goal, v)
        assert self._last is not None
        violations = self.check.violations(*parts, self._last.base_velocity)
        if violations:
            self.counters["violations"] += 1
            return _Tracked(reason="violation", solve_ms=solve_ms, goal=goal, v=v, violations=violations)
        return _Tracked(self._emit(t_ns, "track", *parts), None, solve_ms, goal, v)

    def _ramp_gains(self, t_ns: int) -> None:
        """After a hold the nominal-posture and CoM-over-base gains ramp from 0 to ``posture_gain`` /
        ``com_gain`` over ``resume_ramp_s``: posture and torso offset that drifted while holding return
        gradually instead of in one tick, which, with a base that can only accelerate so fast, would drag the
        hands off their (re-seeded) targets. With gain 0 a task still damps its joints (``J dq`` stays)."""
        ramp_ns = self.cfg.resume_ramp_s * 1e9
        f = 1.0 if ramp_ns <= 0 else min(1.0, max(0.0, (t_ns - self._resume_ns) / ramp_ns))
        self.nominal.gain = self.cfg.posture_gain * f
        self.com.gain = self.cfg.com_gain * f

    def _hold_reason(self, state: RobotState, t_ns: int) -> HoldReason | None:
        if t_ns - state.capture_ns > self.cfg.state_timeout_s * 1e9:
            return "stale_state"
        if self._last_target_rx_ns is None or (not self.interp.active and not self._hold_target):
            return "no_target"
        if t_ns - self._last_target_rx_ns > self.cfg.target_timeout_s * 1e9:
            return "watchdog"
        if self._hold_target:
            return "target_hold"
        return None

    def _solve(self, goal: HandEye) -> F64 | None:
        self.ee_left.set_target(mink.SE3(wxyz_xyz=np.concatenate([goal.ee_left[3:7], goal.ee_left[:3]])))
        self.ee_right.set_target(mink.SE3(wxyz_xyz=np.concatenate([goal.ee_right[3:7], goal.ee_right[:3]])))
        self._head_active = self._head_mode(goal)
        if self._head_active:
            assert self.head_task is not None and goal.head_pose is not None
            hp = goal.head_pose
            self.head_task.set_target(mink.SE3(wxyz_xyz=np.concatenate([hp[3:7], hp[:3]])))
            self.counters["head_task_ticks"] += 1
        assert self._last is not None
        self.base_limit.set_previous(self._last.base_velocity)
        self._brake_nominal(self._last.base_velocity)
        v = self._solve_qp()
        if v is None and self.collision is not None and self.collision.recovering:
            # A pair inside d_safe cannot separate as fast as demanded this tick: settle for no further approach.
            self.counters["collision_recovery_dropped"] += 1
            self.collision.allow_recovery = False
            try:
                v = self._solve_qp()
            finally:
                self.collision.allow_recovery = True
        if v is None:
            return None
        return self._exact_equalities(v)

    def _solve_qp(self) -> F64 | None:
        head = self._head_active and self.head_task is not None
        if self.cfg.qp_assembly == "direct":
            asm = self._qp_head if head and self._qp_head is not None else self._qp
            v = asm.solve(asm.assemble(self.configuration, self.dt), self.dt, self.cfg.solver, **self._solver_kwargs)
            return v if v is not None and np.isfinite(v).all() else None
        try:
            v = mink.solve_ik(
                self.configuration,
                [*self.tasks, self.head_task] if head else self.tasks,
                self.dt,
                self.cfg.solver,
                damping=self.cfg.damping,
                limits=self.limits_head if head else self.limits,
                constraints=self.constraints_head if head else self.constraints,
                **self._solver_kwargs,
            )
        except mink.NoSolutionFound:
            return None
        return v if np.isfinite(v).all() else None

    def _brake_nominal(self, v_base: F64) -> None:
        """C_nominal's target where the arms will be once the base has braked (``braking_nominal``).

        Moving at ``v`` (base frame), the base travels at least ``v |v| / (2 a)`` more (and turns ``w |w| /
        (2 alpha)``) before it can stop; the arms then have to take that motion up to keep the hands on target.
        The nominal posture is therefore compared with that future posture: the arm entries of ``q_nom`` move
        by the arm motion that cancels the braking displacement at the hands (``J_arm^+ J_base s``, damped
        least squares per hand), clipped into the joint ranges. At rest ``s = 0`` and this is the paper's
        C_nominal. Without it the one-step QP, which sees no consequence of a base velocity beyond this tick,
        drives the acceleration-limited base bang-bang and overshoots (a growing limit cycle)."""
        target = self._nominal_q
        target[:] = self._nominal_q0
        vx, vy, turn = v_base.tolist()
        speed = math.hypot(vx, vy)
        acc_lin, acc_ang = self._brake_acc
        lin = speed / (2.0 * acc_lin)
        sx, sy = vx * lin, vy * lin  # remaining travel, base frame
        psi = turn * abs(turn) / (2.0 * acc_ang)
        if self.cfg.braking_nominal and max(abs(sx), abs(sy), abs(psi)) > BRAKE_MIN_SHIFT:
            data = self.configuration.data
            yaw = float(data.qpos[self._base_yaw_qadr])
            c, sn = math.cos(yaw), math.sin(yaw)
            shift = self._brake_shift  # the base's remaining travel as a tangent vector (world x, y, yaw)
            ix, iy, iyaw = self._base_dofs
            shift[ix] = c * sx - sn * sy
            shift[iy] = sn * sx + c * sy
            shift[iyaw] = psi
            arms, systems, twists = [], [], []
            for jac, (site, dofs, _) in zip(self._jac, self._arm_chains, strict=True):
                mujoco.mj_jacSite(self.model, data, jac[:3], jac[3:], site)
                Ja = jac[:, dofs]
                arms.append(Ja)
                systems.append(Ja @ Ja.T + self._brake_damping)
                twists.append(jac @ shift)  # hand twist the braking base still causes
            # Both hands' 6x6 systems in one stacked solve (the same LAPACK gesv per system as one call each).
            x = np.linalg.solve(np.stack(systems), np.stack(twists)[:, :, None])
            for Ja, xh, (_, _, qadr) in zip(arms, x, self._arm_chains, strict=True):
                target[qadr] += Ja.T @ xh[:, 0]
            np.minimum(np.maximum(target, self._q_lower, out=target), self._q_upper, out=target)  # np.clip
        self.nominal.set_target(target)

    def _exact_equalities(self, v: F64) -> F64:
        """Remove the solver's round-off from the equality rows (daqp ~1e-15, proxqp up to its tolerance):
        frozen DoFs exactly 0, the upright sum exactly 0. Residuals beyond ``output_tolerance`` (rad/s, the
        output check's slack) are left for the output check to reject."""
        tol = self.cfg.output_tolerance
        fv = v[self._frozen_dofs]
        if (np.abs(fv) <= tol).all():
            v[self._frozen_dofs] = 0.0
        if self.upright_dofs:
            idx = self._upright_dof_index
            s = float(v[idx].sum())
            if abs(s) <= tol:
                v[idx] -= s / len(idx)
        return v

    def _guard_step(self, v: F64) -> F64:
        """Scale the body's step down until the exact proxy distances at ``q + v' dt`` are acceptable
        (``CollisionGuard``); scaling keeps every equality and every ``h >= 0`` inequality satisfied. The base
        step is kept as solved: it moves every proxy rigidly (no distance changes) and is bound by the base's
        acceleration limit around the previous command, which a scaled or zeroed base velocity would break."""
        if self.guard is None:
            return v
        q = self.configuration.data.qpos
        now = self.configuration.data
        body = self.ik.body_dofadr
        for s in (1.0, *GUARD_SCALES):
            self._scratch.qpos[:] = q + (s * self.dt) * v
            mujoco.mj_kinematics(self.model, self._scratch)
            if not self.guard.worsened(self.model, now, self._scratch):
                if s < 1.0:
                    self.counters["collision_scaled"] += 1
                    v = v.copy()
                    v[body] *= s
                return v
        self.counters["collision_stop"] += 1
        v = v.copy()
        v[body] = 0.0
        return v

    def _track_command(
        self, base: F64, seed: F64, neck_meas: F64 | None, goal: HandEye, v: F64
    ) -> tuple[F64, F64, F64, F64]:
        assert self._last is not None
        v_body = v[self.ik.body_dofadr]
        q_body = seed + v_body * self.dt
        # Frozen joints are commanded at their initial position, not at the measurement: a joint that sags
        # (physics, a real robot) is pulled back instead of the target following it.
        q_body[self._frozen_body] = self._frozen_q0
        if self._upright_body.size:
            self._hold_upright_sum(q_body)
        ix, iy, iyaw = self._base_dofs
        vx, vy, wz = float(v[ix]), float(v[iy]), float(v[iyaw])
        yaw = float(base[2])
        c, s = math.cos(yaw), math.sin(yaw)
        base_velocity = np.array([c * vx + s * vy, -s * vx + c * vy, wz])
        data = self.configuration.data
        if self._head_active and self.ik.neck_dofadr is not None:
            neck_dq = v[self.ik.neck_dofadr].copy()
            neck_q = np.clip(
                data.qpos[self.ik.neck_qadr] + neck_dq * self.dt, self.neck.limits.lower, self.neck.limits.upper
            )
        else:
            neck_now = neck_meas if neck_meas is not None else self._last.neck_q
            deg_before = self.neck.degenerate
            neck_q, neck_dq = self.neck.step(
                data.site_xpos[self._site_head],
                self.ik.pan_frame(data),
                neck_now,
                goal.look_at,
                self._last.neck_q,
            )
            self.counters["lookat_degenerate"] += self.neck.degenerate - deg_before
        widths = np.minimum(np.maximum(goal.gripper_widths, 0.0), GRIPPER_WIDTH_MAX)  # np.clip
        return np.concatenate([q_body, neck_q]), np.concatenate([v_body, neck_dq]), base_velocity, widths

    def _hold_upright_sum(self, q_body: F64) -> None:
        """Command torso_1 + torso_2 + torso_3 at their initial sum (like the frozen joints: a sum that drifted
        on the robot is pulled back instead of followed). The correction is shared in proportion to each
        joint's room to its limit in that direction, so no joint leaves its range (velocities are unchanged:
        they still sum to zero)."""
        idx = self._upright_body
        q = q_body[idx]
        c = self._upright_sum0 - float(q.sum())
        if c == 0.0:
            return
        room = (self.ik.body_upper[idx] - q) if c > 0 else (q - self.ik.body_lower[idx])
        room = np.maximum(room, 0.0)
        total = float(room.sum())
        if total <= 0.0:
            return
        c = math.copysign(min(abs(c), total), c)
        q_body[idx] = q + c * (room / total)

    def _ramp_base(self, v: F64, decel: tuple[float, float]) -> F64:
        """``v`` (base frame) moved toward zero by at most ``decel`` x dt: |d(vx, vy)| along the velocity (the
        base's limit is on the norm), |d wz| on yaw."""
        lin, ang = decel[0] * self.dt, decel[1] * self.dt
        out = np.zeros(3)
        speed = math.hypot(float(v[0]), float(v[1]))
        if speed > lin:
            out[:2] = v[:2] * (1.0 - lin / speed)
        if abs(v[2]) > ang:
            out[2] = v[2] - math.copysign(ang, float(v[2]))
        return out

    def _hold(self, t_ns: int, reason: HoldReason, seed: F64) -> RobotCommand:
        assert self._last is not None
        last = self._last
        if reason in ("infeasible", "violation", "stale_state"):
            decel = (float(self.base_acc[0]), float(self.base_acc[1]))  # stop as fast as the base can
        else:
            decel = self.cfg.hold_decel
        base_velocity = self._ramp_base(last.base_velocity, decel)
        q = np.concatenate([last.body_q, last.neck_q])
        dq = np.zeros(len(COMMAND_JOINTS))
        if self.check.violations(q, dq, base_velocity, last.widths, last.base_velocity):
            # The held command itself fails the gate (cannot happen unless limits changed): hold the seed.
            q = np.concatenate([seed, np.clip(last.neck_q, self.neck.limits.lower, self.neck.limits.upper)])
        if self._mode != "hold" or self._reason != reason:
            if self._mode != "hold":
                self.counters["holds"] += 1
            if reason in ("watchdog", "stale_state"):
                self.counters[reason] += 1
        self._reason = reason
        return self._emit(t_ns, "hold", q, dq, base_velocity, last.widths)

    def _emit(self, t_ns: int, mode: Literal["track", "hold"], q: F64, dq: F64, bv: F64, widths: F64) -> RobotCommand:
        n_body = len(BODY_JOINTS)
        self._last = _LastCommand(q[:n_body].copy(), q[n_body:].copy(), bv.copy(), widths.copy())
        self._mode = mode
        self.counters["track_ticks" if mode == "track" else "hold_ticks"] += 1
        self._seq += 1
        # Every field is built here with the schema's dtype and shape, and OutputCheck has verified the values
        # (finite, within limits), so pydantic's re-validation is skipped; receivers validate on decode.
        return RobotCommand.model_construct(
            seq=self._seq,
            stamp_ns=t_ns,
            joint_names=COMMAND_JOINTS,
            q=np.ascontiguousarray(q, dtype=np.float64),
            dq=np.ascontiguousarray(dq, dtype=np.float64),
            base_velocity=np.ascontiguousarray(bv, dtype=np.float64),
            gripper_widths=np.ascontiguousarray(widths, dtype=np.float64),
            mode=mode,
        )

    # ------------------------------------------------------------------------------------------ kinematics
    def tcp_poses(self, data: mujoco.MjData | None = None) -> tuple[F64, F64]:
        """Left and right TCP poses (7-vectors) of ``data`` (default: the current seed)."""
        d = self.configuration.data if data is None else data
        return (
            _pose7(d.site_xpos[self._site_left], d.site_xmat[self._site_left]),
            _pose7(d.site_xpos[self._site_right], d.site_xmat[self._site_right]),
        )

    def _commanded_hand_eye(self, base: F64) -> HandEye:
        """The hand-eye command of the last commanded joints (measured base): resume point after a hold."""
        assert self._last is not None
        self._scratch.qpos[:] = self.ik.q_from(base, self._last.body_q)
        mujoco.mj_kinematics(self.model, self._scratch)
        left, right = self.tcp_poses(self._scratch)
        goal = self.interp.goal
        look = goal.look_at if goal is not None else self._scratch.site_xpos[self._site_head] + [1.0, 0.0, 0.0]
        return HandEye(left, right, np.array(look), self._last.widths.copy())

    def _tracking_error(self) -> tuple[float, float]:
        """TCP error now vs the target the previous tick commanded (mm, deg; max over both hands)."""
        goal = self._prev_goal
        if goal is None:
            return math.nan, math.nan
        left, right = self.tcp_poses()
        pos = max(_dist(left[:3], goal.ee_left[:3]), _dist(right[:3], goal.ee_right[:3]))
        rot = max(_angle(left[3:7], goal.ee_left[3:7]), _angle(right[3:7], goal.ee_right[3:7]))
        pos_mm, rot_deg = pos * 1e3, math.degrees(rot)
        self.stats.pos_err_mm.add(pos_mm)
        self.stats.rot_err_deg.add(rot_deg)
        return pos_mm, rot_deg

    # ------------------------------------------------------------------------------------------ health
    def metrics(self) -> dict[str, float]:
        """Windowed metrics for Health: solve/step times (ms) and TCP tracking errors (``track_*``, mm and deg,
        the worse hand against the previous tick's interpolated target)."""
        out: dict[str, float] = {}
        out.update(self.stats.solve_ms.summary("solve_ms"))
        out.update(self.stats.step_ms.summary("step_ms"))
        out.update(self.stats.pos_err_mm.summary("track_pos_err_mm"))
        out.update(self.stats.rot_err_deg.summary("track_rot_err_deg"))
        if self.last_info is not None and not math.isnan(self.last_info.pos_err_mm):
            out["track_pos_err_mm_last"] = self.last_info.pos_err_mm
            out["track_rot_err_deg_last"] = self.last_info.rot_err_deg
        return out
