"""Bridge logic with a fake clock: alignment, latency correction, stale boundary, overlap, holds, late replies."""

from __future__ import annotations

import numpy as np
import pytest

from common import codec
from common.errors import PolicyError
from common.geometry import quat_angle, quat_to_mat
from common.schemas import ActionChunk, SceneObjects, WbcTarget
from services.exec_bridge.bridge import ExecBridge
from services.exec_bridge.config import CameraInput, ExecBridgeConfig
from services.exec_bridge.schedule import ScheduledBuffer
from services.exec_bridge.service import OBJECTS_FIELDS
from tests.exec_bridge.synth import DT, MS, actions_line, chunk, frame_at, meta, pose_at, state_at
from tests.messages import scene_objects

LAT = 30 * MS


class Counters(dict):
    def __call__(self, name: str, n: int = 1) -> None:
        self[name] = self.get(name, 0) + n


def make_bridge(**kw: object) -> tuple[ExecBridge, Counters]:
    kw.setdefault("obs_frames", "inline")  # the window carries its frames (streaming: test_bridge_streaming.py)
    cfg = ExecBridgeConfig(
        inputs=["rgb/head", "pointmap/head"],
        cameras={"head": CameraInput(timestamp="receive", latency_ms=30.0)},
        **kw,  # type: ignore[arg-type]
    )
    c = Counters()
    b = ExecBridge(cfg, c)
    b.set_policy(True, meta(), 0)
    return b, c


def feed(
    b: ExecBridge,
    t_end_ns: int,
    *,
    frame_period: int = DT,
    state_period: int = 10 * MS,
    state_end_ns: int | None = None,
) -> None:
    """States every 10 ms (until ``state_end_ns``), head frames (rgb + pointmap) every 50 ms captured at
    multiples of 50 ms and delivered 30 ms later (only those delivered by ``t_end_ns``)."""
    for i, t in enumerate(range(0, (state_end_ns or t_end_ns) + 1, state_period)):
        b.on_state(state_at(t, i))
    for i, t in enumerate(range(0, t_end_ns + 1, frame_period)):
        if t + LAT > t_end_ns:
            break  # not delivered yet
        for kind in ("rgb", "pointmap"):
            b.on_frame(kind, frame_at("head", kind, t, LAT, i))


def test_alignment_latency_correction_and_interpolation_are_exact() -> None:
    b, c = make_bridge()
    now = 1_000 * MS
    feed(b, now)
    req = b.make_request(now)
    assert req is not None, dict(c)
    # receive - latency recovers the capture time exactly; the newest delivered frame anchors
    assert req.anchor_ns == 950 * MS
    assert list(req.timestamps_ns) == [900 * MS, 950 * MS]
    np.testing.assert_array_equal(req.capture_ns["head"], [900 * MS, 950 * MS])
    # proprioception interpolated at the anchor times (exact for this linear/constant-rate motion)
    for j, t in enumerate(req.timestamps_ns):
        np.testing.assert_allclose(req.ee_left[j, :3], pose_at(int(t))[:3], atol=1e-12)
        assert quat_angle(req.ee_left[j, 3:], pose_at(int(t))[3:]) < 1e-9
        np.testing.assert_allclose(req.gripper_widths[j], [t / 1e9, 2 * t / 1e9], atol=1e-12)
    # frames of the right instants: frame i has value i (rgb) and depth 1 + i (pointmap, downsampled 16 -> 4)
    assert req.rgb["head"][:, 0, 0, 0].tolist() == [18, 19]
    assert req.pointmaps["head"].shape == (2, 4, 4, 3)
    assert req.pointmaps["head"][:, 0, 0, 2].tolist() == [19.0, 20.0]
    # camera pose in odometry = base pose at capture time (x = t) composed with T_base_camera
    np.testing.assert_allclose(req.T_odom_camera["head"][:, 0], [0.9 + 0.1, 0.95 + 0.1], atol=1e-12)
    assert req.deadline_ns == req.anchor_ns + 32 * DT - 30 * MS


