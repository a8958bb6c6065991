"""The IK model built with MjSpec: its joints, collision proxies and pairs, and the torso-offset Jacobian."""

from __future__ import annotations

import math

import mink
import mujoco
import numpy as np
import pytest

from common.errors import ModelError
from common.robot_model import BODY_JOINTS, HEAD, PLANAR_BASE, arm_reach, load_spec
from services.wbc.collision_proxies import PROXIES, PROXY_COLLISION_BIT
from services.wbc.ik_model import IkModel, _neck_geometry
from services.wbc.plant import READY_POSE
from services.wbc.tasks import TorsoOffset


def _ready_q(ik: IkModel, base: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    body = np.array([READY_POSE.get(j, 0.0) for j in BODY_JOINTS])
    return ik.q_from(np.array(base), body)


def test_joints_are_planar_base_torso_and_arms_only(ik: IkModel) -> None:
    m = ik.model
    names = [m.joint(i).name for i in range(m.njnt)]
    assert sorted(names) == sorted(PLANAR_BASE + BODY_JOINTS)
    assert m.nv == 23 and m.nq == 23
    assert not any(n in names for n in (*HEAD, "wheel_fr", "gripper_finger_l1", "world_j"))
    assert m.neq == 0 and m.nu == 0 and m.nmesh == 0
    for j in BODY_JOINTS:
        assert m.jnt_limited[m.joint(j).id], j


def test_index_arrays_address_the_right_joints(ik: IkModel) -> None:
    m = ik.model
    for k, j in enumerate(BODY_JOINTS):
        assert m.jnt_qposadr[m.joint(j).id] == ik.body_qadr[k]
        assert ik.dof_of(j) == ik.body_dofadr[k]
        lo, hi = m.jnt_range[m.joint(j).id]
        assert (ik.body_lower[k], ik.body_upper[k]) == (lo, hi)
    with pytest.raises(ModelError, match="not in the IK model"):
        ik.dof_of("head_0")


def test_only_proxies_collide_and_pairs_survive_minks_filters(ik: IkModel) -> None:
    m = ik.model
    assert m.ngeom == len(PROXIES)
    assert all(m.geom_contype[g] == PROXY_COLLISION_BIT == m.geom_conaffinity[g] for g in range(m.ngeom))
    lim = mink.CollisionAvoidanceLimit(m, ik.collision_pairs(), 0.85, 0.01, 0.02)
    n = len(lim.geom_id_pairs)
    # body(7) x arm(8: links, fingers, wrist camera) twice plus arm x arm, minus the parent/child pairs mink
    # drops (shoulders vs chest/head).
    assert 150 <= n <= 2 * 7 * 8 + 8 * 8
    groups = {m.geom(g).name: grp for grp, names in ik.proxy_groups.items() for g in [m.geom(x).id for x in names]}
    kinds = {tuple(sorted((groups[m.geom(a).name], groups[m.geom(b).name]))) for a, b in lim.geom_id_pairs}
    assert kinds == {("body", "left_arm"), ("body", "right_arm"), ("left_arm", "right_arm")}


def test_the_models_own_collision_class_yields_no_pairs(full_model: mujoco.MjModel) -> None:
    """The pitfall the proxies exist for: class ``collision`` has conaffinity 0, so mink keeps 0 pairs."""
    m = full_model
    body_of = {m.body(i).name: i for i in range(m.nbody)}

    def meshes(body: str) -> list[int]:
        return [g for g in range(m.ngeom) if m.geom_bodyid[g] == body_of[body] and m.geom_group[g] == 3]

    torso = meshes("link_torso_5") + meshes("link_torso_2")
    arm = meshes("link_left_arm_3") + meshes("link_left_arm_5")
    assert torso and arm
    assert len(mink.CollisionAvoidanceLimit(m, [(torso, arm)]).geom_id_pairs) == 0


def test_ready_pose_proxies_are_clear_of_d_safe(ik: IkModel) -> None:
    cfg = mink.Configuration(ik.model, _ready_q(ik))
    lim = mink.CollisionAvoidanceLimit(ik.model, ik.collision_pairs(), 0.85, 0.01, 0.02)
    ft = np.zeros(6)
    d = min(mujoco.mj_geomDistance(ik.model, cfg.data, a, b, 1.0, ft) for a, b in lim.geom_id_pairs)
    assert 0.01 < d < 0.05  # the shoulders sit close to the chest by design of the vendor capsules


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_torso_offset_jacobian_matches_finite_differences(ik: IkModel, seed: int) -> None:
    rng = np.random.default_rng(seed)
    q = _ready_q(ik, (rng.normal(), rng.normal(), rng.uniform(-math.pi, math.pi)))
    q[ik.body_qadr] += rng.uniform(-0.3, 0.3, len(BODY_JOINTS))
    cfg = mink.Configuration(ik.model, q)
    off = TorsoOffset(ik)
    off.ensure(cfg)
    J, d0 = off.jacobian.copy(), off.offset.copy()
    eps = 1e-6
    num = np.zeros_like(J)
    for i in range(ik.nv):
        v = np.zeros(ik.nv)
        v[i] = 1.0
        cfg2 = mink.Configuration(ik.model, cfg.integrate(v, eps))
        num[:, i] = (off.value(cfg2) - d0) / eps
    np.testing.assert_allclose(J, num, atol=1e-5)
    # Base translation and yaw do not move the torso relative to the base (in the base frame).
    np.testing.assert_allclose(J[:, ik.base_dofadr], 0.0, atol=1e-9)
    assert np.abs(J[:, [ik.dof_of(f"torso_{i}") for i in (1, 2, 3)]]).max() > 0.1


def test_ready_pose_torso_is_over_the_base(ik: IkModel) -> None:
    cfg = mink.Configuration(ik.model, _ready_q(ik, (1.0, -2.0, 0.7)))
    np.testing.assert_allclose(TorsoOffset(ik).value(cfg), [0.0, 0.0], atol=1e-4)


def test_neck_layout_is_checked(mjcf_path: object) -> None:
    spec, nm = load_spec(str(mjcf_path))
    g = _neck_geometry(spec, nm)
    assert (g.pan_body, g.tilt_body) == ("link_head_1", "link_head_2")
    spec.joint("head_1").axis = np.array([1.0, 0.0, 0.0])
    with pytest.raises(ModelError, match="head_1 axis"):
        _neck_geometry(spec, nm)


def test_wrist_camera_and_head_bracket_proxies_cover_the_camera_mounts(ik: IkModel) -> None:
    """The wrist camera proxy contains the camera centre of the sim/robot mount (common.robot_model), and the
    head sphere contains both stereo camera centres at every neck angle (it is centred on the pivot)."""
    from common.robot_model import HEAD_CAMERA_POS, WRIST_CAMERA_POS
    from services.wbc.collision_proxies import HEAD_RADIUS

    m = ik.model
    for side in ("left", "right"):
        g = m.geom(f"wbc_proxy_{side}_wrist_camera")
        assert m.body(int(g.bodyid[0])).name == f"link_{side}_arm_6"
        np.testing.assert_allclose(g.pos, WRIST_CAMERA_POS)
    for dy in (-0.05, 0.05):  # the pair's baseline is 0.10 m
        assert np.linalg.norm(np.add(HEAD_CAMERA_POS, (0.0, dy, 0.0))) + 0.02 < HEAD_RADIUS


@pytest.mark.parametrize("site", ["tcp_left", "tcp_right"])
def test_arm_reach_bounds_every_configuration_and_is_tight(ik: IkModel, site: str) -> None:
    """``arm_reach`` from the model's chain: no sampled configuration (any base pose, joints anywhere in their
    ranges) puts the TCP outside the sphere, and the farthest sample comes within 10 % of its radius (a bound
    twice too large would count nothing)."""
    m = ik.model
    reach = arm_reach(m, ik.names.base_body, site)
    assert 1.5 < reach.radius < 2.5 and reach.centre[2] > 0.0
    data = mujoco.MjData(m)
    rng = np.random.default_rng(7)
    sid = m.site(site).id
    farthest = 0.0
    for _ in range(2000):
        data.qpos[:] = ik.q_from(rng.uniform(-3.0, 3.0, 3), rng.uniform(ik.body_lower, ik.body_upper))
        mujoco.mj_kinematics(m, data)
        c = reach.centre_in(data.xpos[ik.base_body_id], data.xmat[ik.base_body_id].reshape(3, 3))
        farthest = max(farthest, float(np.linalg.norm(data.site_xpos[sid] - c)))
    assert farthest <= reach.radius
    assert farthest > 0.9 * reach.radius, (farthest, reach.radius)


def test_arm_reach_rejects_an_unbounded_chain() -> None:
    spec = mujoco.MjSpec()
    base = spec.worldbody.add_body(name="base")
    arm = base.add_body(name="arm", pos=[0.0, 0.0, 0.5])
    arm.add_joint(name="ball", type=mujoco.mjtJoint.mjJNT_BALL)
    arm.add_site(name="tcp", pos=[0.3, 0.0, 0.0])
    arm.add_geom(size=[0.01, 0.0, 0.0])
    with pytest.raises(ModelError, match="ball"):
        arm_reach(spec.compile(), "base", "tcp")
