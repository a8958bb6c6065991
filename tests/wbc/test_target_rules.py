"""Target intake rules: the incremental step bound (5 cm / 20 deg), late targets, and that each preset weight
reaches its own task (the QP's cost vectors compared with the paper's table)."""

from __future__ import annotations

import math

import mink
import numpy as np
import pytest

from common.geometry import quat_angle
from common.robot_model import BODY_JOINTS
from services.wbc.config import WbcConfig, load_preset
from services.wbc.controller import WholeBodyController
from services.wbc.ik_model import IkModel
from services.wbc.interpolation import TargetInterpolator
from services.wbc.target_step import limit_pose_step
from services.wbc.trajectories import rotate_local
from tests.wbc.helpers import make, shifted, target

MS = 1_000_000
#: The paper's Table "Whole-body IK parameters" (P:676-684), independent of the preset files.
PAPER = {
    "laundry": {"w_nom_torso": 50, "w_nom_arm": 50, "w_curr": 50, "w_base_pos": 50, "w_base_ori": 50},
    "delivery": {"w_nom_torso": 1000, "w_nom_arm": 1000, "w_curr": 1000, "w_base_pos": 50, "w_base_ori": 50},
    "tablescape": {"w_nom_torso": 200, "w_nom_arm": 10, "w_curr": 10, "w_base_pos": 5000, "w_base_ori": 5000},
}


