"""The robot in 3D: MJCF meshes per body, and forward kinematics at a measured state that agree with the sim."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from common.robot_model import TCP_LEFT_SITE, TCP_RIGHT_SITE
from viz.robot import RobotKinematics
from viz.shapes import box_mesh, capsule_mesh, cylinder_mesh, ellipsoid_mesh


@pytest.fixture(scope="module")
def kin(mjcf_path: object) -> RobotKinematics:
    return RobotKinematics()


def test_meshes_cover_the_visible_bodies_with_coloured_triangles(kin: RobotKinematics) -> None:
    meshes = kin.meshes()
    names = {m.body for m in meshes}
    assert {"base", "link_torso_5", "link_left_arm_6", "link_right_arm_6", "link_head_2"} <= names
    faces = sum(len(m.mesh.faces) for m in meshes)
    assert 10_000 < faces < 200_000, faces  # the repository's decimated meshes: ~20k
    for m in meshes:
        assert m.mesh.faces.max() < len(m.mesh.vertices)
        assert m.mesh.colors is not None and m.mesh.colors.shape == (len(m.mesh.vertices), 4)


def test_kinematics_at_a_sim_state_put_the_tcps_where_the_sim_measured_them(kin: RobotKinematics) -> None:
    from services.sim import SimConfig, SimPlant

    plant = SimPlant(SimConfig(scene="empty"))
    rng = np.random.default_rng(3)
    q = plant.q() + rng.uniform(-0.3, 0.3, plant.q().shape)
    plant.set_joint_positions(dict(zip(plant.state().joint_names, q, strict=True)))
    plant.set_base_pose(1.2, -0.4, 0.7)
    st = plant.state()
    kin.set_state(st)
    m, d = kin.model, kin.data
    for site, ee in ((TCP_LEFT_SITE, st.ee_left), (TCP_RIGHT_SITE, st.ee_right)):
        sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, site)
        np.testing.assert_allclose(d.site_xpos[sid], ee[:3], atol=1e-6)
    poses = kin.poses(st)
    base = poses.names.index("base")
    np.testing.assert_allclose(poses.positions[base][:2], [1.2, -0.4], atol=1e-9)


def test_gripper_width_sets_the_fingers_as_the_sim_does(kin: RobotKinematics) -> None:
    """Each finger gets half the width, signed by its joint range (the sim's convention). The right gripper
    opens by the width. (In the shared MJCF the left gripper's second finger lacks the 180 degree turn the right
    one has, so the left fingers slide the same way: in the sim and here alike.)"""
    from tests.viz import synth

    def finger_gap(width: float) -> float:
        p = kin.poses(synth.state(0, widths=(width, width)))
        i, j = p.names.index("ee_finger_r1"), p.names.index("ee_finger_r2")
        return float(np.linalg.norm(p.positions[i] - p.positions[j]))

    assert finger_gap(0.08) - finger_gap(0.0) == pytest.approx(0.08, abs=1e-6)
    kin.set_state(synth.state(0, widths=(0.06, 0.02)))
    q = kin.data.qpos
    for name, want in (("gripper_finger_l1", -0.03), ("gripper_finger_l2", 0.03), ("gripper_finger_r1", -0.01)):
        j = mujoco.mj_name2id(kin.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert q[kin.model.jnt_qposadr[j]] == pytest.approx(want)


@pytest.mark.parametrize(
    "mesh",
    [box_mesh(np.array([0.1, 0.2, 0.3])), ellipsoid_mesh(np.array([0.1, 0.1, 0.2])), cylinder_mesh(0.1, 0.3)],
    ids=["box", "ellipsoid", "cylinder"],
)
def test_primitive_meshes_are_closed_and_face_outward(mesh: object) -> None:
    v = mesh.vertices.astype(np.float64)  # type: ignore[attr-defined]
    f = mesh.faces  # type: ignore[attr-defined]
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.all(np.einsum("ij,ij->i", n, v[f].mean(axis=1)) > 0)
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)  # every edge shared by two triangles: watertight


def test_capsule_spans_its_length() -> None:
    v = capsule_mesh(0.05, 0.2).vertices
    assert v[:, 2].max() == pytest.approx(0.25, abs=1e-6) and v[:, 2].min() == pytest.approx(-0.25, abs=1e-6)
