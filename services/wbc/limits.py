"""Custom mink limits of the HoMMI QP (inequalities ``G dq <= h`` on the per-tick displacement ``dq``).

Every limit here keeps ``h >= 0`` wherever the robot already satisfies it, so ``dq = 0`` stays feasible;
where the seed starts outside a bound, the demanded return is limited to what the joints can reach in a tick.
"""

from __future__ import annotations

from collections.abc import Sequence

import mink
import numpy as np
from mink.limits import Constraint, Limit
from numpy.typing import NDArray

from services.wbc.tasks import TorsoOffset

F64 = NDArray[np.float64]


class FixedVelocityLimit(mink.VelocityLimit):
    """``mink.VelocityLimit`` (|dq_i| <= vmax_i dt) with the constraint built once per ``dt``."""

    def __init__(self, model: object, velocities: dict[str, float]) -> None:
        super().__init__(model, velocities)  # type: ignore[arg-type]
        self._cache: tuple[float, Constraint] | None = None

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        if self._cache is None or self._cache[0] != dt:
            c = super().compute_qp_inequalities(configuration, dt)
            if c.G is not None and c.h is not None:
                c.G.setflags(write=False)
                c.h.setflags(write=False)
            self._cache = (dt, c)
        return self._cache[1]


class BaseVelocityLimit(Limit):
    """Base velocity box in the *base* frame: |vx|, |vy| <= v_max and |wz| <= w_max.

    The base DoFs are world-frame x, y (slides) and yaw; the base-frame velocity is
    ``(vx, vy) = R(yaw)^T (dx, dy) / dt``. (mink's ``VelocityLimit`` on the slides would be a world-frame box.)
    """

    def __init__(self, nv: int, base_dofs: Sequence[int], v_max: float, w_max: float) -> None:
        self.ix, self.iy, self.iyaw = (int(i) for i in base_dofs)
        self.v_max = float(v_max)
        self.w_max = float(w_max)
        self._G = np.zeros((6, nv))
        self._G[4, self.iyaw] = 1.0
        self._G[5, self.iyaw] = -1.0

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        yaw = float(configuration.data.qpos[self.iyaw])
        c, s = np.cos(yaw), np.sin(yaw)
        G = self._G.copy()
        G[0, self.ix], G[0, self.iy] = c, s  # base-frame vx
        G[1, self.ix], G[1, self.iy] = -c, -s
        G[2, self.ix], G[2, self.iy] = -s, c  # base-frame vy
        G[3, self.ix], G[3, self.iy] = s, -c
        v = self.v_max * dt
        w = self.w_max * dt
        return Constraint(G=G, h=np.array([v, v, v, v, w, w]))


class TorsoOverBaseLimit(Limit):
    """Paper's CoM-over-base inequality ``|d_x - r*_x| <= b_x``, ``|d_y - r*_y| <= b_y``.

    Inside the bound a row allows ``gain * slack`` per tick. Outside it (a start slightly outside, drift)
    the row demands a return of at most ``recovery_fraction`` of the step the joints can make in one tick
    (from the velocity limits and the room to the joint limits, moving only along directions that respect
    the equality constraints), so the QP stays feasible and the offset walks back inside.

    ``moves`` are the elementary feasible directions: one row per free DoF, and ``e_i - e_j`` for DoFs
    tied by a zero-sum equality; ``step`` their largest per-second magnitude (scaled by dt per tick).
    """

    def __init__(
        self,
        offset: TorsoOffset,
        target: F64,
        bound: tuple[float, float],
        gain: float,
        recovery_fraction: float,
        moves: F64,
        move_speed: F64,
        lower: F64,
        upper: F64,
        qadr_of_dof: NDArray[np.int64],
        config_gain: float,
    ) -> None:
        self.offset = offset
        self.target = np.array(target, dtype=np.float64)
        self.bound = np.array(bound, dtype=np.float64)
        self.gain = float(gain)
        self.recovery_fraction = float(recovery_fraction)
        self.moves = np.asarray(moves, dtype=np.float64)  # (K, nv)
        self.move_speed = np.asarray(move_speed, dtype=np.float64)  # (K,)
        self.lower = lower  # (nv,) per DoF, -inf where unlimited
        self.upper = upper
        self.qadr_of_dof = qadr_of_dof
        self.config_gain = config_gain
        self.last_outside = False

    def set_target(self, target: F64) -> None:
        self.target = np.array(target, dtype=np.float64)

    def reach(self, configuration: mink.Configuration, axis: int, direction: float, dt: float) -> float:
        """Largest change of ``d[axis]`` in ``direction`` (+1/-1) one elementary move achieves in a tick."""
        J = self.offset.jacobian[axis]
        proj = self.moves @ J  # (K,)
        q = configuration.data.qpos[self.qadr_of_dof]
        room_up = np.maximum(self.config_gain * (self.upper - q), 0.0)
        room_down = np.maximum(self.config_gain * (q - self.lower), 0.0)
        best = 0.0
        for k in np.nonzero(np.abs(proj) > 1e-12)[0]:
            sign = direction * np.sign(proj[k])
            u = sign * self.moves[k]
            s = self.move_speed[k] * dt
            nz = np.nonzero(u)[0]
            with np.errstate(divide="ignore"):
                room = np.where(u[nz] > 0, room_up[nz], room_down[nz]) / np.abs(u[nz])
            s = min(s, float(room.min()))
            best = max(best, abs(float(proj[k])) * s)
        return best

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        self.offset.ensure(configuration)
        e = self.offset.offset - self.target
        J = self.offset.jacobian
        h_up = self.gain * (self.bound - e)  # J dq <= h_up
        h_lo = self.gain * (self.bound + e)  # -J dq <= h_lo
        self.last_outside = bool(np.any(h_up < 0) or np.any(h_lo < 0))
        for a in range(2):
            if h_up[a] < 0:
                h_up[a] = -self.recovery_fraction * self.reach(configuration, a, -1.0, dt)
            if h_lo[a] < 0:
                h_lo[a] = -self.recovery_fraction * self.reach(configuration, a, +1.0, dt)
        return Constraint(G=np.vstack([J, -J]), h=np.concatenate([h_up, h_lo]))


class SelfCollisionLimit(mink.CollisionAvoidanceLimit):
    """``mink.CollisionAvoidanceLimit`` with the bound in displacement units.

    mink 1.3 writes the row as ``-n^T J dq <= gain * (d - d_safe) / dt``; ``dq`` is a per-tick displacement
    (``v = dq / dt``), so at 100 Hz that allows closing 85x the gap in one tick and the pair is only stopped
    once inside ``d_safe``. Evaluating it with ``dt = 1`` gives the velocity-damper bound the paper describes:
    at most ``gain`` of the gap to ``d_safe`` closes per tick, so proxies settle at ``d_safe``.
    Rows of pairs farther apart than ``d_inf`` (``h = inf``) are dropped before they reach the solver.
    """

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        c = super().compute_qp_inequalities(configuration, 1.0)
        assert c.G is not None and c.h is not None
        active = np.isfinite(c.h)
        if not active.any():
            return Constraint()
        return Constraint(G=c.G[active], h=c.h[active])
