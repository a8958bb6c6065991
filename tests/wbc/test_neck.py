"""The look-at neck: the paper's construction by hand (incl. the degenerate case), analytic head_0/head_1
against the full model's forward kinematics, and the neck's position and velocity limits."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from common.geometry import look_at_rotation
from common.robot_model import BODY_JOINTS, HEAD_CAMERA_POS, HEAD_SITE
from services.wbc.ik_model import IkModel
from services.wbc.neck import R_LINK_CAMERA, NeckController, NeckLimits, head_rotation, neck_angles_for
from services.wbc.plant import READY_POSE


def test_look_at_construction_by_hand() -> None:
    c = np.array([0.0, 0.0, 1.3])
    target = np.array([2.0, 0.0, 1.3 - 2.0])  # 45 deg down, straight ahead
    R_cur = R_LINK_CAMERA  # head at zero angles: camera x = -y_world (right), z = +x_world (forward)
    R = look_at_rotation(c, target, R_cur)
    d = np.array([1.0, 0.0, -1.0]) / math.sqrt(2.0)
    x = np.array([0.0, -1.0, 0.0])  # current x-axis, already orthogonal to d
    np.testing.assert_allclose(R[:, 2], d, atol=1e-12)
    np.testing.assert_allclose(R[:, 0], x, atol=1e-12)
    np.testing.assert_allclose(R[:, 1], np.cross(d, x), atol=1e-12)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)


def test_look_at_degenerate_case_uses_world_up() -> None:
    """Looking along the current x-axis: the projection vanishes and world up replaces it."""
    c = np.zeros(3)
    R_cur = np.eye(3)
    R = look_at_rotation(c, np.array([5.0, 0.0, 0.0]), R_cur)
    np.testing.assert_allclose(R[:, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(R[:, 0], [0, 0, 1], atol=1e-12)  # world up, projected (already orthogonal)
    np.testing.assert_allclose(R[:, 1], [0, -1, 0], atol=1e-12)  # y = d x x_hat = e_x x e_z = -e_y
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_look_at_coincident_point_is_counted_and_holds_the_neck() -> None:
    ctl = NeckController(NeckLimits(np.array([-0.5, -0.3]), np.array([0.5, 1.5]), np.array([3.0, 3.0])), 0.01)
    q = ctl.desired(np.zeros(3), np.eye(3), np.array([0.2, 0.1]), np.zeros(3))
    np.testing.assert_allclose(q, [0.2, 0.1])
    assert ctl.degenerate == 1


@pytest.mark.parametrize(
    ("look_at", "degenerate"), [((0.0, 0.0, 0.0), 1), ((0.05, 0.0, 0.02), 1), ((0.5, 0.0, 0.0), 0)]
)
def test_look_at_point_inside_the_camera_centre_sphere_is_counted(
    look_at: tuple[float, float, float], degenerate: int
) -> None:
    """Aimed from the camera centre (0.06, 0, 0.05) m off the pivot: a point at the pivot, or anywhere nearer to
    it than the camera centre, cannot be looked at; counted, the neck keeps its angles. 0.5 m ahead can."""
    lim = NeckLimits(np.array([-0.5, -0.3]), np.array([0.5, 1.5]), np.array([3.0, 3.0]))
    ctl = NeckController(lim, 0.01, camera_pos=HEAD_CAMERA_POS)
    q = ctl.desired(np.zeros(3), np.eye(3), np.array([0.2, 0.1]), np.array(look_at))
    assert ctl.degenerate == degenerate
    if degenerate:
        np.testing.assert_allclose(q, [0.2, 0.1])
    else:
        assert abs(q[0]) < 1e-9 and q[1] > 0.0  # straight ahead, down to the pivot height (the camera sits above)


@pytest.mark.parametrize(
    "look_at",
    [(2.0, 0.0, 1.3), (2.0, 0.5, 0.6), (1.0, -0.4, 0.9), (1.5, 0.3, 1.8), (0.6, 0.1, 0.2)],
)
@pytest.mark.parametrize("torso_yaw", [0.0, 0.4])
def test_analytic_neck_angles_point_the_models_head_at_the_target(
    full_model: mujoco.MjModel, ik: IkModel, look_at: tuple[float, float, float], torso_yaw: float
) -> None:
    m = full_model
    d = mujoco.MjData(m)
    for j, v in {**READY_POSE, "torso_5": torso_yaw}.items():
        d.qpos[m.joint(j).qposadr[0]] = v
    d.qpos[m.joint("base_yaw").qposadr[0]] = 0.3
    mujoco.mj_kinematics(m, d)
    pan = m.body(ik.neck.pan_body).id
    R_pan = d.xmat[pan].reshape(3, 3).copy()  # neck-pan frame does not depend on the neck angles
    c = d.site_xpos[m.site(HEAD_SITE).id].copy()
    R_t = look_at_rotation(c, np.array(look_at), head_rotation(R_pan, np.zeros(2)))
    h = neck_angles_for(R_pan, R_t)
    d.qpos[m.joint("head_0").qposadr[0]] = h[0]
    d.qpos[m.joint("head_1").qposadr[0]] = h[1]
    mujoco.mj_kinematics(m, d)
    forward = d.xmat[m.body(ik.neck.tilt_body).id].reshape(3, 3)[:, 0]  # the tilt link's x axis
    want = (np.array(look_at) - d.site_xpos[m.site(HEAD_SITE).id]) / np.linalg.norm(
        np.array(look_at) - d.site_xpos[m.site(HEAD_SITE).id]
    )
    np.testing.assert_allclose(forward, want, atol=1e-9)
    np.testing.assert_allclose(d.site_xpos[m.site(HEAD_SITE).id], c, atol=1e-12)  # head position is fixed
    # And the controller's own head frame agrees with the model's.
    R_model = d.xmat[m.body(ik.neck.tilt_body).id].reshape(3, 3)
    np.testing.assert_allclose(head_rotation(R_pan, h) @ R_LINK_CAMERA.T, R_model, atol=1e-9)


def test_positive_pitch_looks_down() -> None:
    R_t = look_at_rotation(np.zeros(3), np.array([1.0, 0.0, -1.0]), R_LINK_CAMERA)
    yaw, pitch = neck_angles_for(np.eye(3), R_t)
    assert yaw == pytest.approx(0.0) and pitch == pytest.approx(math.pi / 4)


def test_neck_command_is_clamped_and_rate_limited() -> None:
    lim = NeckLimits(np.array([-0.5, -0.35]), np.array([0.5, 1.5]), np.array([2.0, 1.0]))
    ctl = NeckController(lim, 0.01)
    far_left = np.array([0.0, 10.0, 0.0])  # yaw 90 deg: beyond the 0.5 rad limit
    q = np.zeros(2)
    for _ in range(100):
        q_new, dq = ctl.step(np.zeros(3), np.eye(3), q, far_left, q)
        assert np.all(np.abs(dq) <= lim.max_velocity + 1e-12)
        np.testing.assert_allclose(q_new, q + dq * 0.01)
        q = q_new
    np.testing.assert_allclose(q, [0.5, 0.0], atol=1e-12)  # saturated at the yaw limit
    assert ctl.step(np.zeros(3), np.eye(3), np.zeros(2), far_left, np.zeros(2))[0][0] == pytest.approx(0.02)


def test_body_joint_order_assumption() -> None:
    assert BODY_JOINTS[:6] == tuple(f"torso_{i}" for i in range(6))


@pytest.mark.parametrize("pitch_deg", [0.0, 15.0])
def test_gaze_is_aimed_from_the_camera_optical_centre(pitch_deg: float) -> None:
    """The camera's optical axis (from its centre, HEAD_CAMERA_POS in the tilt link, pitched down) passes
    through the look-at point; aiming from the pivot instead misses it by degrees at 0.6 m."""
    from common.robot_model import HEAD_CAMERA_POS
    from services.wbc.neck import NeckController, NeckLimits, rot_y, rot_z

    lim = NeckLimits(np.array([-3.0, -3.0]), np.array([3.0, 3.0]), np.array([1e3, 1e3]))
    pitch = np.radians(pitch_deg)
    ctrl = NeckController(lim, 0.01, camera_pos=HEAD_CAMERA_POS, camera_pitch=pitch)
    pivot, R_pan, look = np.array([0.1, 0.0, 1.4]), np.eye(3), np.array([0.55, 0.25, 0.9])

    def miss_deg(q: np.ndarray) -> float:
        c = ctrl.camera_centre(pivot, R_pan, q)
        axis = R_pan @ rot_z(q[0]) @ rot_y(q[1] + pitch) @ np.array([1.0, 0.0, 0.0])
        d = (look - c) / np.linalg.norm(look - c)
        return float(np.degrees(np.arccos(min(1.0, axis @ d))))

    q = ctrl.desired(pivot, R_pan, np.zeros(2), look)
    assert miss_deg(q) < 1e-3
    from_pivot = NeckController(lim, 0.01).desired(pivot, R_pan, np.zeros(2), look)
    assert miss_deg(from_pivot - np.array([0.0, pitch])) > 2.0