def test_limit_pose_step_moves_onto_the_bound() -> None:
    cur = np.array([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    far = rotate_local(shifted(cur, dx=0.3), np.array([0.0, 0.0, 1.0]), 1.0)
    out, changed = limit_pose_step(far, cur, 0.05, math.radians(20))
    assert changed
    assert np.linalg.norm(out[:3] - cur[:3]) == pytest.approx(0.05)
    assert math.degrees(quat_angle(cur[3:], out[3:])) == pytest.approx(20.0)
    near, changed = limit_pose_step(shifted(cur, dx=0.01), cur, 0.05, math.radians(20))
    assert not changed and near[0] == pytest.approx(0.01)


def _first_tick(ik: IkModel, **cfg: object) -> tuple[WholeBodyController, np.ndarray]:
    ctrl, plant, start = make(ik, **cfg)
    ctrl.set_target(target(1, 0, start.ee_left, start.ee_right), received_ns=0)
    ctrl.step(plant.state(0), 0)
    return ctrl, start.ee_left


@pytest.mark.parametrize("mode", ["clamp", "reject"])
def test_a_target_30_cm_away_is_clamped_or_rejected_and_counted(ik: IkModel, mode: str) -> None:
    ctrl, left = _first_tick(ik, target_step={"mode": mode})
    far = shifted(left, dz=0.3)
    accepted = ctrl.set_target(target(2, 100 * MS, far, far), received_ns=100 * MS)
    if mode == "reject":
        assert not accepted and ctrl.counters["target_step_rejected"] == 1
        return
    assert accepted and ctrl.counters["target_step_clamped"] == 1
    goal = ctrl.interp.goal
    assert goal is not None
    assert goal.ee_left[2] - left[2] == pytest.approx(0.05, abs=1e-9)


def test_a_late_target_starts_its_interpolation_when_received() -> None:
    """Received 50 ms after its start_ns: the goal moves from where the command was, over the full duration,
    instead of jumping half a segment (the paper's and the authors' t0 = receive time)."""
    it = TargetInterpolator()
    p0 = np.array([0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    it.push(target(1, 0, p0, p0), 0)
    it.push(target(2, 100 * MS, shifted(p0, dx=0.1), p0), 150 * MS)  # arrives 50 ms late
    assert it.sample(150 * MS).ee_left[0] == pytest.approx(0.0)  # no jump at reception
    assert it.sample(200 * MS).ee_left[0] == pytest.approx(0.05)
    assert it.sample(250 * MS).ee_left[0] == pytest.approx(0.1)
    assert it.segment == (150 * MS, 100 * MS)


@pytest.mark.parametrize("preset", sorted(PAPER))
def test_each_preset_weight_reaches_its_own_task(ik: IkModel, preset: str) -> None:
    """Read the cost vectors back out of the built QP and compare them with the paper's table, per DoF: a
    swapped w_nom_torso / w_nom_arm, or w_base_pos on yaw, fails here."""
    cfg = WbcConfig(preset=preset)  # type: ignore[arg-type]
    c = WholeBodyController(cfg, ik)
    want = PAPER[preset]
    torso = [ik.dof_of(j) for j in BODY_JOINTS if j.startswith("torso_")]
    arms = [ik.dof_of(j) for j in BODY_JOINTS if "_arm_" in j]
    bx, by, byaw = ik.base_dofadr
    nom, cur = np.asarray(c.nominal.cost), np.asarray(c.current.cost)
    np.testing.assert_array_equal(nom[torso], want["w_nom_torso"])
    np.testing.assert_array_equal(nom[arms], want["w_nom_arm"])
    assert not nom[[bx, by, byaw]].any()
    np.testing.assert_array_equal(cur[torso + arms], want["w_curr"])
    assert (cur[bx], cur[by], cur[byaw]) == (want["w_base_pos"], want["w_base_pos"], want["w_base_ori"])
    for task in (c.ee_left, c.ee_right):
        np.testing.assert_array_equal(task.cost, [1e4] * 6)  # w_p = w_o = 1e4 in every preset
    np.testing.assert_array_equal(c.com.cost, [1e5, 1e5])
    assert load_preset(preset)["weights"]["b_xy"] == [0.08, 0.08]


def test_the_damping_reaches_the_solver(ik: IkModel, monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[float] = []
    orig = mink.solve_ik

    def spy(*a: object, **kw: object) -> object:
        seen.append(float(kw["damping"]))  # type: ignore[arg-type]
        return orig(*a, **kw)  # type: ignore[arg-type]

    monkeypatch.setattr(mink, "solve_ik", spy)
    _first_tick(ik, damping=3e-6)
    assert seen == [3e-6]


def test_out_of_reach_counts_a_hand_just_past_the_sphere_and_not_one_inside(ik: IkModel) -> None:
    """At the boundary: a target at the reach radius plus the base's travel in the segment is counted only once
    it lies beyond it (one hand suffices)."""
    ctrl, plant, start = make(ik)
    ctrl.set_target(target(1, 0, start.ee_left, start.ee_right), received_ns=0)
    ctrl.step(plant.state(0), 0)
    reach = ctrl.reach["left"]
    data = ctrl.configuration.data
    centre = reach.centre_in(data.xpos[ik.base_body_id], data.xmat[ik.base_body_id].reshape(3, 3))
    horizon_s = 0.1 + ctrl.dt  # a segment received at its start, plus one tick
    limit = reach.radius + ctrl.cfg.base_max_linear * horizon_s
    u = (start.ee_left[:3] - centre) / np.linalg.norm(start.ee_left[:3] - centre)
    inside = start.ee_left.copy()
    inside[:3] = centre + (limit - 0.01) * u
    outside = start.ee_left.copy()
    outside[:3] = centre + (limit + 0.01) * u
    ctrl.set_target(target(2, 100 * MS, inside, start.ee_right), received_ns=100 * MS)
    assert ctrl.counters["targets_out_of_reach"] == 0
    ctrl.set_target(target(3, 200 * MS, outside, start.ee_right), received_ns=200 * MS)
    assert ctrl.counters["targets_out_of_reach"] == 1


def test_a_first_target_out_of_reach_is_counted_at_the_first_tick(ik: IkModel) -> None:
    """Received before any state (nothing to compare with yet): checked when the first state arrives."""
    ctrl, plant, start = make(ik, target_step={"mode": "off"})
    ctrl.set_target(target(1, 0, shifted(start.ee_left, dx=10.0), start.ee_right), received_ns=0)
    assert ctrl.counters["targets_out_of_reach"] == 0
    ctrl.step(plant.state(0), 0)
    assert ctrl.counters["targets_out_of_reach"] == 1