def test_latency_correction_selects_by_corrected_time() -> None:
    # With a wrong (zero) latency config the bridge would anchor 30 ms late: the correction matters.
    b, _ = make_bridge()
    b.cfg.cameras["head"] = CameraInput(timestamp="receive", latency_ms=0.0)
    now = 1_000 * MS
    for i, t in enumerate(range(0, now + 1, 10 * MS)):
        b.on_state(state_at(t, i))
    for i, t in enumerate(range(0, now - LAT + 1, DT)):
        for kind in ("rgb", "pointmap"):
            b.on_frame(kind, frame_at("head", kind, t, LAT, i))
    req = b.make_request(now)
    assert req is not None and req.anchor_ns == 980 * MS  # receive time, uncorrected


def test_capture_timestamp_mode_uses_capture_ns() -> None:
    b, _ = make_bridge()
    b.cfg.cameras["head"] = CameraInput(timestamp="capture", latency_ms=0.0)
    now = 1_000 * MS
    feed(b, now)
    req = b.make_request(now)
    assert req is not None and req.anchor_ns == 950 * MS


def test_missing_or_old_frames_give_no_request() -> None:
    b, c = make_bridge()
    assert b.make_request(0) is None and c["obs_no_frames"] == 1
    now = 1_000 * MS
    feed(b, now)
    assert b.make_request(now + 400 * MS) is None and c["obs_stale"] == 1
    # a gap in the pointmap stream: rgb exists for both steps but the older pointmap is missing
    b2, c2 = make_bridge()
    for i, t in enumerate(range(0, now + 1, 10 * MS)):
        b2.on_state(state_at(t, i))
    for i, t in enumerate(range(0, 951 * MS, DT)):
        b2.on_frame("rgb", frame_at("head", "rgb", t, LAT, i))
        if t != 900 * MS:
            b2.on_frame("pointmap", frame_at("head", "pointmap", t, LAT, i))
    assert b2.make_request(now) is None and c2["obs_missing_frames"] == 1


def test_state_gap_gives_no_request() -> None:
    b, c = make_bridge()
    now = 1_000 * MS
    for i, t in enumerate(range(0, now + 1, DT)):
        if t + LAT <= now:
            for kind in ("rgb", "pointmap"):
                b.on_frame(kind, frame_at("head", kind, t, LAT, i))
    for i, t in enumerate(range(0, 800 * MS, 10 * MS)):  # state stops at 790 ms
        b.on_state(state_at(t, i))
    assert b.make_request(now) is None and c["obs_state_gap"] == 1


def test_stale_boundary_exact_before_after() -> None:
    buf = ScheduledBuffer()
    now, lat = 1_000 * MS, 30 * MS
    times = np.array([now + lat - 1, now + lat, now + lat + 1], dtype=np.int64)
    res = buf.merge(times, actions_line(times), now, lat)
    assert res.dropped_stale == 1 and res.kept == 2  # exactly at the boundary is feasible, just before is not
    assert buf.t.tolist() == [now + lat, now + lat + 1]


def test_overlap_replace_keeps_old_prefix_and_replaces_the_rest() -> None:
    buf = ScheduledBuffer("replace")
    t_old = np.arange(1, 11, dtype=np.int64) * DT
    buf.merge(t_old, actions_line(t_old, x0=0.0), 0, 0)
    t_new = np.arange(5, 15, dtype=np.int64) * DT + DT // 2  # starts between old actions
    res = buf.merge(t_new, actions_line(t_new, x0=10.0), 0, 0)
    assert res.replaced == 5  # old actions at 6*DT .. 10*DT (5*DT is before the new chunk's first action)
    assert buf.t.tolist() == [*t_old[:5].tolist(), *t_new.tolist()]
    assert buf.a[4, 0] == pytest.approx(5 * DT / 1e9) and buf.a[5, 0] == pytest.approx(t_new[0] / 1e9 + 10)


def test_overlap_crossfade_blends_from_old_to_new() -> None:
    buf = ScheduledBuffer("crossfade", crossfade_ns=4 * DT)
    t = np.arange(1, 21, dtype=np.int64) * DT
    buf.merge(t, actions_line(t, x0=0.0), 0, 0)
    res = buf.merge(t[4:], actions_line(t[4:], x0=1.0), 0, 0)
    assert res.blended == 4
    # weights 0, 0.25, 0.5, 0.75 on the new plan (offset +1 m), then the new plan
    offsets = buf.a[4:10, 0] - t[4:10] / 1e9
    np.testing.assert_allclose(offsets, [0.0, 0.25, 0.5, 0.75, 1.0, 1.0], atol=1e-12)


