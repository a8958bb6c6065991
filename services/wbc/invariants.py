"""The controller's guarantees, measured over a closed-loop rollout (a ``rollout`` tick hook).

Per tick, on the command: joint velocities within velocity_scale x limits (frozen joints exactly still), joint
positions within limits, base velocity within its base-frame bound and within the base's acceleration limit of
the previous command, the commanded torso_1+2+3 sum constant. On the configuration the controller solved from
(the plant's measurement): torso_1+2+3 sum constant, frozen torso joints never moving, torso-over-base offset
within the bound, and proxy distances >= d_safe.

The measured checks are exact by default (right for ``KinematicPlant``); for a physics plant pass tolerances
(``sum_tol``, ``frozen_tol``, ``com_tol``, ``collision_tol``) that state how far the plant may deviate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from common.robot_interface import Plant
from common.robot_model import BODY_JOINTS
from common.schemas import RobotCommand
from services.wbc.controller import UPRIGHT_JOINTS, WholeBodyController

F64 = NDArray[np.float64]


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
        self.check_collision = check_collision and controller.collision is not None
        self.check_com = check_com
        self.report = InvariantReport()
        lim = controller.check.limits
        self._dq_max = lim.dq_max
        self._q_lo, self._q_hi = lim.q_lower, lim.q_upper
        self._base_max = lim.base_max
        self._base_speed = lim.base_speed_max
        self._base_step = lim.base_step_max
        self._prev_bv: F64 | None = None
        self._cmd_sum = np.array([BODY_JOINTS.index(j) for j in UPRIGHT_JOINTS])
        self._cmd_sum0: float | None = None
        ik = controller.ik
        self._sum_q = np.array([ik.body_qadr[BODY_JOINTS.index(j)] for j in UPRIGHT_JOINTS])
        self._frozen_q = np.array([ik.body_qadr[BODY_JOINTS.index(j)] for j in controller.frozen_joints])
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
            e = np.abs(c.torso_offset.value(c.configuration) - c.com_target) - np.array(c.cfg.weights.b_xy)
            r.com_excess = max(r.com_excess, float(e.max()))
            if e.max() > self.com_tol:
                self._flag("com_bound", f"outside by {e.max():.3e} m")
        if self.check_collision:
            d = self.min_proxy_distance()
            r.min_proxy_distance = min(r.min_proxy_distance, d)
            if d < c.cfg.collision.d_safe - self.collision_tol:
                self._flag("collision", f"proxy distance {d:.4f} m < d_safe")
        r.ticks += 1

    def min_proxy_distance(self, distmax: float = 0.2) -> float:
        """Smallest distance over the controller's collision pairs at its current configuration."""
        c = self.c
        assert c.collision is not None
        best = distmax
        for a, b in c.collision.geom_id_pairs:
            d = mujoco.mj_geomDistance(c.model, c.configuration.data, a, b, distmax, self._fromto)
            best = min(best, d)
        return best
