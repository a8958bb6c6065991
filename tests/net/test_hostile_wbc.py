"""Hostile but schema-valid targets at the WBC's edge (a peer with the bridge's identity may put them): a TCP
target 10 m out of reach and a look-at point at the head. On the kinematic test plant for 3 s: every command
finite, joints inside their ranges, joint and base speeds inside their limits, and the event counted.

The WBC counts a target outside an arm's reach sphere (``common.robot_model.arm_reach``, grown by the base's
travel in the segment) as ``targets_out_of_reach`` and logs it (rate-limited); the bridge already rejects such
chunks (``replies_out_of_reach``)."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from common.robot_model import BODY_JOINTS, COMMAND_JOINTS
from services.wbc.config import WbcConfig
from services.wbc.controller import WholeBodyController
from services.wbc.ik_model import IkModel
from tests.wbc.helpers import MS, make, shifted, target

SECONDS = 3.0


def _run(ik: IkModel, far: bool, look_at_head: bool) -> tuple[WholeBodyController, list, list]:  # type: ignore[type-arg]
    ctrl, plant, start = make(ik, preset="laundry")
    cmds, states = [], []
    seq = 0
    for k in range(int(SECONDS * 100)):
        t = k * 10 * MS
        st = plant.state(t)
        states.append(st)
        if k % 10 == 0:
            seq += 1
            left = shifted(start.ee_left, dx=10.0) if far else start.ee_left
            right = shifted(start.ee_right, dx=-10.0, dz=5.0) if far else start.ee_right
            look = np.array(st.head_pose[:3]) if look_at_head else None
            ctrl.set_target(target(seq, t, left, right, look_at=look))
        cmd = ctrl.step(st, t)
        cmds.append(cmd)
        plant.apply(cmd, 0.01)
    return ctrl, cmds, states


def _check_bounded(ik: IkModel, cfg: WbcConfig, cmds: list, states: list) -> None:  # type: ignore[type-arg]
    rng = {}
    for j in COMMAND_JOINTS:
        jid = ik.model.joint(j).id if j in BODY_JOINTS else None
        if jid is not None and ik.model.jnt_limited[jid]:
            rng[j] = ik.model.jnt_range[jid]
    for c in cmds:
        assert np.isfinite(c.q).all() and np.isfinite(c.dq).all() and np.isfinite(c.base_velocity).all()
        for name, q in zip(c.joint_names, c.q, strict=True):
            if name in rng:
                lo, hi = rng[name]
                assert lo - 1e-6 <= q <= hi + 1e-6, f"{name} = {q} outside [{lo}, {hi}]"
        for name, dq in zip(c.joint_names, c.dq, strict=True):
            lim = cfg.joint_velocity_limits.get(name)
            if lim is not None:
                assert abs(dq) <= lim + 1e-6, f"{name} speed {dq} > {lim}"
        assert np.hypot(*c.base_velocity[:2]) <= cfg.base_max_linear + 1e-6
        assert abs(c.base_velocity[2]) <= cfg.base_max_angular + 1e-6
    for s in states:
        assert np.isfinite(s.ee_left).all() and np.isfinite(s.head_pose).all()


def test_target_far_out_of_reach_keeps_the_robot_inside_its_limits(ik: IkModel) -> None:
    ctrl, cmds, states = _run(ik, far=True, look_at_head=False)
    _check_bounded(ik, ctrl.cfg, cmds, states)
    # bounded: in 3 s the base cannot have gone further than its speed limit allows
    travel = np.linalg.norm(states[-1].base_pose[:2] - states[0].base_pose[:2])
    assert travel <= ctrl.cfg.base_max_linear * SECONDS + 1e-6


def test_target_far_out_of_reach_is_counted(ik: IkModel, caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="hommi.wbc"):
        ctrl, _, _ = _run(ik, far=True, look_at_head=False)
    assert any(v > 0 for k, v in ctrl.counters.items() if "reach" in k), ctrl.counters
    assert ctrl.counters["targets_out_of_reach"] == ctrl.counters["targets"] == int(SECONDS * 10)
    lines = [r for r in caplog.records if getattr(r, "kind", "") == "targets_out_of_reach"]
    assert 1 <= len(lines) <= 5, len(lines)  # rate-limited: 30 events, the first 5 logged
    assert "out of reach" in lines[0].getMessage()
    hands = {h["hand"] for h in lines[0].hands}  # type: ignore[attr-defined]
    assert hands == {"left", "right"}


def test_reachable_targets_are_not_counted(ik: IkModel) -> None:
    ctrl, _, _ = _run(ik, far=False, look_at_head=False)
    assert ctrl.counters["targets"] == int(SECONDS * 10) and ctrl.counters["targets_out_of_reach"] == 0


def test_look_at_point_at_the_head_is_bounded_and_counted(ik: IkModel) -> None:
    ctrl, cmds, states = _run(ik, far=False, look_at_head=True)
    _check_bounded(ik, ctrl.cfg, cmds, states)
    assert ctrl.counters["lookat_degenerate"] > 0, ctrl.counters
