"""What the drawer logs for each message, read back from a recording spy (no viewer, no zenoh)."""

from __future__ import annotations

import numpy as np
import pytest
import rerun as rr

from common import action_layout as al
from common.geometry import make_T, pose7_to_T, transform_points
from common.schemas import ActionChunk, Health, SceneGeom, SceneStatus, StreamHealth, WbcTarget
from tests.viz import synth
from tests.viz.spy import RecordingSpy, array, values
from viz import paths
from viz.arm_mask import MARGIN_M
from viz.config import DrawConfig
from viz.draw import Drawer, event_level, project

MS = synth.MS


def drawer(**cfg: object) -> tuple[Drawer, RecordingSpy]:
    spy = RecordingSpy()
    d = Drawer(spy, DrawConfig(robot=False, **cfg))  # type: ignore[arg-type]
    d.setup()
    return d, spy


def test_head_points_are_placed_in_odometry_and_the_arm_mask_marks_points_behind_the_grippers() -> None:
    d, spy = drawer(points_grid=32)
    d.state(synth.state(0, base_x=2.0))
    rgb, pm = synth.head_frames(0)
    d.frame(pm)  # the pointmap first: it waits for its RGB frame
    assert not spy.at(f"{paths.HEAD_POINTS}/scene")
    d.frame(rgb)
    kept = array(spy.last(f"{paths.HEAD_POINTS}/scene", rr.Points3D).positions)
    masked = array(spy.last(f"{paths.HEAD_POINTS}/arm_masked", rr.Points3D).positions)
    assert len(kept) + len(masked) == 32 * 32
    gx = 2.0 + synth.GRIPPER_X - MARGIN_M  # the policy's rule: more than its margin behind a gripper
    assert len(masked) > 100 and np.all(masked[:, 0] < gx) and np.all(kept[:, 0] >= gx)
    # Points are in odometry: the camera is 1.5 m up on a base at x = 2.
    np.testing.assert_allclose(kept[:, 2].mean(), synth.CAM_HEIGHT, atol=0.1)
    # Kept points carry the RGB of their pixel (green beyond 0.5 m), masked ones the arm colour.
    colours = np.asarray(values(spy.last(f"{paths.HEAD_POINTS}/scene", rr.Points3D).colors))
    beyond = kept[:, 0] > 2.0 + synth.GRIPPER_X
    assert beyond.any() and np.all((colours[beyond] >> 16) & 0xFF == 255)  # packed RGBA: the green byte
    overlay = array(spy.last(f"{paths.cam('head')}/arm_mask", rr.Points2D).positions)
    assert len(overlay) == len(masked) and np.all(overlay[:, 0] < 16)  # the near (left) half of the image


def test_the_arm_mask_can_be_switched_off() -> None:
    d, spy = drawer(points_grid=16, arm_mask=False)
    d.state(synth.state(0))
    rgb, pm = synth.head_frames(0)
    d.frame(rgb)
    d.frame(pm)
    assert len(array(spy.last(f"{paths.HEAD_POINTS}/arm_masked", rr.Points3D).positions)) == 0


def test_a_frame_is_placed_where_the_robot_was_at_its_capture_time() -> None:
    d, spy = drawer()
    for k in range(10):  # the base moves 0.1 m per 10 ms
        d.state(synth.state(k * 10 * MS, base_x=0.1 * k, seq=k))
    rgb, _ = synth.head_frames(30 * MS)
    d.frame(rgb)
    tr = spy.last(paths.cam("head"), rr.Transform3D)
    np.testing.assert_allclose(array(tr.translation)[0], [0.3, 0.0, synth.CAM_HEIGHT], atol=1e-9)
    assert isinstance(spy.last(paths.cam("head"), rr.Pinhole), rr.Pinhole)
    assert isinstance(spy.last(paths.cam_image("head")), rr.EncodedImage)  # JPEG by default


def test_raw_images_with_jpeg_off_and_unknown_cameras_ignored() -> None:
    d, spy = drawer(jpeg_quality=0, cameras=("head",))
    d.state(synth.state(0))
    rgb, _ = synth.head_frames(0)
    assert d.frame(rgb)
    assert isinstance(spy.last(paths.cam_image("head")), rr.Image)
    assert not d.frame(rgb.model_copy(update={"camera_id": "wrist_left"}))


def test_rates_are_bounded_in_robot_time() -> None:
    d, _ = drawer(state_hz=20.0)
    drawn = sum(d.state(synth.state(k * 10 * MS, seq=k)) for k in range(100))  # 1 s of 100 Hz states
    assert drawn == 20
    assert len(d.history) == 100  # every state still places frames


