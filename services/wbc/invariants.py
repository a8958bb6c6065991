"""The controller's guarantees, measured over a closed-loop rollout (a ``rollout`` tick hook).

Per tick, on the command: joint velocities within velocity_scale x limits (frozen joints exactly still), joint
positions within limits, base velocity within its base-frame bound and within the base's acceleration limit of
the previous command, the commanded torso_1+2+3 sum constant. On the configuration the controller solved from
(the plant's measurement): torso_1+2+3 sum constant, frozen torso joints never moving, torso-over-base offset
within the bound, and proxy distances >= d_safe.

The measured checks are exact by default (right for ``KinematicPlant``); for a physics plant pass tolerances
(``sum_tol``, ``frozen_tol``, ``com_tol``, ``collision_tol``) that state how far the plant may deviate.

Independent of the controller under test: joint ranges come from the MJCF (and the SDK neck limits,
``common.robot_model``), velocity limits are the robot's (``common.robot_model``) x the paper's 0.9, the frozen
joints and the CoM bound b = 0.08 m are the paper's, the base limits the robot's, r* is the torso offset the
monitor measures itself at the first tick, and the proxy pairs are built from ``collision_proxies`` with mink's
own pair filter. A controller whose limits, weights or proxies were configured wrongly is therefore caught.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mink
import mujoco
import numpy as np
from numpy.typing import NDArray

from common.robot_interface import Plant
from common.robot_model import (
    BASE_MAX_ANGULAR_ACC,
    BASE_MAX_ANGULAR_VELOCITY,
    BASE_MAX_LINEAR_ACC,
    BASE_MAX_LINEAR_VELOCITY,
    BODY_JOINTS,
    COMMAND_JOINTS,
    HEAD,
    NECK_LIMITS,
    velocity_limits,
)
from common.schemas import RobotCommand
from services.wbc.controller import UPRIGHT_JOINTS, WholeBodyController

F64 = NDArray[np.float64]
#: The paper's numbers the monitor checks against (P:651-656 velocity safety factor, P:652 frozen torso joints,
#: P:662 the delivery task's fixed pitch joints, P:684 the CoM bound).
PAPER_VELOCITY_SCALE = 0.9
PAPER_FROZEN = ("torso_0", "torso_4", "torso_5")
PAPER_COM_BOUND = (0.08, 0.08)
D_SAFE = 0.01  # P:658


@dataclass
class InvariantReport:
    ticks: int = 0
    violations: dict[str, int] = field(default_factory=dict)
    examples: list[str] = field(default_factory=list)
    max_speed_ratio: float = 0.0  # max |dq| / limit over moving joints
    max_base_velocity: F64 = field(default_factory=lambda: np.zeros(3))  # max |vx|, |vy|, |wz|
    max_base_speed: float = 0.0  # max |(vx, vy)| m/s
    max_base_step: F64 = field(default_factory=lambda: np.zeros(2))  # max |d(vx, vy)|, |d wz| per tick
    torso_sum_drift: float = 0.0  # rad, measured
    cmd_torso_sum_drift: float = 0.0  # rad, commanded
    frozen_motion: float = 0.0  # rad, measured
    com_excess: float = -math.inf  # max(|offset - r*| - b) in m; <= 0 inside the bound
    min_proxy_distance: float = math.inf  # m

    @property
    def total(self) -> int:
        return sum(self.violations.values())


class InvariantMonitor:
    """Collects an ``InvariantReport``; pass it as ``rollout(..., on_tick=monitor)``."""

    def __init__(
        self,
        controller: WholeBodyController,
        *,
        tol: float = 1e-6,
        sum_tol: float = 1e-9,
        cmd_sum_tol: float = 1e-9,
        frozen_tol: float = 0.0,
        com_tol: float | None = None,
        collision_tol: float = 1e-6,
        check_collision: bool = True,
        check_com: bool = True,
    ) -> None:
        self.c = controller
        self.tol = tol
        self.sum_tol = sum_tol
        self.cmd_sum_tol = cmd_sum_tol
        self.frozen_tol = frozen_tol
        self.com_tol = tol if com_tol is None else com_tol
        self.collision_tol = collision_tol
        self.check_collision = check_collision
        self.check_com = check_com
        self.report = InvariantReport()
        ik, cfg = controller.ik, controller.cfg
        frozen = PAPER_FROZEN + (UPRIGHT_JOINTS if cfg.upright == "fixed" else ())
        self._dq_max = velocity_limits() * PAPER_VELOCITY_SCALE
        self._dq_max[[COMMAND_JOINTS.index(j) for j in frozen]] = 0.0
        neck = ik.neck.range
        neck_lo = np.maximum(neck[:, 0], [NECK_LIMITS[j][0] for j in HEAD])
        neck_hi = np.minimum(neck[:, 1], [NECK_LIMITS[j][1] for j in HEAD])
        self._q_lo = np.concatenate([ik.body_lower, neck_lo])
        self._q_hi = np.concatenate([ik.body_upper, neck_hi])
        self._base_max = np.array([BASE_MAX_LINEAR_VELOCITY, BASE_MAX_LINEAR_VELOCITY, BASE_MAX_ANGULAR_VELOCITY])
        self._base_max = self._base_max * PAPER_VELOCITY_SCALE
        # The translation bound's shape is an interpretation of the paper's "0.9 x 1 m/s" (README): a disc bounds
        # the speed, a box each axis (both are checked against the robot's 1 m/s x 0.9).
        disc = cfg.base_linear_shape == "disc"
        self._base_speed = BASE_MAX_LINEAR_VELOCITY * PAPER_VELOCITY_SCALE if disc else None
        self._base_step = np.array([BASE_MAX_LINEAR_ACC, BASE_MAX_ANGULAR_ACC]) * controller.dt
        self._com_bound = np.array(PAPER_COM_BOUND)
        self._com_ref: F64 | None = None
        self._pairs = mink.CollisionAvoidanceLimit(ik.model, ik.collision_pairs()).geom_id_pairs
        self._prev_bv: F64 | None = None
        self._cmd_sum = np.array([BODY_JOINTS.index(j) for j in UPRIGHT_JOINTS])
        self._cmd_sum0: float | None = None
        self._sum_q = np.array([ik.body_qadr[BODY_JOINTS.index(j)] for j in UPRIGHT_JOINTS])
        self._frozen_q = np.array([ik.body_qadr[BODY_JOINTS.index(j)] for j in frozen])
        self._sum0: float | None = None
        self._frozen0: F64 | None = None
        self._fromto = np.zeros(6)

    def _flag(self, kind: str, text: str) -> None:
        r = self.report
        r.violations[kind] = r.violations.get(kind, 0) + 1
        if len(r.examples) < 20:
            r.examples.append(f"tick {r.ticks}: {kind}: {text}")

    def __call__(self, i: int, controller: WholeBodyController, plant: Plant, cmd: RobotCommand) -> None:
        r = self.report
        c = self.c
        q = c.configuration.data.qpos
        dq = np.asarray(cmd.dq)
        moving = self._dq_max > 0
        if np.any(np.abs(dq) > self._dq_max + self.tol):
            self._flag("joint_velocity", f"max excess {np.max(np.abs(dq) - self._dq_max):.3e}")
        if moving.any():
            r.max_speed_ratio = max(r.max_speed_ratio, float(np.max(np.abs(dq[moving]) / self._dq_max[moving])))
        qc = np.asarray(cmd.q)
        if np.any(qc < self._q_lo - self.tol) or np.any(qc > self._q_hi + self.tol):
            self._flag("joint_position", "command outside the joint range")
        bv = np.abs(np.asarray(cmd.base_velocity))
        r.max_base_velocity = np.maximum(r.max_base_velocity, bv)
        if np.any(bv > self._base_max + self.tol):
            self._flag("base_velocity", f"{bv} > {self._base_max}")
        speed = float(np.hypot(bv[0], bv[1]))
        r.max_base_speed = max(r.max_base_speed, speed)
        if self._base_speed is not None and speed > self._base_speed + self.tol:
            self._flag("base_speed", f"{speed:.6f} > {self._base_speed}")
        v = np.asarray(cmd.base_velocity, dtype=np.float64)
        prev = self._prev_bv if self._prev_bv is not None else np.zeros(3)  # the controller starts at rest
        dv = v - prev
        step = np.array([math.hypot(float(dv[0]), float(dv[1])), abs(float(dv[2]))])
        r.max_base_step = np.maximum(r.max_base_step, step)
        if self._base_step is not None and np.any(step > self._base_step + self.tol):
            self._flag("base_acceleration", f"change {step} in one tick > {self._base_step}")
        self._prev_bv = v.copy()
        if c.cfg.upright == "sum":
            cs = float(qc[self._cmd_sum].sum())
            if self._cmd_sum0 is None:
                self._cmd_sum0 = cs
            r.cmd_torso_sum_drift = max(r.cmd_torso_sum_drift, abs(cs - self._cmd_sum0))
            if abs(cs - self._cmd_sum0) > self.cmd_sum_tol:
                self._flag("cmd_torso_sum", f"commanded drift {cs - self._cmd_sum0:.3e}")
        s = float(q[self._sum_q].sum())
        frozen = q[self._frozen_q].copy()
        if self._sum0 is None or self._frozen0 is None:
            self._sum0, self._frozen0 = s, frozen
        if c.cfg.upright == "sum":
            r.torso_sum_drift = max(r.torso_sum_drift, abs(s - self._sum0))
            if abs(s - self._sum0) > self.sum_tol:
                self._flag("torso_sum", f"drift {s - self._sum0:.3e}")
        fm = float(np.max(np.abs(frozen - self._frozen0))) if frozen.size else 0.0
        r.frozen_motion = max(r.frozen_motion, fm)
        if fm > self.frozen_tol:
            self._flag("frozen_joint", f"moved by {fm:.3e}")
        if self.check_com:
            d = c.torso_offset.value(c.configuration)
            if self._com_ref is None:
                self._com_ref = d.copy()  # r*: the offset at the initial pose (the paper), measured here
            e = np.abs(d - self._com_ref) - self._com_bound
            r.com_excess = max(r.com_excess, float(e.max()))
            if e.max() > self.com_tol:
                self._flag("com_bound", f"outside by {e.max():.3e} m")
        if self.check_collision:
            d = self.min_proxy_distance()
            r.min_proxy_distance = min(r.min_proxy_distance, d)
            if d < D_SAFE - self.collision_tol:
                self._flag("collision", f"proxy distance {d:.4f} m < d_safe")
        r.ticks += 1

    def min_proxy_distance(self, distmax: float = 0.2) -> float:
        """Smallest distance over the controller's collision pairs at its current configuration."""
        c = self.c
        best = distmax
        for a, b in self._pairs:
            d = mujoco.mj_geomDistance(c.model, c.configuration.data, a, b, distmax, self._fromto)
            best = min(best, d)
        return best