def _sample_x(t: WbcTarget) -> float:
    return float(t.ee_left[0])


def test_targets_sample_the_plan_at_tick_plus_duration_and_interpolate() -> None:
    b, c = make_bridge()
    now = 1_000 * MS
    feed(b, now, state_end_ns=1_200 * MS)
    req = b.make_request(now)
    assert req is not None
    b.request_sent(req, now)
    assert b.on_reply(chunk(req.request_id, req.anchor_ns), now + 20 * MS)
    tgt = b.target(1_100 * MS, 1_100 * MS)
    assert tgt is not None and not tgt.hold
    assert _sample_x(tgt) == pytest.approx(1.2)  # sampled at 1.1 s + 0.1 s duration
    assert tgt.start_ns == 1_100 * MS and tgt.duration_ns == 100 * MS
    tgt2 = b.target(1_125 * MS, 1_125 * MS)  # between 20 Hz actions: linear interpolation
    assert tgt2 is not None and _sample_x(tgt2) == pytest.approx(1.225)
    assert c.get("stale_executed", 0) == 0


def test_late_and_foreign_replies_are_rejected() -> None:
    b, c = make_bridge()
    now = 1_000 * MS
    feed(b, now)
    r1 = b.make_request(now)
    assert r1 is not None
    b.request_sent(r1, now)
    assert not b.on_reply(chunk(r1.request_id + 5, r1.anchor_ns), now)  # not the latest request
    assert c["replies_late"] == 1
    assert not b.on_reply(chunk(r1.request_id, r1.anchor_ns, client="other"), now)
    assert c["replies_late"] == 2
    assert b.on_reply(chunk(r1.request_id, r1.anchor_ns), now)
    assert not b.on_reply(chunk(r1.request_id, r1.anchor_ns), now)  # duplicate after it was answered
    assert c["replies_late"] == 3 and c["replies"] == 1


def test_reply_with_wrong_anchor_is_invalid() -> None:
    b, c = make_bridge()
    now = 1_000 * MS
    feed(b, now)
    r = b.make_request(now)
    assert r is not None
    b.request_sent(r, now)
    assert not b.on_reply(chunk(r.request_id, r.anchor_ns + 1), now)
    assert c["replies_invalid"] == 1 and len(b.buffer) == 0


def test_one_request_in_flight_and_timeout() -> None:
    b, c = make_bridge(request_timeout_ms=500.0)
    now = 1_000 * MS
    feed(b, now + 600 * MS)
    r = b.make_request(now)
    assert r is not None
    b.request_sent(r, now)
    assert b.make_request(now + 100 * MS) is None and c["request_skipped_in_flight"] == 1
    r2 = b.make_request(now + 600 * MS)
    assert r2 is not None and c["request_timeouts"] == 1 and r2.request_id == r.request_id + 1


def test_dry_buffer_holds_then_resumes_without_a_jump() -> None:
    b, c = make_bridge(resume_blend_s=0.3, max_obs_age_ms=2_000.0, max_state_age_ms=1_500.0)
    now = 1_000 * MS
    feed(b, now)
    r = b.make_request(now)
    assert r is not None
    b.request_sent(r, now)
    b.on_reply(chunk(r.request_id, r.anchor_ns, horizon=8), now)  # plan ends at 0.95 + 0.4 = 1.35 s
    t1 = b.target(1_200 * MS, 1_200 * MS)
    assert t1 is not None and not t1.hold
    held = b.target(1_300 * MS, 1_300 * MS)  # needs 1.4 s: dry
    assert held is not None and held.hold and held.hold_reason == "buffer_dry"
    np.testing.assert_allclose(held.ee_left, t1.ee_left)  # holds the last target
    assert c["hold_buffer_dry"] == 1
    again = b.target(1_400 * MS, 1_400 * MS)
    assert again is not None and again.hold and c["hold_buffer_dry"] == 1 and c["hold_ticks"] == 2
    # a new plan far from the held pose: the resume blends instead of jumping
    now2 = 1_500 * MS
    feed(b, now2)
    r2 = b.make_request(now2)
    assert r2 is not None
    b.request_sent(r2, now2)
    b.on_reply(chunk(r2.request_id, r2.anchor_ns, x0=0.5), now2)
    xs = []
    for k in range(6):
        t = b.target(now2 + k * 100 * MS, now2 + k * 100 * MS)
        assert t is not None and not t.hold
        xs.append(_sample_x(t))
    plan = [(now2 + (k + 1) * 100 * MS) / 1e9 + 0.5 for k in range(6)]
    assert abs(xs[0] - float(held.ee_left[0])) < abs(plan[0] - float(held.ee_left[0]))  # starts near the hold
    assert np.all(np.diff(xs) > 0) and np.max(np.diff(xs)) < 0.5  # monotone, no step
    assert xs[-1] == pytest.approx(plan[-1])  # blend finished: back on the plan
    assert c["resumes"] == 2  # leaving the initial "waiting" state, then the dry hold