def test_state_draws_tcps_widths_and_the_base_path_and_mode_changes_are_events() -> None:
    d, spy = drawer()
    for k in range(5):
        d.state(synth.state(k * 100 * MS, base_x=0.1 * k, seq=k))
    np.testing.assert_allclose(array(spy.last(f"{paths.TCP}/left", rr.Transform3D).translation)[0], [0.9, 0.2, 0.9])
    assert values(spy.last(f"{paths.PLOTS}/gripper/right/measured", rr.Scalars).scalars) == [pytest.approx(0.07)]
    path = array(spy.last(paths.BASE_PATH, rr.LineStrips3D).strips)[0]
    np.testing.assert_allclose(path[:, 0], [0.0, 0.1, 0.2, 0.3, 0.4])
    d.state(synth.state(600 * MS).model_copy(update={"mode": "fault"}))
    assert ("ERROR", "robot mode ok -> fault") in spy.texts()


def test_targets_look_at_gaze_and_hold_transitions() -> None:
    d, spy = drawer()
    d.state(synth.state(0))
    rgb, _ = synth.head_frames(0)
    look = np.array([3.0, 0.0, synth.CAM_HEIGHT])  # on the head camera's optical axis
    st = synth.state(0)
    t = WbcTarget(
        seq=1, start_ns=0, duration_ns=100 * MS, ee_left=st.ee_left, ee_right=st.ee_right, look_at=look,
        gripper_widths=np.array([0.01, 0.02]),
    )  # fmt: skip
    d.target(t)
    d.frame(rgb)  # the look-at is drawn over the head image where the camera sees it
    uv = array(spy.last(f"{paths.cam('head')}/look_at", rr.Points2D).positions)[0]
    np.testing.assert_allclose(uv, [16.0, 16.0], atol=1e-6)
    gaze = array(spy.last(paths.GAZE, rr.LineStrips3D).strips)[0]
    np.testing.assert_allclose(gaze, [[0.0, 0.0, synth.CAM_HEIGHT], look])
    d.target(t.model_copy(update={"seq": 2, "start_ns": 100 * MS, "hold": True, "hold_reason": "buffer_dry"}))
    d.target(t.model_copy(update={"seq": 3, "start_ns": 200 * MS}))
    assert spy.texts()[-2:] == [("WARN", "bridge holds: buffer_dry"), ("INFO", "bridge resumes tracking")]
    assert values(spy.last(f"{paths.PLOTS}/gripper/left/target", rr.Scalars).scalars) == [pytest.approx(0.01)]


