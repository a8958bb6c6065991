"""The directly assembled QP (services.wbc.qp) is mink's: matrices and solutions to 1e-9 on random configurations."""

from __future__ import annotations

import mink
import numpy as np
import pytest

from common.robot_model import BODY_JOINTS
from services.wbc.config import WbcConfig
from services.wbc.controller import WholeBodyController
from services.wbc.ik_model import IkModel
from services.wbc.plant import KinematicPlant
from services.wbc.qp import QpAssembler

TOL = 1e-9
N = 40


def _random_tick(ctrl: WholeBodyController, rng: np.random.Generator) -> None:
    """A random configuration within the joint limits, random hand targets near the hands, a random nominal
    posture, CoM target and previous base velocity."""
    ik = ctrl.ik
    lo, hi = ik.body_lower, ik.body_upper
    body = lo + (hi - lo) * rng.uniform(0.05, 0.95, len(BODY_JOINTS))
    base = rng.uniform([-2, -2, -np.pi], [2, 2, np.pi])
    neck = rng.uniform(-0.3, 0.3, 2) if ctrl.has_neck else None
    ctrl.configuration.update(ik.q_from(base, body, neck))
    for task, site in ((ctrl.ee_left, "tcp_left"), (ctrl.ee_right, "tcp_right")):
        T = ctrl.configuration.get_transform_frame_to_world(site, "site")
        delta = mink.SE3.exp(np.concatenate([rng.normal(0, 0.05, 3), rng.normal(0, 0.2, 3)]))
        task.set_target(T @ delta)
    if ctrl.head_task is not None:
        T = ctrl.configuration.get_transform_frame_to_world("head", "site")
        ctrl.head_task.set_target(T @ mink.SE3.exp(rng.normal(0, 0.05, 6)))
    nominal = ik.q_from(np.zeros(3), lo + (hi - lo) * rng.uniform(0.2, 0.8, len(BODY_JOINTS)), neck)
    ctrl.nominal.set_target(nominal)
    ctrl.nominal.gain = float(rng.uniform(0, 1))
    ctrl.com.gain = float(rng.uniform(0, 1))
    com = rng.normal(0, 0.05, 2)
    ctrl.com.set_target(com)
    ctrl.com_limit.set_target(com)
    ctrl.base_limit.set_previous(rng.normal(0, 0.3, 3))


def _compare(ctrl: WholeBodyController, asm: QpAssembler, tasks, limits, constraints) -> tuple[int, float]:  # type: ignore[no-untyped-def]
    dt, cfg = ctrl.dt, ctrl.cfg
    qp = asm.assemble(ctrl.configuration, dt)
    ref = mink.build_ik(ctrl.configuration, tasks, dt, cfg.damping, limits, constraints)
    scale = max(1.0, float(np.abs(ref.P).max()))
    np.testing.assert_allclose(qp.H, ref.P, rtol=0, atol=TOL * scale)
    np.testing.assert_allclose(qp.c, ref.q, rtol=0, atol=TOL * max(1.0, float(np.abs(ref.q).max())))
    np.testing.assert_allclose(qp.G, ref.G, rtol=0, atol=TOL)
    np.testing.assert_allclose(qp.h, ref.h, rtol=0, atol=TOL)
    np.testing.assert_array_equal(qp.A, ref.A)
    np.testing.assert_array_equal(qp.b, ref.b)
    v = asm.solve(qp, dt, cfg.solver, **ctrl._solver_kwargs)
    try:
        v_ref = mink.solve_ik(
            ctrl.configuration,
            tasks,
            dt,
            cfg.solver,
            damping=cfg.damping,
            limits=limits,
            constraints=constraints,
            **ctrl._solver_kwargs,
        )
    except mink.NoSolutionFound:  # a random pose in self-collision can be infeasible: then for both
        assert v is None
        return qp.G.shape[0], -1.0
    assert v is not None
    err = float(np.abs(v - v_ref).max() * dt)  # displacement per tick, rad or m
    assert err < TOL, err
    return qp.G.shape[0], err


@pytest.mark.parametrize("preset", ["laundry", "delivery"])
def test_direct_qp_is_minks_on_random_configurations(ik: IkModel, preset: str) -> None:
    ctrl = WholeBodyController(WbcConfig(preset=preset), ik)
    ctrl.step(KinematicPlant(ik).state(0), 0)  # initialised like the service
    rng = np.random.default_rng(7)
    rows, solved = [], 0
    for _ in range(N):
        _random_tick(ctrl, rng)
        m, err = _compare(ctrl, ctrl._qp, ctrl.tasks, ctrl.limits, ctrl.constraints)
        rows.append(m)
        solved += err >= 0
    # the self-collision limit contributed rows on some configurations and none on others; most solve
    fixed = min(rows)
    assert max(rows) > fixed and rows.count(fixed) > 0 and solved >= N // 2


def test_direct_qp_is_minks_in_head_task_mode(mjcf_path) -> None:  # type: ignore[no-untyped-def]
    from services.wbc.ik_model import build_ik_model

    ik = build_ik_model(str(mjcf_path), keep_neck=True)
    cfg = WbcConfig(preset="laundry", head_task={"enabled": True})
    ctrl = WholeBodyController(cfg, ik)
    ctrl.step(KinematicPlant(ik).state(0), 0)
    assert ctrl._qp_head is not None and ctrl.head_task is not None
    rng = np.random.default_rng(3)
    for _ in range(N // 2):
        _random_tick(ctrl, rng)
        _compare(ctrl, ctrl._qp, ctrl.tasks, ctrl.limits, ctrl.constraints)
        _compare(ctrl, ctrl._qp_head, [*ctrl.tasks, ctrl.head_task], ctrl.limits_head, ctrl.constraints_head)


def test_direct_and_mink_controllers_command_the_same(ik: IkModel) -> None:
    """Closed loop over a reference trajectory: both assemblies command the same to 1e-9."""
    from services.wbc.trajectories import REFERENCE_TRAJECTORIES, Start, targets_for

    out = {}
    for mode in ("direct", "mink"):
        cfg = WbcConfig(preset="laundry", qp_assembly=mode)  # type: ignore[arg-type]
        ctrl = WholeBodyController(cfg, ik)
        plant = KinematicPlant(ik)
        s0 = plant.state(0)
        targets = targets_for(REFERENCE_TRAJECTORIES[0], Start(np.array(s0.ee_left), np.array(s0.ee_right)))
        cmds, k = [], 0
        for i in range(150):
            t = i * cfg.period_ns
            while k < len(targets) and targets[k].start_ns <= t:
                ctrl.set_target(targets[k], received_ns=t)
                k += 1
            cmd = ctrl.step(plant.state(t), t)
            cmds.append(np.concatenate([cmd.q, cmd.dq, cmd.base_velocity]))
            plant.apply(cmd, cfg.dt)
        out[mode] = np.array(cmds)
    assert np.abs(out["direct"] - out["mink"]).max() < 1e-9