def test_policy_loss_holds_immediately_and_flushes() -> None:
    b, c = make_bridge()
    now = 1_000 * MS
    feed(b, now)
    r = b.make_request(now)
    assert r is not None
    b.request_sent(r, now)
    b.on_reply(chunk(r.request_id, r.anchor_ns), now)
    assert b.target(now, now) is not None
    b.set_policy(False, None, now + 5 * MS)
    hold = b.poll(now + 5 * MS)
    assert hold is not None and hold.hold and hold.hold_reason == "policy_lost"
    assert len(b.buffer) == 0 and b.in_flight is None and c["policy_lost"] == 1
    assert b.poll(now + 15 * MS) is None  # published once on entry, then by the 10 Hz targets


def test_stale_state_holds() -> None:
    b, _ = make_bridge(max_state_age_ms=100.0)
    now = 1_000 * MS
    feed(b, now)
    r = b.make_request(now)
    assert r is not None
    b.request_sent(r, now)
    b.on_reply(chunk(r.request_id, r.anchor_ns), now)
    t = b.target(now + 200 * MS, now + 200 * MS)
    assert t is not None and t.hold and t.hold_reason == "stale_state"


def test_initial_hold_uses_measured_pose() -> None:
    b, _ = make_bridge()
    b.on_state(state_at(0, 0))
    t = b.target(0, 0)
    assert t is not None and t.hold and t.hold_reason == "waiting"
    np.testing.assert_allclose(t.ee_left, state_at(0, 0).ee_left)
    R = quat_to_mat(state_at(0, 0).head_pose[3:])
    np.testing.assert_allclose(t.look_at, state_at(0, 0).head_pose[:3] + R[:, 0])


def test_policy_needing_unsubscribed_input_is_refused() -> None:
    from common.errors import PolicyError

    b, _ = make_bridge()
    with pytest.raises(PolicyError, match="does not subscribe"):
        b.set_policy(True, meta({"rgb/wrist_left": [224, 224, 3]}), 0)


def test_config_validates_timing_invariants() -> None:
    with pytest.raises(ValueError, match="multiple of target_hz"):
        ExecBridgeConfig(tick_hz=95)
    with pytest.raises(ValueError, match="exec_latency_ms must not exceed"):
        ExecBridgeConfig(exec_latency_ms=200)
    with pytest.raises(ValueError, match="has no entry in 'cameras'"):
        ExecBridgeConfig(inputs=["rgb/head", "rgb/nowhere"])


def _head_chunk(request_id: int, anchor_ns: int, horizon: int = 32) -> ActionChunk:
    """A chunk whose head pose climbs 1 m per s (z = time) and turns about z by 1 rad per s."""
    c = chunk(request_id, anchor_ns, horizon)
    t = c.times_ns() / 1e9
    yaw = t - t[0]
    head = np.stack([np.zeros_like(t), np.zeros_like(t), t, np.cos(yaw / 2), 0 * t, 0 * t, np.sin(yaw / 2)], -1)
    return c.model_copy(update={"head_pose": head})