def test_project_is_the_pinhole_model() -> None:
    K = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])
    T = make_T(np.eye(3), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(project(K, T, np.array([1.1, 2.0, 4.0])), [60.0, 40.0])
    assert project(K, T, np.array([1.0, 2.0, 2.0])) is None  # behind the camera


def test_the_whole_chunk_is_drawn_as_trajectories_and_failed_replies_are_events() -> None:
    d, spy = drawer()
    n = 32
    T_l = np.repeat(np.eye(4)[None], n, axis=0)
    T_l[:, 0, 3] = np.linspace(0.0, 0.31, n)
    T_r = T_l.copy()
    T_r[:, 1, 3] = -0.3
    acts = al.pack(T_l, T_r, np.tile([2.0, 0.0, 1.0], (n, 1)), np.full((n, 2), 0.05))
    c = ActionChunk(
        client_id="bridge", request_id=4, model_id="m", anchor_ns=10 * MS, dt_ns=50 * MS, actions=acts,
        timings_ms={"infer": 12.5, "queue": 0.3},
    )  # fmt: skip
    d.chunk(c)
    left = array(spy.last(f"{paths.CHUNK}/left", rr.LineStrips3D).strips)[0]
    np.testing.assert_allclose(left[:, 0], np.linspace(0.0, 0.31, n))
    assert values(spy.last(f"{paths.PLOTS}/policy/infer_ms", rr.Scalars).scalars) == [12.5]
    d.chunk(c.model_copy(update={"status": "error", "error": "backend failed", "actions": np.zeros((0, 23))}))
    assert spy.texts()[-1] == ("WARN", "policy reply 4: error backend failed")


def test_health_metrics_are_plots_and_trouble_is_events() -> None:
    d, spy = drawer()
    d.state(synth.state(5 * 10**9))

    def health(counters: dict[str, int], rejected: int = 0, state: str = "ready", errors: list[str] | None = None):
        return Health(
            service="exec_bridge", state=state, uptime_s=1.0, t_ns=123,  # type: ignore[arg-type]
            streams={"state": StreamHealth(rejected=rejected)}, counters=counters,
            metrics={"rtt_ms_p50": 41.0, "nan_metric": float("nan")}, errors=errors or [],
        )  # fmt: skip

    d.health(health({"holds": 0, "targets": 10, "stale_dropped": 0}))
    assert spy.texts() == [("INFO", "state ready")]
    assert values(spy.last(paths.health_metric("exec_bridge", "rtt_ms_p50"), rr.Scalars).scalars) == [41.0]
    assert not spy.at(paths.health_metric("exec_bridge", "nan_metric"))
    d.health(health({"holds": 1, "hold_buffer_dry": 1, "targets": 20, "stale_dropped": 3}, rejected=2))
    d.health(health({"holds": 1, "targets": 30, "stale_dropped": 3}, rejected=2, state="fault", errors=["boom"]))
    texts = spy.texts()
    assert ("WARN", "holds +1 (total 1)") in texts and ("WARN", "hold_buffer_dry +1 (total 1)") in texts
    assert ("WARN", "stale_dropped +3 (total 3)") in texts
    assert ("WARN", "state: 2 rejected messages (total 2)") in texts
    assert ("ERROR", "state fault") in texts and ("ERROR", "boom") in texts
    assert not any("targets" in t for _, t in texts)
    # health is drawn at the newest robot time, not at the service's own clock (123 ns)
    assert spy.at(f"{paths.EVENTS}/exec_bridge")[-1].time[paths.TIMELINE] == np.timedelta64(5 * 10**9, "ns")


def test_event_levels() -> None:
    assert event_level("hold_policy_lost") == "WARN"
    assert event_level("hold_ticks") is None
    assert event_level("stale_executed") == "ERROR"
    assert event_level("command_rejected_layout") == "WARN"
    assert event_level("targets") is None


def test_scene_shapes_are_drawn_at_their_body_poses() -> None:
    d, spy = drawer()
    box = SceneGeom(body="table", kind="box", size=np.array([0.4, 0.3, 0.02]), pose=synth.pose([0, 0, 0.7], np.eye(3)),
                    rgba=np.array([0.5, 0.4, 0.3, 1.0]))  # fmt: skip
    s = SceneStatus(scene="laundry", seed=0, t_ns=0, success=False, geoms=[box],
                    bodies={"table": synth.pose([1.0, 0.0, 0.0], np.eye(3))})  # fmt: skip
    d.scene(s)
    mesh = spy.last(f"{paths.SCENE}/table", rr.Mesh3D)
    v = array(mesh.vertex_positions)
    np.testing.assert_allclose(v.min(axis=0), [-0.4, -0.3, 0.68], atol=1e-6)
    np.testing.assert_allclose(array(spy.last(f"{paths.SCENE}/table", rr.Transform3D).translation)[0], [1.0, 0, 0])
    n_meshes = len(spy.at(f"{paths.SCENE}/table", rr.Mesh3D))
    d.scene(s.model_copy(update={"t_ns": 500 * MS, "success": True}))  # same layout: shapes are not re-sent
    assert len(spy.at(f"{paths.SCENE}/table", rr.Mesh3D)) == n_meshes
    assert ("INFO", "task success: True") in spy.texts()


def test_camera_pose_uses_the_state_and_the_frame_extrinsics() -> None:
    d, spy = drawer()
    st = synth.state(0, base_x=1.0)
    d.state(st)
    rgb, _ = synth.head_frames(0)
    d.frame(rgb)
    T = pose7_to_T(st.base_pose) @ pose7_to_T(rgb.T_base_camera)
    p_cam = np.array([[0.0, 0.0, 1.0]])  # one metre along the optical axis is one metre ahead of the base
    np.testing.assert_allclose(transform_points(T, p_cam)[0], [2.0, 0.0, synth.CAM_HEIGHT], atol=1e-9)
    np.testing.assert_allclose(array(spy.last(paths.cam("head"), rr.Transform3D).translation)[0], T[:3, 3])


def test_head_depth_is_drawn_as_the_points_of_its_pointmap() -> None:
    """The live viewer subscribes to the head depth (a third of the bytes): it draws the same points, colours and
    radii as the camera's full pointmap (``common.pointmap.depth_to_pointmap``, what the sim publishes)."""
    from common.pointmap import depth_to_pointmap

    rgb, pm = synth.head_frames(0)
    depth = pm.model_copy(update={"encoding": "depth32f", "data": np.ascontiguousarray(pm.data[..., 2])})
    full = pm.model_copy(update={"data": depth_to_pointmap(depth.data, depth.intrinsics)})
    drawn = {}
    for name, frame in (("depth", depth), ("pointmap", full)):
        d, spy = drawer(points_grid=16)
        d.state(synth.state(0, base_x=2.0))
        d.frame(rgb)
        d.frame(frame)
        drawn[name] = [spy.last(f"{paths.HEAD_POINTS}/{part}", rr.Points3D) for part in ("scene", "arm_masked")]
    for a, b in zip(drawn["depth"], drawn["pointmap"], strict=True):
        assert len(array(a.positions)) > 0 or len(array(b.positions)) == 0
        np.testing.assert_allclose(array(a.positions), array(b.positions), atol=1e-5)
        np.testing.assert_allclose(array(a.radii), array(b.radii), rtol=1e-5)
    n = sum(len(array(p.positions)) for p in drawn["depth"])
    assert n == 16 * 16
