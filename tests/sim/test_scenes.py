"""Task scenes: seeded layouts, physically settled starts, and success predicates on scripted states."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np
import pytest

from common.errors import ConfigError
from services.sim.plant import SimPlant
from services.sim.scenes import SCENES, make_scene
from services.sim.scenes.base import free_qpos, mocap_id, yaw_quat
from tasks import delivery as dl
from tasks import laundry as ld
from tasks import tablescape as ts
from tests.sim.conftest import sim_config

_PLANTS: dict[str, SimPlant] = {}


@pytest.fixture(scope="module")
def plants() -> Iterator[dict[str, SimPlant]]:
    yield _PLANTS
    for p in _PLANTS.values():
        p.close()
    _PLANTS.clear()


def _plant(plants: dict[str, SimPlant], scene: str, seed: int = 0) -> SimPlant:
    if scene not in plants:
        plants[scene] = SimPlant(sim_config(scene=scene))
    p = plants[scene]
    p.reset(seed)
    return p


def _place(p: SimPlant, body: str, pos: tuple[float, float, float], yaw: float = 0.0) -> None:
    q = free_qpos(p.model, body)
    p.data.qpos[q : q + 3] = pos
    p.data.qpos[q + 3 : q + 7] = yaw_quat(yaw)
    p.data.qvel[:] = 0.0
    mujoco.mj_forward(p.model, p.data)


def _local_to_world(p: SimPlant, mocap_body: str, local: tuple[float, float, float]) -> tuple[float, float, float]:
    m = mocap_id(p.model, mocap_body)
    R = np.zeros(9)
    mujoco.mju_quat2Mat(R, p.data.mocap_quat[m])
    w = p.data.mocap_pos[m] + R.reshape(3, 3) @ np.array(local)
    return float(w[0]), float(w[1]), float(w[2])


def _yaw(p: SimPlant, mocap_body: str) -> float:
    q = p.data.mocap_quat[mocap_id(p.model, mocap_body)]
    return float(2 * np.arctan2(q[3], q[0]))


def test_unknown_scene_lists_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match="valid: 'delivery', 'empty', 'laundry', 'tablescape'"):
        make_scene("kitchen")


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_layout_is_seeded(plants: dict[str, SimPlant], scene: str) -> None:
    """Same seed -> the same layout and start pose; another seed -> a different one (except the empty scene)."""
    p = _plant(plants, scene, seed=3)
    a = (p.data.qpos.copy(), p.data.mocap_pos.copy())
    p.reset(3)
    np.testing.assert_array_equal(p.data.qpos, a[0])
    np.testing.assert_array_equal(p.data.mocap_pos, a[1])
    p.reset(4)
    if scene != "empty":
        assert not np.array_equal(p.data.qpos, a[0])


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_start_is_settled_and_not_yet_a_success(plants: dict[str, SimPlant], scene: str) -> None:
    """After 0.3 s without commands nothing has fallen over or flown off, and the task is not done."""
    for seed in (0, 1):
        p = _plant(plants, scene, seed)
        q0 = p.data.qpos.copy()
        for _ in range(30):
            p.step()
        free = [j for j in range(p.model.njnt) if p.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        for j in free:
            a = p.model.jnt_qposadr[j]
            assert np.abs(p.data.qpos[a : a + 3] - q0[a : a + 3]).max() < 0.01, p.model.joint(j).name
            d = p.model.jnt_dofadr[j]
            assert np.abs(p.data.qvel[d : d + 3]).max() < 0.05
        assert not p.evaluate().success


def test_laundry_bin_is_lower_than_the_table_and_on_both_sides(plants: dict[str, SimPlant]) -> None:
    assert ld.BIN_H < ld.TABLE_H
    sides = set()
    for seed in range(8):
        p = _plant(plants, "laundry", seed)
        y = p.data.mocap_pos[mocap_id(p.model, "bin")][1]
        sides.add(float(np.sign(y)))
        assert abs(y) > 1.0  # beside the robot, not in front
    assert sides == {-1.0, 1.0}


def test_laundry_predicate(plants: dict[str, SimPlant]) -> None:
    p = _plant(plants, "laundry")
    assert not p.evaluate().success  # cloth on the table
    _place(p, "cloth", _local_to_world(p, "bin", (0.05, -0.05, 0.05)))
    ev = p.evaluate()
    assert ev.success, ev.detail
    _place(p, "cloth", _local_to_world(p, "bin", (0.05, -0.05, ld.BIN_H + 0.1)))  # held above the bin
    assert not p.evaluate().success
    _place(p, "cloth", _local_to_world(p, "bin", (ld.BIN_INNER_HALF[0] + 0.1, 0.0, 0.05)))  # beside it
    assert not p.evaluate().success


def test_delivery_room_and_start_are_randomised(plants: dict[str, SimPlant]) -> None:
    starts = []
    for seed in range(6):
        p = _plant(plants, "delivery", seed)
        s = p.start_pose
        starts.append((s.x, s.y, s.yaw))
        assert max(abs(s.x), abs(s.y)) < dl.ROOM_HALF - 1.0
        x, y = p.data.mocap_pos[mocap_id(p.model, "trolley")][:2]
        assert np.hypot(x - s.x, y - s.y) >= dl.MIN_TROLLEY_DIST
        np.testing.assert_allclose(p.base_pose()[:2], (s.x, s.y))
    assert len({round(y, 3) for *_, y in starts}) == 6


def test_delivery_predicate(plants: dict[str, SimPlant]) -> None:
    p = _plant(plants, "delivery")
    assert not p.evaluate().success  # box on its stand
    top = dl.TROLLEY_H + dl.BOX_HALF[2]
    _place(p, "box", _local_to_world(p, "trolley", (0.05, 0.02, top)), _yaw(p, "trolley"))
    ev = p.evaluate()
    assert ev.success, ev.detail
    d = p.model.jnt_dofadr[p.model.body_jntadr[p.model.body("box").id]]
    p.data.qvel[d] = 0.5  # still sliding
    assert not p.evaluate().success
    _place(p, "box", _local_to_world(p, "trolley", (0.05, 0.02, top + 0.2)))  # held above it
    assert not p.evaluate().success
    _place(p, "box", _local_to_world(p, "trolley", (0.0, dl.TROLLEY_HALF[1] + 0.3, dl.BOX_HALF[2])))  # floor
    assert not p.evaluate().success
    # on the trolley but still in the robot's hand: not yet delivered
    tcp = p.data.site_xpos[p.idx.tcp_sites[0]]
    _place(p, "box", (tcp[0], tcp[1], tcp[2] - dl.BOX_HALF[2] - 0.02), _yaw(p, "trolley"))
    ev = p.evaluate()
    assert ev.detail["hand_clearance"] < dl.MIN_HAND_CLEARANCE and not ev.success


def _lay_mat(p: SimPlant, fold: float, local_x: float = -0.2) -> None:
    """Mat panel A flat at ``local_x`` in the table frame, fold angle ``fold``."""
    _place(p, "mat", _local_to_world(p, "table", (local_x, 0.0, ts.TABLE_H + ts.PANEL_HALF[2])), _yaw(p, "table"))
    p.data.qpos[p.model.joint("mat_fold").qposadr[0]] = fold
    mujoco.mj_forward(p.model, p.data)


def test_tablescape_predicate(plants: dict[str, SimPlant]) -> None:
    p = _plant(plants, "tablescape")
    ev = p.evaluate()
    assert not ev.success and ev.detail["fold_deg"] == pytest.approx(180.0)  # starts folded
    _lay_mat(p, 0.0)
    ev = p.evaluate()
    assert ev.success, ev.detail
    _lay_mat(p, np.deg2rad(30.0))  # not unfolded
    assert not p.evaluate().success
    _lay_mat(p, 0.0, local_x=ts.TABLE_HALF[0] - 0.1)  # the unfolded half hangs off the far edge
    assert not p.evaluate().detail["on_table"]
    _lay_mat(p, 0.0)
    # Hands not retracted: put the left TCP on the mat.
    tcp = p.data.site_xpos[p.idx.tcp_sites[0]]
    _place(p, "mat", (tcp[0] - 0.05, tcp[1], tcp[2] - ts.PANEL_HALF[2] - 0.01), _yaw(p, "table"))
    p.data.qpos[p.model.joint("mat_fold").qposadr[0]] = 0.0
    mujoco.mj_forward(p.model, p.data)
    ev = p.evaluate()
    assert ev.detail["hand_clearance"] < ts.MIN_HAND_CLEARANCE and not ev.success


def test_tablescape_mat_unfolds_under_gravity_when_lifted_past_vertical(plants: dict[str, SimPlant]) -> None:
    """The hinge proxy behaves like a mat: tipped past upright, the top panel falls open and lies flat."""
    p = _plant(plants, "tablescape")
    p.data.qpos[p.model.joint("mat_fold").qposadr[0]] = np.deg2rad(80.0)
    mujoco.mj_forward(p.model, p.data)
    for _ in range(150):
        p.step()
    ev = p.evaluate()
    assert ev.detail["fold_deg"] < 10.0 and ev.detail["max_rest_gap"] < ts.MAX_REST_GAP, ev.detail