def test_head_pose_policy_schedules_and_interpolates_a_6dof_head_target() -> None:
    b, c = make_bridge()
    b.set_policy(True, meta().model_copy(update={"head_pose": True}), 0)
    now = 1_000 * MS
    feed(b, now, state_end_ns=1_200 * MS)
    req = b.make_request(now)
    assert req is not None
    b.request_sent(req, now)
    assert not b.on_reply(chunk(req.request_id, req.anchor_ns), now + 20 * MS)  # promised head poses, sent none
    assert c["replies_invalid"] == 1
    b.request_sent(req, now)
    assert b.on_reply(_head_chunk(req.request_id, req.anchor_ns), now + 20 * MS)
    tgt = b.target(1_125 * MS, 1_125 * MS)
    assert tgt is not None and tgt.head_pose is not None and not tgt.hold
    assert tgt.head_pose[2] == pytest.approx(1.225)  # sampled at 1.225 s, between two 20 Hz actions
    first = req.anchor_ns / 1e9 + 0.05
    assert (
        quat_angle(tgt.head_pose[3:], np.array([np.cos((1.225 - first) / 2), 0, 0, np.sin((1.225 - first) / 2)])) < 1e-9
    )


def test_plain_policy_targets_carry_no_head_pose() -> None:
    b, _ = make_bridge()
    now = 1_000 * MS
    feed(b, now, state_end_ns=1_200 * MS)
    req = b.make_request(now)
    assert req is not None
    b.request_sent(req, now)
    assert b.on_reply(chunk(req.request_id, req.anchor_ns), now + 20 * MS)
    tgt = b.target(1_100 * MS, 1_100 * MS)
    assert tgt is not None and tgt.head_pose is None


def test_privileged_windows_carry_the_nearest_scene_objects_and_need_them() -> None:
    b, c = make_bridge(privileged=True)
    b.set_policy(True, meta(), 0)
    now = 1_000 * MS
    feed(b, now)
    assert b.make_request(now) is None and c["obs_no_privileged"] == 1
    for t in range(0, now + 1, 10 * MS):
        b.on_objects(codec.defer(codec.encode(scene_objects(capture_ns=t)), SceneObjects, OBJECTS_FIELDS))
    req = b.make_request(now)
    assert req is not None and len(req.privileged) == req.steps
    assert [o.capture_ns for o in req.privileged] == list(req.timestamps_ns)


def test_a_window_whose_scene_objects_fail_validation_is_not_sent() -> None:
    """SceneObjects are validated only when a window uses them: an invalid one is then reported (its inbox counts
    it rejected) and the window is not sent, rather than built from another message."""
    b, c = make_bridge(privileged=True)
    b.set_policy(True, meta(), 0)
    now = 1_000 * MS
    feed(b, now)
    errors: list[str] = []
    for t in range(0, now + 1, 10 * MS):
        bad = scene_objects(capture_ns=t).model_copy(update={"collisions": -1})  # model_copy does not validate
        d = codec.defer(codec.encode(bad), SceneObjects, OBJECTS_FIELDS)
        d.on_error = errors.append
        b.on_objects(d)
    assert b.make_request(now) is None
    assert c["obs_privileged_invalid"] == 1 and len(errors) == 1 and "collisions" in errors[0]


def test_a_policy_needing_privileged_state_is_refused_without_it() -> None:
    b, _ = make_bridge()
    with pytest.raises(PolicyError, match="privileged"):
        b.set_policy(True, meta({"privileged": [1]}), 0)


def test_new_episode_forgets_the_old_one_and_numbers_the_windows() -> None:
    b, c = make_bridge()
    now = 1_000 * MS
    feed(b, now, state_end_ns=1_200 * MS)
    req = b.make_request(now)
    assert req is not None and req.episode == 0
    b.request_sent(req, now)
    assert b.on_reply(chunk(req.request_id, req.anchor_ns), now + 20 * MS)
    b.new_episode(3, 2_000 * MS)
    assert len(b.buffer) == 0 and b.in_flight is None and b.hold_reason == "waiting"
    assert b.make_request(2_000 * MS) is None  # nothing of the old episode is used
    assert not b.on_reply(chunk(req.request_id, req.anchor_ns), 2_000 * MS)  # its late reply is dropped
    base = 2_000 * MS
    for i, t in enumerate(range(base, base + 400 * MS + 1, 10 * MS)):
        b.on_state(state_at(t, 1000 + i))
    for i, t in enumerate(range(base, base + 400 * MS + 1, DT)):
        if t + LAT <= base + 400 * MS:
            for kind in ("rgb", "pointmap"):
                b.on_frame(kind, frame_at("head", kind, t, LAT, 1000 + i))
    req2 = b.make_request(base + 400 * MS)
    assert req2 is not None and req2.episode == 3 and req2.request_id > req.request_id
    assert c["episodes"] == 1
