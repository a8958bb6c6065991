"""The generator with the real laundry task: the start posture is the robot's, the plan is sampled faithfully,
the human embodiment does the task physically, and a session (manifest, labels, resume) is written."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from common import action_layout as al
from common.geometry import pose7_to_T
from simhuman import generate as G
from simhuman.motion import Operator
from simhuman.record import RecordConfig
from simhuman.rig import CameraSizes

TINY = CameraSizes(head_main=(160, 120), wrist_main=(96, 72), ultrawide=(640, 480))


@pytest.fixture(scope="module")
def robot_start() -> dict[str, np.ndarray]:
    from services.sim.config import CameraConfig, CamerasConfig, JointServoConfig, SimConfig
    from services.sim.plant import SimPlant

    off = CameraConfig(enabled=False)
    cams = CamerasConfig(head=off, wrist_left=off, wrist_right=off)
    p = SimPlant(SimConfig(scene="laundry", seed=0, cameras=cams, joints=JointServoConfig(initial_posture="reach")))
    st = p.initial_state
    B = np.linalg.inv(pose7_to_T(st.pose("robot_base")))
    return {s: B @ pose7_to_T(st.pose(f"robot_tcp_{s}")) for s in ("left", "right")}


def test_start_hands_are_the_robots_reach_posture_held_upright(robot_start: dict[str, np.ndarray]) -> None:
    start = G.StartPosture()
    for side in ("left", "right"):
        H, R = start.tcp(side), robot_start[side]
        assert np.linalg.norm(H[:3, 3] - R[:3, 3]) < 0.002, (side, H[:3, 3], R[:3, 3])
        assert np.allclose(H[:3, 2], R[:3, 2], atol=0.01)  # same approach axis
        assert H[:3, 1] @ np.array([0.0, 0.0, 1.0]) > 0.5  # phone (TCP +y) on top: held upright
    # right hand: the robot's own orientation; left hand: the robot's rolled half a turn about the approach axis
    assert np.allclose(start.tcp("right")[:3, :3], robot_start["right"][:3, :3], atol=0.01)
    assert np.allclose(start.tcp("left")[:3, :2], -robot_start["left"][:3, :2], atol=0.01)


def test_sample_plan_matches_the_plans_own_actions() -> None:
    from common.geometry import T_to_pose7
    from tasks import get_task
    from tasks.laundry import sample_layout
    from tasks.scene_state import SceneState

    lay = sample_layout(np.random.default_rng(3))
    poses = {k: T_to_pose7(getattr(lay, k).T(z)) for k, z in (("table", 0.0), ("bin", 0.0), ("cloth", lay.cloth_z))}
    head = G._head_pose(tuple(lay.start), Operator(height_m=1.67), G.GenerateConfig())
    st = G.initial_state(SceneState(poses), tuple(lay.start), G.StartPosture(), head)
    plan = get_task("laundry").expert_plan(st, 2_000_000_000)
    plan.t0_ns = 0
    t = np.arange(0.0, 2.0 + plan.duration_s + 1.0, 0.05)
    s = G.sample_plan(plan, t, 2.0)
    a = plan.sample(np.round((t - 2.0) * 1e9).astype(np.int64))
    T_l, T_r, look, w = al.unpack(a)
    assert np.allclose(s.T_left, T_l) and np.allclose(s.T_right, T_r) and np.allclose(s.look_at, look)
    assert np.allclose(s.widths, np.clip(w, 0, None))
    # the base follows the keyframes: at each keyframe time it is that keyframe's base
    for k in plan.keyframes[1:]:
        i = int(np.argmin(np.abs(t - 2.0 - k.t_s)))
        if abs(t[i] - 2.0 - k.t_s) < 1e-6:
            assert np.allclose(s.base[i], (k.base.x, k.base.y, k.base.yaw), atol=1e-6)
    assert s.phase[0] == plan.keyframes[0].phase and s.phase[-1] == plan.keyframes[-1].phase


@pytest.mark.integration
@pytest.mark.parametrize("seed", [3, 11])
def test_the_human_embodiment_does_the_laundry_task(seed: int) -> None:
    """Physics only (no rendering): the person's motion along the expert plan puts the cloth in the bin."""
    cfg = G.GenerateConfig(n=1, record=RecordConfig(sizes=TINY))
    G._init(cfg, G._default_scene)
    try:
        w, task = G._W.world, G._W.task
        op = Operator(height_m=1.82)
        mujoco.mj_resetData(w.model, w.data)
        sp = w.scene.randomize(w.model, w.data, np.random.default_rng(seed))
        base = (sp.x, sp.y, sp.yaw)
        w.forward()
        st0 = G.initial_state(w.scene.state(w.model, w.data), base, cfg.start, G._head_pose(base, op, cfg))
        rc = cfg.record
        plan = task.expert_plan(st0, round(rc.lead_in_s * 1e9))
        plan.t0_ns = 0
        m = G.motion_on_grid(plan, rc.lead_in_s + plan.duration_s + rc.settle_s, op, rc, np.random.default_rng(1))
        for side, T in (("left", m.T_left[0]), ("right", m.T_right[0])):
            w.hold_fingers(side, cfg.start.opening_m)
            w.place_gripper(side, T)
        w.forward()
        z_max = 0.0
        cloth = w.model.body("cloth").id
        for k in range(m.t.size):
            kk = min(k + 2, m.t.size - 1)
            for i, side in enumerate(("left", "right")):
                w.set_gripper(side, (m.T_left, m.T_right)[i][kk], float(m.widths[k, i]))
            w.set_cap(m.T_cap_I[k])
            w.step()
            z_max = max(z_max, float(w.data.xpos[cloth][2]))
        v = task.success(w.scene.state(w.model, w.data))
        assert z_max > 0.85 and v.success, v.detail
    finally:
        G._W.world.close()


@pytest.mark.integration
def test_a_session_is_written_labelled_and_resumable(tmp_path, monkeypatch) -> None:
    out = tmp_path / "export"
    cfg = G.GenerateConfig(n=1, seed0=11, record=RecordConfig(sizes=TINY, session="t"))
    from tasks import laundry

    monkeypatch.setattr(laundry, "success", lambda state: type("V", (), {"success": False, "detail": {"x": 1.0}})())
    rows = list(G.generate(cfg, out, progress=False))
    assert len(rows) == 1 and rows[0]["seed"] == 11 and rows[0]["success"] is False  # labelled, not hidden
    assert rows[0]["operator_height_m"] in (1.67, 1.82) and set(rows[0]["files"]) == {"left", "right", "head"}
    man = [json.loads(x) for x in (out / G.MANIFEST).read_text().splitlines()]
    assert man == rows
    head = json.loads(Path(rows[0]["files"]["head"]).read_text())
    assert head["simulation"]["success"] is False and head["simulation"]["seed"] == 11
    assert math.isclose(head["simulation"]["planDurationS"], rows[0]["plan_s"], abs_tol=1e-3)
    assert len(list(out.rglob("*grippercalibration_*.json"))) == 2
    assert list(G.generate(cfg, out, progress=False)) == []  # resumed: nothing new
