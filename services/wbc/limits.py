"""Custom mink limits of the HoMMI QP (inequalities ``G dq <= h`` on the per-tick displacement ``dq``).

Every limit here keeps ``h >= 0`` wherever the robot already satisfies it, so ``dq = 0`` stays feasible;
where the seed starts outside a bound, the demanded return is limited to what the joints can reach in a tick.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mink
import mujoco
import numpy as np
from mink.limits import Constraint, Limit
from mink.limits.collision_avoidance_limit import compute_contact_normal_jacobian
from numpy.typing import NDArray

from services.wbc.tasks import TorsoOffset

F64 = NDArray[np.float64]


class JointBoxLimit(Limit):
    """Configuration bounds and joint velocity limits of the torso and arm joints, as one box per joint:
    ``dq_i <= min(gain (upper_i - q_i), vmax_i dt)`` and ``-dq_i <= min(gain (q_i - lower_i), vmax_i dt)``.

    The same rows as ``mink.ConfigurationLimit`` (the room to a limit closable per tick is ``gain`` of it)
    plus ``mink.VelocityLimit`` (``|dq_i| <= vmax_i dt``) on these joints, keeping the tighter bound: the
    feasible set is identical, the solver sees half the rows, and the selection rows are built once.
    (The base is unlimited in position; its velocity box is ``BaseVelocityLimit``.)
    """

    def __init__(
        self,
        nv: int,
        dofs: NDArray[np.int64],
        qadr: NDArray[np.int64],
        lower: F64,
        upper: F64,
        vmax: F64,
        gain: float,
    ) -> None:
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"configuration limit gain must be in (0, 1], got {gain}")
        if np.any(np.asarray(vmax) <= 0):
            raise ValueError("velocity limits must be > 0 (freeze a joint with an equality instead)")
        n = len(dofs)
        self._G = np.zeros((2 * n, nv))
        self._G[np.arange(n), dofs] = 1.0
        self._G[n + np.arange(n), dofs] = -1.0
        self._G.setflags(write=False)
        self.qadr = np.asarray(qadr)
        self.lower = np.asarray(lower, dtype=np.float64)
        self.upper = np.asarray(upper, dtype=np.float64)
        self.vmax = np.asarray(vmax, dtype=np.float64)
        self.gain = float(gain)
        self._n = n
        self._step_dt = math.nan
        self._step = np.zeros(n)

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        q = configuration.data.qpos[self.qadr]
        if dt != self._step_dt:  # vmax * dt, recomputed only when dt changes
            self._step = self.vmax * dt
            self._step_dt = dt
        n, step = self._n, self._step
        h = np.empty(2 * n)
        np.minimum(self.gain * (self.upper - q), step, out=h[:n])
        np.minimum(self.gain * (q - self.lower), step, out=h[n:])
        return Constraint(G=self._G, h=h)


def _disc_normals(sides: int) -> F64:
    """Edge normals of the ``sides``-gon inscribed in the unit disc with vertices on the axes (at
    ``k * 2 pi / sides``); its edges lie at distance ``cos(pi / sides)`` from the centre."""
    if sides < 4 or sides % 4:
        raise ValueError(f"disc polygon sides must be a multiple of 4 and >= 4, got {sides}")
    th = (np.arange(sides) + 0.5) * 2.0 * np.pi / sides
    return np.stack([np.cos(th), np.sin(th)], axis=1)


class BaseVelocityLimit(Limit):
    """Base velocity limit in the *base* frame: the translation (vx, vy) within a disc of radius ``v_max``
    (``shape="disc"``, an inscribed ``sides``-gon with vertices on the base axes, so pure forward or sideways
    motion reaches ``v_max`` and no direction exceeds it) or a box ``|vx|, |vy| <= v_max`` (``shape="box"``),
    and ``|wz| <= w_max``.

    With ``a_max`` / ``alpha_max`` it is also the base's acceleration limit: around the previously commanded
    base velocity ``v_prev`` (``set_previous``, base frame) the translation may change by at most ``a_max dt``
    (an inscribed ``sides``-gon of that disc) and ``wz`` by at most ``alpha_max dt`` per tick, intersected with
    the velocity bound above, so every command is one the base's acceleration-limited reference reaches.
    The intersection always holds ``v_prev`` (first moved into the velocity bound if it is outside), and the
    base DoFs appear in no other row (self-collision and CoM-over-base distances do not change when the whole
    robot moves rigidly), so the QP stays feasible; ``dq = 0`` on the base is no longer always feasible.

    The base DoFs are world-frame x, y (slides) and yaw; the base-frame velocity is
    ``(vx, vy) = R(yaw)^T (dx, dy) / dt``, so a base-frame row ``n . v_b <= c`` is the world row
    ``(R n) . v_w <= c``. (mink's ``VelocityLimit`` on the slides would be a world-frame box.)
    """

    def __init__(
        self,
        nv: int,
        base_dofs: Sequence[int] | NDArray[np.int64],
        v_max: float,
        w_max: float,
        shape: str = "disc",
        sides: int = 16,
        a_max: float | None = None,
        alpha_max: float | None = None,
    ) -> None:
        self.ix, self.iy, self.iyaw = (int(i) for i in base_dofs)
        self.v_max = float(v_max)
        self.w_max = float(w_max)
        if shape == "box":
            normals = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
            bound = self.v_max
        elif shape == "disc":
            normals = _disc_normals(sides)
            bound = self.v_max * float(np.cos(np.pi / sides))
        else:
            raise ValueError(f"base velocity shape {shape!r} is not one of 'box', 'disc'")
        for name, x in (("a_max", a_max), ("alpha_max", alpha_max)):
            if x is not None and not x > 0:
                raise ValueError(f"base {name} must be > 0 (or None: no acceleration limit), got {x}")
        self.a_max = None if a_max is None else float(a_max)
        self.alpha_max = None if alpha_max is None else float(alpha_max)
        self.v_normals = normals  # (Kv, 2) base frame
        self.v_bound = np.full(len(normals), bound)  # m/s
        # Acceleration rows n . (v - v_prev) <= a_bound. With the disc shape they share the velocity rows'
        # normals, so the intersection is one row per normal (the tighter bound); a box adds its own rows.
        a_normals = normals if shape == "disc" else _disc_normals(sides)
        if self.a_max is None:
            a_normals = np.zeros((0, 2))
        self.a_normals = a_normals
        self.a_bound = (self.a_max or 0.0) * float(np.cos(np.pi / sides))  # m/s^2 (edge distance of the polygon)
        self._shared = shape == "disc" and self.a_max is not None
        self.normals = normals if self._shared else np.concatenate([normals, a_normals])  # (K, 2) all rows
        k = len(self.normals)
        self._G = np.zeros((k + 2, nv))
        self._G[k, self.iyaw] = 1.0
        self._G[k + 1, self.iyaw] = -1.0
        self._G.setflags(write=False)
        self._G_out = self._G.copy()  # the returned rows: only the base x, y columns change per tick
        self._nx = np.ascontiguousarray(self.normals[:, 0])
        self._ny = np.ascontiguousarray(self.normals[:, 1])
        self.v_prev = np.zeros(3)

    def set_previous(self, base_velocity: F64) -> None:
        """The previously commanded base velocity (vx, vy, wz) in the base frame."""
        self.v_prev = np.array(base_velocity, dtype=np.float64)

    def previous_within_bounds(self) -> F64:
        """``v_prev`` moved into the velocity bound (scaled toward 0; a no-op for any command of this limit)."""
        v = self.v_prev.copy()
        worst = float((self.v_normals @ v[:2] / self.v_bound).max())
        if worst > 1.0:
            v[:2] /= worst
        v[2] = min(max(v[2], -self.w_max), self.w_max)
        return v

    def bounds(self, dt: float) -> F64:
        """Right-hand sides in velocity units (m/s, rad/s): one per row of ``normals``, then +wz, -wz."""
        if self.a_max is None and self.alpha_max is None:
            return np.concatenate([self.v_bound, [self.w_max, self.w_max]])
        vp = self.previous_within_bounds()
        if self.a_max is None:
            lin = self.v_bound
        else:
            acc = self.a_normals @ vp[:2] + self.a_bound * dt
            lin = np.minimum(self.v_bound, acc) if self._shared else np.concatenate([self.v_bound, acc])
        up, lo = self.w_max, self.w_max  # wz <= up, -wz <= lo
        if self.alpha_max is not None:
            step = self.alpha_max * dt
            up = min(self.w_max, vp[2] + step)
            lo = min(self.w_max, step - vp[2])
        return np.concatenate([lin, [up, lo]])

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        """The rows (``G`` is a buffer of this limit, valid until its next call) and their bounds."""
        yaw = float(configuration.data.qpos[self.iyaw])
        c, s = np.cos(yaw), np.sin(yaw)
        G = self._G_out
        nx, ny = self._nx, self._ny
        k = len(nx)
        G[:k, self.ix] = c * nx - s * ny  # world components of R(yaw) n
        G[:k, self.iy] = s * nx + c * ny
        return Constraint(G=G, h=self.bounds(dt) * dt)


class TorsoOverBaseLimit(Limit):
    """Paper's CoM-over-base inequality ``|d_x - r*_x| <= b_x``, ``|d_y - r*_y| <= b_y``.

    Inside the bound a row allows ``gain * slack`` per tick. Outside it (a start slightly outside, drift)
    the row demands a return of at most ``recovery_fraction`` of the step the joints can make in one tick
    (from the velocity limits and the room to the joint limits, moving only along directions that respect
    the equality constraints), so the QP stays feasible and the offset walks back inside.

    ``moves`` are the elementary feasible directions: one row per free DoF, and ``e_i - e_j`` for DoFs
    tied by a zero-sum equality; ``move_speed`` their largest speed (rad/s; times ``dt`` per tick).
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
            room = np.where(u[nz] > 0, room_up[nz], room_down[nz]) / np.abs(u[nz])
            s = min(s, float(room.min()))
            best = max(best, abs(float(proj[k])) * s)
        return best

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        self.offset.ensure(configuration)
        J = self.offset.jacobian
        G = np.empty((4, J.shape[1]))
        G[:2] = J  # J dq <= h[:2]
        G[2:] = -J  # -J dq <= h[2:]
        h = np.empty(4)
        outside = False
        for a in range(2):
            e = float(self.offset.offset[a] - self.target[a])
            b = float(self.bound[a])
            up, lo = self.gain * (b - e), self.gain * (b + e)
            if up < 0:
                up = -self.recovery_fraction * self.reach(configuration, a, -1.0, dt)
                outside = True
            if lo < 0:
                lo = -self.recovery_fraction * self.reach(configuration, a, +1.0, dt)
                outside = True
            h[a], h[2 + a] = up, lo
        self.last_outside = outside
        return Constraint(G=G, h=h)


class SelfCollisionLimit(mink.CollisionAvoidanceLimit):
    """Self-collision rows on the proxies: ``-n^T (J_b - J_a) dq <= gain * (d - d_safe)`` per pair closer than
    ``d_inf``. A pair already inside ``d_safe`` (a start in collision, or a physical plant whose arms overshot
    the commanded stop) must separate again: ``h = -min(recovery (d_safe - d), recovery d_safe)``, i.e. at
    least that much per tick (``recovery = 0``: no further approach only). ``recovering`` tells whether such a
    row was built; ``allow_recovery = False`` builds them with ``h = 0`` (the controller's fallback when the
    demanded separation is not reachable this tick).

    mink's ``CollisionAvoidanceLimit`` builds the pairs (same-body, parent/child and contype/conaffinity
    filters); the rows are computed here because mink 1.3 writes the bound as ``gain * (d - d_safe) / dt``
    while ``dq`` is a per-tick displacement (``v = dq / dt``): at 100 Hz that allows closing 85x the gap in one
    tick, so a pair is only stopped once inside ``d_safe``. Here at most ``gain`` of the gap closes per tick
    (the velocity damper the paper describes), only active rows reach the solver, and the broadphase is one
    vectorised bounding-sphere test (every proxy is a bounded primitive).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        geom_pairs: Sequence[tuple[Sequence[str], Sequence[str]]],
        recovery: float = 0.0,
        **kw: float,
    ):
        super().__init__(model, geom_pairs, **kw)  # type: ignore[arg-type]
        if not 0.0 <= recovery < 1.0:
            raise ValueError(f"collision recovery must be in [0, 1), got {recovery}")
        self.recovery = float(recovery)
        self.allow_recovery = True
        self.recovering = False
        pairs = np.array(self.geom_id_pairs, dtype=np.int64).reshape(-1, 2)
        self._g1 = pairs[:, 0]
        self._g2 = pairs[:, 1]
        rbound = np.asarray(model.geom_rbound)
        if np.any(rbound[pairs] <= 0):
            raise ValueError("self-collision proxies must be bounded primitives (no planes or height fields)")
        reach = rbound[self._g1] + rbound[self._g2] + self.collision_detection_distance
        self._reach2 = reach * reach
        self._nv = model.nv

    def compute_qp_inequalities(self, configuration: mink.Configuration, dt: float) -> Constraint:
        model, data = self.model, configuration.data
        diff = data.geom_xpos[self._g1] - data.geom_xpos[self._g2]
        near = np.nonzero((diff * diff).sum(axis=1) <= self._reach2)[0]  # see CollisionGuard.close_pairs
        rows: list[F64] = []
        h: list[float] = []
        dmax, dmin = self.collision_detection_distance, self.minimum_distance_from_collisions
        recovery = self.recovery if self.allow_recovery else 0.0
        self.recovering = False
        for k in near:
            a, b = int(self._g1[k]), int(self._g2[k])
            d = mujoco.mj_geomDistance(model, data, a, b, dmax, self._fromto)
            if d >= dmax - 1e-12:
                continue
            row = compute_contact_normal_jacobian(model, data, a, b, self._fromto, self._normal, self._jac1, self._jac2)
            rows.append(-row if d >= 0 else row)
            if d > dmin:
                h.append(self.gain * (d - dmin) + self.bound_relaxation)
            elif recovery > 0.0:
                h.append(-recovery * min(dmin - d, dmin))
                self.recovering = True
            else:
                h.append(self.bound_relaxation)
        if not rows:
            return Constraint()
        return Constraint(G=np.array(rows), h=np.array(h))


#: Noise of ``mj_geomDistance`` for rigidly co-moving geoms (a base move must not count as an approach).
NUMERIC_EPS = 1e-10


class CollisionGuard:
    """An independent check of the solved step on the exact geometry (the QP's collision rows are linear in
    the step and can be overrun by fast rotations of large capsules).

    ``worsened(model, data_now, data_next)`` lists the pairs whose distance at the stepped configuration
    ``data_next`` is below ``min(d_safe - tol, distance now)``: a step may never bring a pair inside
    ``d_safe`` (``tol`` absorbs round-off), nor a pair that already is inside any closer (beyond the
    distance computation's own noise, ``NUMERIC_EPS``). Bounding spheres at ``data_next`` cull the
    pairs first (a pair closer than ``d_safe`` has spheres closer than ``d_safe``).
    """

    def __init__(
        self, model: mujoco.MjModel, geom_id_pairs: Sequence[tuple[int, int]], d_safe: float, tol: float = 1e-6
    ) -> None:
        pairs = np.array(geom_id_pairs, dtype=np.int64).reshape(-1, 2)
        self.g1 = pairs[:, 0]
        self.g2 = pairs[:, 1]
        rbound = np.asarray(model.geom_rbound)
        self.reach = rbound[self.g1] + rbound[self.g2] + d_safe
        self._reach2 = self.reach**2
        self.d_safe = float(d_safe)
        self.tol = float(tol)
        self._fromto = np.zeros(6)

    def close_pairs(self, data: mujoco.MjData, margin: float) -> NDArray[np.int64]:
        xpos = data.geom_xpos
        diff = xpos[self.g1] - xpos[self.g2]
        reach2 = self._reach2 if margin == 0.0 else (self.reach + margin) ** 2
        # (diff * diff).sum is cheaper than einsum and may differ from it in the last bit; that cannot change a
        # result: a pair on the sphere boundary is at least d_safe (d_inf for SelfCollisionLimit) apart, which
        # the exact distance test after the cull skips either way.
        return np.nonzero((diff * diff).sum(axis=1) <= reach2)[0]

    def worsened(
        self, model: mujoco.MjModel, data_now: mujoco.MjData, data_next: mujoco.MjData
    ) -> list[tuple[int, float, float]]:
        """(pair index, distance now, distance next) of each pair the step brings too close."""
        out = []
        dmax = 2.0 * self.d_safe + 0.05
        for k in self.close_pairs(data_next, 0.0):
            a, b = int(self.g1[k]), int(self.g2[k])
            d_next = mujoco.mj_geomDistance(model, data_next, a, b, dmax, self._fromto)
            if d_next >= self.d_safe - self.tol:
                continue
            d_now = mujoco.mj_geomDistance(model, data_now, a, b, dmax, self._fromto)
            if d_next < min(self.d_safe - self.tol, d_now - NUMERIC_EPS):
                out.append((int(k), float(d_now), float(d_next)))
        return out
