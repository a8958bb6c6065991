"""The per-tick shortcuts compute what the plain formulation computes, bit for bit."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from services.wbc.controller import BRAKE_DLS_DAMPING
from services.wbc.ik_model import IkModel
from tests.wbc.helpers import make


def test_braking_nominal_stacked_solve_equals_one_solve_per_hand(ik: IkModel) -> None:
    ctrl, plant, _ = make(ik)
    ctrl.step(plant.state(0), 0)  # initialises the nominal posture (no target: a hold)
    v = np.array([0.6, -0.3, 0.5])  # moving and turning: both hands' shifts are non-zero
    ctrl._brake_nominal(v)
    got = np.array(ctrl.nominal.target_q, copy=True)

    # The plain formulation: one damped least-squares solve per hand, then clipped into the joint ranges.
    data = ctrl.configuration.data
    a_lin, a_ang = float(ctrl.base_acc[0]), float(ctrl.base_acc[1])
    lin = math.hypot(v[0], v[1]) / (2.0 * a_lin)
    sx, sy, psi = float(v[0]) * lin, float(v[1]) * lin, float(v[2]) * abs(float(v[2])) / (2.0 * a_ang)
    yaw = float(data.qpos[ik.base_qadr[2]])
    c, s = math.cos(yaw), math.sin(yaw)
    shift = np.zeros(ik.nv)
    ix, iy, iyaw = (int(i) for i in ik.base_dofadr)
    shift[ix], shift[iy], shift[iyaw] = c * sx - s * sy, s * sx + c * sy, psi
    want = ctrl._nominal_q0.copy()
    for site, dofs, qadr in ctrl._arm_chains:
        jac = np.zeros((6, ik.nv))
        mujoco.mj_jacSite(ik.model, data, jac[:3], jac[3:], site)
        Ja = jac[:, dofs]
        want[qadr] += Ja.T @ np.linalg.solve(Ja @ Ja.T + (BRAKE_DLS_DAMPING**2) * np.eye(6), jac @ shift)
    want = np.clip(want, ctrl._q_lower, ctrl._q_upper)

    assert not np.array_equal(want, ctrl._nominal_q0)  # the shift moved the arms
    assert got.tobytes() == want.tobytes()


def test_base_velocity_rows_follow_the_yaw_each_call(ik: IkModel) -> None:
    """The limit returns its own row buffer: each call's rows are the rotated normals of that call's yaw."""
    ctrl, plant, _ = make(ik)
    ctrl.step(plant.state(0), 0)
    lim, cfg = ctrl.base_limit, ctrl.configuration
    ix, iy = lim.ix, lim.iy
    for yaw in (0.0, 0.7, -2.0):
        q = cfg.data.qpos.copy()
        q[ik.base_qadr[2]] = yaw
        cfg.update(q)
        G = np.array(lim.compute_qp_inequalities(cfg, ctrl.dt).G, copy=True)
        n = lim.normals
        k = len(n)
        c, s = np.cos(yaw), np.sin(yaw)
        assert G[:k, ix].tobytes() == (c * n[:, 0] - s * n[:, 1]).tobytes()
        assert G[:k, iy].tobytes() == (s * n[:, 0] + c * n[:, 1]).tobytes()
        assert np.array_equal(np.delete(G, [ix, iy], axis=1), np.delete(lim._G, [ix, iy], axis=1))
