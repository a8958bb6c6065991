"""The grippers hold what they pinch (friction, as in the robot sim), and their tags report the real opening."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
import pytest

from hommi.data.iphone import tags as tagmod
from simhuman import mjcf
from simhuman.motion import MotionConfig, Operator, human_motion, upsample
from simhuman.rig import CameraSizes, CapRig, GripperRig
from simhuman.world import PHYSICS_DT_S, World
from tests.demos.plans import pinch_and_lift, tcp_down
from tests.demos.scene import BlockScene


@pytest.fixture(scope="module")
def world() -> World:
    sizes = CameraSizes(head_main=(320, 240), wrist_main=(160, 120), ultrawide=(640, 480))
    w = World.build(BlockScene(), GripperRig(), CapRig(), sizes)
    yield w
    w.close()


def _reset(w: World) -> None:
    mujoco.mj_resetData(w.model, w.data)
    w.scene.randomize(w.model, w.data, np.random.default_rng(0))


def test_a_pinched_fold_is_carried_and_released(world: World) -> None:
    _reset(world)
    plan = pinch_and_lift(world.scene)
    cfg = MotionConfig(sync_sway_s=0.0, hand_tremor_m=0.0)
    m = upsample(
        human_motion(plan, Operator(height_m=1.67), CapRig(), cfg, np.random.default_rng(0)),
        np.arange(0, plan.t[-1], PHYSICS_DT_S),
    )
    for side, T in (("left", m.T_left[0]), ("right", m.T_right[0])):
        world.hold_fingers(side, 0.075)
        world.place_gripper(side, T)
    world.forward()
    z0 = world.scene.state(world.model, world.data).poses["block"][2]
    zs, openings = [], []
    for k in range(m.t.size):
        world.set_gripper("left", m.T_left[k], float(m.widths[k, 0]))
        world.set_gripper("right", m.T_right[k], float(m.widths[k, 1]))
        world.set_cap(m.T_cap_I[k])
        world.step()
        zs.append(world.scene.state(world.model, world.data).poses["block"][2])
        openings.append(world.opening("left"))
    zs, openings = np.array(zs), np.array(openings)
    t = m.t
    held = (t > 4.5) & (t < 4.8)
    assert zs[held].min() > z0 + 0.13, zs[held].min() - z0  # lifted 15 cm with the hand
    assert 0.010 < openings[held].mean() < 0.017  # stopped by the 16 mm fold, squeezing it
    assert zs[-1] < z0 + 0.01  # dropped back on the table after opening


@pytest.mark.parametrize("opening", [0.0, 0.02, 0.05, 0.085])
def test_the_ultrawide_sees_both_tags_at_the_true_opening(world: World, opening: float) -> None:
    _reset(world)
    T = tcp_down(np.array([0.4, 0.6, 1.1]), 40.0)
    world.place_gripper("left", T)
    world.hold_fingers("left", opening)
    world.forward()
    img = world.render_rgb(mjcf.ultrawide_camera("left"), world.sizes.ultrawide)
    K = world.rig.K_ultrawide(world.sizes.ultrawide)
    det = tagmod.detect_tags(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), tagmod.make_detector(), K)
    a, b = world.rig.tag_ids("left")
    assert set(det) == {a, b}
    raw = det[b][0] - det[a][0]
    assert abs(raw - (opening + 2 * world.rig.tag_outset_m)) < 0.0015, raw
    for v in det.values():
        assert abs(v[2] - world.rig.mount_calibration.artag_z_m) < 0.005
