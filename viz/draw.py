"""Project messages -> rerun entities: the one drawing code of the live service, recordings and evaluation.

``Drawer(rec, cfg, robot)`` takes decoded messages in any order (``message(msg)``) and logs them on the robot-time
timeline (``viz.paths.TIMELINE``: each message's capture / stamp time). What it draws:

- ``RobotState``: the robot meshes at the measured joints (``viz.robot``), the measured TCP frames, the base
  path, gripper widths; a change of ``mode`` is an event.
- ``CameraFrame``: RGB as (JPEG) images on each camera's pinhole, placed in 3D at the robot pose of the capture
  time; the head pointmap as coloured 3D points, the points the policy's arm mask drops in magenta (in 3D and over
  the head image).
- ``WbcTarget``: the target TCP frames, the look-at point, the gaze ray from the head (and the look-at over the
  head image), target widths; entering and leaving a hold are events.
- ``ActionChunk``: the whole chunk as left / right TCP and look-at trajectories; the server's stage timings as
  plots; a reply that is not ``ok`` is an event.
- ``SceneStatus``: the scene's shapes at their body poses; the success flag (a change is an event).
- ``Health`` (from health queries): every metric as a plot (``plots/health/<service>/<metric>``); counter
  increments that mean trouble (holds, stale drops, rejected messages, timeouts, errors, faults) as events.

Rates are bounded per stream in robot time (``DrawConfig``), so a 100 Hz state stream costs what 20 Hz does.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from typing import Any

import numpy as np
import rerun as rr

from common.action_layout import unpack
from common.geometry import mat_to_quat, pose7_to_T, transform_points
from common.pointmap import downsample_nearest, pointmap_at, valid_points
from common.schemas import ActionChunk, CameraFrame, Health, Message, RobotState, SceneStatus, WbcTarget
from viz import paths
from viz.arm_mask import ROBOT_FORWARD_AXIS, arm_points
from viz.config import DrawConfig
from viz.history import PoseAt, PoseHistory
from viz.robot import RobotKinematics
from viz.shapes import merge, primitive_mesh

LEFT_COLOUR = (40, 120, 255)
RIGHT_COLOUR = (255, 70, 50)
LOOK_COLOUR = (255, 200, 0)
ARM_COLOUR = (255, 0, 200)
PATH_COLOUR = (0, 200, 120)
SIDE_COLOURS = {"left": LEFT_COLOUR, "right": RIGHT_COLOUR}
_KIND_TYPES = {"box": 6, "sphere": 2, "capsule": 3, "ellipsoid": 4, "cylinder": 5}  # mjtGeom values

#: Counters whose increments are events (level); ``hold_<reason>`` and ``command_rejected*`` too.
EVENT_COUNTERS: dict[str, str] = {
    "holds": "WARN",
    "policy_lost": "WARN",
    "stale_dropped": "WARN",
    "chunks_all_stale": "WARN",
    "replies_late": "WARN",
    "replies_invalid": "WARN",
    "replies_error": "WARN",
    "replies_expired": "WARN",
    "request_timeouts": "WARN",
    "requests_expired": "WARN",
    "obs_stale": "WARN",
    "obs_missing_frames": "WARN",
    "obs_state_gap": "WARN",
    "lockstep_reply_timeouts": "WARN",
    "watchdog_holds": "WARN",
    "realtime_slips": "WARN",
    "overruns": "WARN",
    "errors": "ERROR",
    "stale_executed": "ERROR",
}


def event_level(counter: str) -> str | None:
    """The event level of a counter's increments, or None if they are not events."""
    if counter in EVENT_COUNTERS:
        return EVENT_COUNTERS[counter]
    if counter.startswith("hold_") and counter != "hold_ticks":
        return "WARN"
    if counter.startswith("command_rejected"):
        return "WARN"
    return None


def set_robot_time(rec: rr.RecordingStream, t_ns: int) -> None:
    rec.set_time(paths.TIMELINE, duration=np.timedelta64(int(t_ns), "ns"))


def transform(T: np.ndarray) -> rr.Transform3D:
    """A rerun transform (parent from child) from a 4x4 pose."""
    q = mat_to_quat(T[:3, :3])
    return rr.Transform3D(translation=T[:3, 3], quaternion=rr.Quaternion(xyzw=[q[1], q[2], q[3], q[0]]))


def pose_transform(pose7: np.ndarray) -> rr.Transform3D:
    p = np.asarray(pose7, dtype=np.float64)
    return rr.Transform3D(translation=p[:3], quaternion=rr.Quaternion(xyzw=[p[4], p[5], p[6], p[3]]))


def project(K: np.ndarray, T_odom_cam: np.ndarray, p_odom: np.ndarray) -> np.ndarray | None:
    """Pixel (u, v) of an odometry point in an OpenCV camera, or None behind the camera."""
    p = transform_points(np.linalg.inv(T_odom_cam), np.asarray(p_odom, dtype=np.float64)[None])[0]
    if p[2] <= 1e-6:
        return None
    uv = K @ (p / p[2])
    return uv[:2]


def draw_head_points(
    rec: rr.RecordingStream,
    pointmap: np.ndarray,
    rgb: np.ndarray | None,
    T_odom_cam: np.ndarray,
    grippers: tuple[np.ndarray, np.ndarray] | None,
    *,
    fx: float,
    grid: int,
    image_entity: str | None,
    forward_axis: np.ndarray = ROBOT_FORWARD_AXIS,
    source_width: int | None = None,
) -> int:
    """The head pointmap (H, W, 3, camera frame) as ``grid`` x ``grid`` points in odometry coloured by ``rgb``;
    with ``grippers`` (T_odom_left, T_odom_right) the points the policy's arm mask drops are magenta, in 3D and
    (with ``image_entity``, the head pinhole) over the head image. ``source_width``: the camera image's width when
    ``pointmap`` is already the downsampled grid (from depth, ``pointmap_at``). Returns how many points were
    masked."""
    h, w = pointmap.shape[:2]
    g = min(grid, h, w)
    w = source_width or w
    pm = downsample_nearest(pointmap, (g, g)).reshape(-1, 3).astype(np.float64)
    colours = downsample_nearest(rgb, (g, g)).reshape(-1, 3) if rgb is not None else np.full((g * g, 3), 160, np.uint8)
    valid = valid_points(pm)
    cell = np.flatnonzero(valid)
    pts_cam = pm[valid]
    pts = transform_points(T_odom_cam, pts_cam)
    # Each point covers one cell: radius ~ half the cell's footprint at its depth.
    radii = 0.5 * np.abs(pts_cam[:, 2]) * (w / g) / fx
    arm = np.zeros(len(pts), dtype=bool)
    if grippers is not None:
        arm = arm_points(pts, grippers[0], grippers[1], forward_axis)
    rec.log(f"{paths.HEAD_POINTS}/scene", rr.Points3D(pts[~arm], colors=colours[valid][~arm], radii=radii[~arm]))
    rec.log(f"{paths.HEAD_POINTS}/arm_masked", rr.Points3D(pts[arm], colors=ARM_COLOUR, radii=radii[arm]))
    if image_entity is not None and rgb is not None:
        ih, iw = rgb.shape[:2]
        r, c = np.divmod(cell[arm], g)
        uv = np.column_stack([(c + 0.5) * iw / g, (r + 0.5) * ih / g])
        rec.log(f"{image_entity}/arm_mask", rr.Points2D(uv, colors=(*ARM_COLOUR, 110), radii=0.35 * iw / g))
    return int(arm.sum())


class RateGate:
    """At most ``hz`` per key in robot time; a time going back (a new run, an out-of-order file) passes."""

    def __init__(self) -> None:
        self._last: dict[str, int] = {}

    def allow(self, key: str, t_ns: int, hz: float) -> bool:
        last = self._last.get(key)
        if last is not None and 0 <= t_ns - last < 1e9 / hz:
            return False
        self._last[key] = t_ns
        return True


class Drawer:
    """Logs project messages to one rerun recording (not thread-safe: use it from one thread)."""

    def __init__(
        self,
        rec: rr.RecordingStream,
        cfg: DrawConfig | None = None,
        robot: RobotKinematics | None = None,
        history: PoseHistory | None = None,
    ) -> None:
        self.rec = rec
        self.cfg = cfg or DrawConfig()
        self.robot = robot
        self.history = history if history is not None else PoseHistory()
        self.gate = RateGate()
        self.drawn: Counter[str] = Counter()
        self.now_ns: int | None = None
        self._rgb: dict[str, deque[CameraFrame]] = {}
        self._pending_points: CameraFrame | None = None
        self._pinholes: dict[str, tuple[Any, ...]] = {}
        self._cam_pose: dict[str, tuple[np.ndarray, np.ndarray]] = {}  # camera -> (K, T_odom_cam) last drawn
        self._target: WbcTarget | None = None
        self._holding: bool | None = None
        self._mode: str | None = None
        self._path: list[np.ndarray] = []
        self._scene_key: tuple[Any, ...] | None = None
        self._success: bool | None = None
        self._health: dict[str, Health] = {}

    # ------------------------------------------------------------------------------------------ set-up
    def setup(self) -> None:
        """Static entities: the world frame, the robot meshes, series names and colours."""
        rec = self.rec
        rec.log(paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        if self.robot is not None and self.cfg.robot:
            for bm in self.robot.meshes():
                rec.log(
                    paths.robot_body(bm.body),
                    rr.Mesh3D(
                        vertex_positions=bm.mesh.vertices,
                        triangle_indices=bm.mesh.faces,
                        vertex_colors=bm.mesh.colors,
                    ),
                    static=True,
                )
        for side in paths.SIDES:
            rec.log(f"{paths.TCP}/{side}", rr.TransformAxes3D(0.08), static=True)
            rec.log(f"{paths.TARGETS}/{side}", rr.TransformAxes3D(0.12), static=True)
            for kind, width in (("measured", 2.0), ("target", 1.0)):
                rec.log(
                    f"{paths.PLOTS}/gripper/{side}/{kind}",
                    rr.SeriesLines(names=f"{side} {kind}", colors=SIDE_COLOURS[side], widths=width),
                    static=True,
                )
        self.drawn["setup"] += 1

    def _time(self, t_ns: int) -> None:
        set_robot_time(self.rec, t_ns)
        self.now_ns = t_ns if self.now_ns is None else max(self.now_ns, t_ns)

    def event(self, text: str, level: str = "INFO", t_ns: int | None = None, source: str = "viz") -> None:
        t = t_ns if t_ns is not None else self.now_ns
        if t is not None:
            set_robot_time(self.rec, t)
        self.rec.log(f"{paths.EVENTS}/{source}", rr.TextLog(text, level=level))
        self.drawn["event"] += 1

    # ------------------------------------------------------------------------------------------ dispatch
    def message(self, msg: Message) -> bool:
        """Draw one message; False if its kind is not drawn or the rate limit skipped it."""
        if isinstance(msg, RobotState):
            return self.state(msg)
        if isinstance(msg, CameraFrame):
            return self.frame(msg)
        if isinstance(msg, WbcTarget):
            return self.target(msg)
        if isinstance(msg, ActionChunk):
            return self.chunk(msg)
        if isinstance(msg, SceneStatus):
            return self.scene(msg)
        if isinstance(msg, Health):
            return self.health(msg)
        return False

    # ------------------------------------------------------------------------------------------ state
    def state(self, st: RobotState) -> bool:
        pose = self.history.add(st)
        if self._mode is not None and st.mode != self._mode:
            self.event(
                f"robot mode {self._mode} -> {st.mode}", "ERROR" if st.mode == "fault" else "WARN", st.capture_ns
            )
        self._mode = st.mode
        if not self.gate.allow("state", st.capture_ns, self.cfg.state_hz):
            return False
        self._time(st.capture_ns)
        rec = self.rec
        if self.robot is not None and self.cfg.robot:
            bp = self.robot.poses(st)
            for name, p, q in zip(bp.names, bp.positions, bp.quats, strict=True):
                rec.log(
                    paths.robot_body(name),
                    rr.Transform3D(translation=p, quaternion=rr.Quaternion(xyzw=[q[1], q[2], q[3], q[0]])),
                )
        for side, ee in (("left", st.ee_left), ("right", st.ee_right)):
            rec.log(f"{paths.TCP}/{side}", pose_transform(ee))
        for side, w in zip(paths.SIDES, np.asarray(st.gripper_widths), strict=True):
            rec.log(f"{paths.PLOTS}/gripper/{side}/measured", rr.Scalars(float(w)))
        self._base_path(pose)
        self.drawn["state"] += 1
        return True

    def _base_path(self, pose: PoseAt) -> None:
        xy = pose.T_odom_base[:3, 3].copy()
        xy[2] = 0.005
        if self._path and np.linalg.norm(xy - self._path[-1]) < self.cfg.base_path_step_m:
            return
        self._path.append(xy)
        del self._path[: -self.cfg.base_path_points]
        if len(self._path) >= 2:
            self.rec.log(paths.BASE_PATH, rr.LineStrips3D([np.array(self._path)], colors=PATH_COLOUR, radii=0.006))

    # ------------------------------------------------------------------------------------------ cameras
    def _camera_pose(self, f: CameraFrame) -> np.ndarray | None:
        pose = self.history.at(f.capture_ns, int(self.cfg.max_pose_gap_ms * 1e6))
        if pose is None:
            return None
        return pose.T_odom_base @ pose7_to_T(f.T_base_camera)

    def _place_camera(self, f: CameraFrame, T_odom_cam: np.ndarray | None) -> None:
        cam = f.camera_id
        K = f.intrinsics.K()
        key = (K.tobytes(), f.intrinsics.width, f.intrinsics.height)
        if self._pinholes.get(cam) != key:
            self._pinholes[cam] = key
            self.rec.log(
                paths.cam(cam),
                rr.Pinhole(
                    image_from_camera=K,
                    resolution=[f.intrinsics.width, f.intrinsics.height],
                    camera_xyz=rr.ViewCoordinates.RDF,
                    image_plane_distance=self.cfg.image_plane_m,
                ),
            )
        if T_odom_cam is not None:
            self.rec.log(paths.cam(cam), transform(T_odom_cam))
            self._cam_pose[cam] = (K, T_odom_cam)

    def frame(self, f: CameraFrame) -> bool:
        cam = f.camera_id
        if f.encoding == "rgb8":
            if cam not in self.cfg.cameras:
                return False
            recent = self._rgb.setdefault(cam, deque(maxlen=4))
            recent.append(f)
            pending = self._pending_points
            drew_points = False
            if pending is not None and pending.camera_id == cam and pending.capture_ns == f.capture_ns:
                self._pending_points = None
                drew_points = self._points(pending, f)
            if not self.gate.allow(f"image/{cam}", f.capture_ns, self.cfg.image_hz):
                return drew_points
            self._time(f.capture_ns)
            self._place_camera(f, self._camera_pose(f))
            img = rr.Image(f.data)
            self.rec.log(paths.cam_image(cam), img.compress(self.cfg.jpeg_quality) if self.cfg.jpeg_quality else img)
            if cam == "head":
                self._look_at_overlay()
            self.drawn[f"image/{cam}"] += 1
            return True
        if f.encoding in ("xyz32f", "depth32f") and cam == "head":
            if not self.gate.allow(f"points/{cam}", f.capture_ns, self.cfg.points_hz):
                return False
            rgb = next((r for r in self._rgb.get(cam, ()) if r.capture_ns == f.capture_ns), None)
            if rgb is None:  # its RGB frame comes later (or never: then the points are drawn grey)
                if self._pending_points is not None:
                    self._points(self._pending_points, None)
                self._pending_points = f
                return False
            return self._points(f, rgb)
        return False

    def _points(self, pm_frame: CameraFrame, rgb: CameraFrame | None) -> bool:
        T = self._camera_pose(pm_frame)
        pose = self.history.at(pm_frame.capture_ns, int(self.cfg.max_pose_gap_ms * 1e6))
        if T is None or pose is None:
            self.drawn["points_without_pose"] += 1
            return False
        self._time(pm_frame.capture_ns)
        pm, source_width = pm_frame.data, None
        if pm_frame.encoding == "depth32f":  # the points of a grid of pixels, without the full-size pointmap
            h, w = pm.shape[:2]
            g = min(self.cfg.points_grid, h, w)
            pm, source_width = pointmap_at(pm_frame.data, pm_frame.intrinsics, (g, g)), w
        draw_head_points(
            self.rec,
            pm,
            rgb.data if rgb is not None else None,
            T,
            (pose.T_odom_left, pose.T_odom_right) if self.cfg.arm_mask else None,
            fx=pm_frame.intrinsics.fx,
            grid=self.cfg.points_grid,
            image_entity=paths.cam(rgb.camera_id) if rgb is not None else None,
            source_width=source_width,
        )
        self.drawn["points"] += 1
        return True

    def _look_at_overlay(self) -> None:
        cam = self._cam_pose.get("head")
        if self._target is None or cam is None:
            return
        uv = project(cam[0], cam[1], self._target.look_at)
        self.rec.log(
            f"{paths.cam('head')}/look_at",
            rr.Points2D([] if uv is None else [uv], colors=LOOK_COLOUR, radii=6.0, labels="look-at"),
        )

    # ------------------------------------------------------------------------------------------ targets
    def target(self, t: WbcTarget) -> bool:
        if self._holding is not None and t.hold != self._holding:
            if t.hold:
                self.event(f"bridge holds: {t.hold_reason or 'hold'}", "WARN", t.start_ns, "exec_bridge")
            else:
                self.event("bridge resumes tracking", "INFO", t.start_ns, "exec_bridge")
        self._holding = t.hold
        self._target = t
        self._time(t.start_ns)
        rec = self.rec
        for side, ee in (("left", t.ee_left), ("right", t.ee_right)):
            rec.log(f"{paths.TARGETS}/{side}", pose_transform(ee))
        look = np.asarray(t.look_at)
        rec.log(f"{paths.TARGETS}/look_at", rr.Points3D([look], colors=LOOK_COLOUR, radii=0.03))
        pose = self.history.at(t.start_ns)
        if pose is not None:
            head = pose.T_odom_head[:3, 3]
            rec.log(paths.GAZE, rr.LineStrips3D([np.stack([head, look])], colors=LOOK_COLOUR, radii=0.004))
        for side, w in zip(paths.SIDES, np.asarray(t.gripper_widths), strict=True):
            rec.log(f"{paths.PLOTS}/gripper/{side}/target", rr.Scalars(float(w)))
        rec.log(f"{paths.PLOTS}/bridge/hold", rr.Scalars(1.0 if t.hold else 0.0))
        self.drawn["target"] += 1
        return True

    def chunk(self, c: ActionChunk) -> bool:
        self._time(c.anchor_ns)
        if c.status != "ok":
            self.event(f"policy reply {c.request_id}: {c.status} {c.error}".strip(), "WARN", c.anchor_ns, "policy")
            return True
        T_l, T_r, look, _widths = unpack(c.actions)
        rec = self.rec
        for side, T in (("left", T_l), ("right", T_r)):
            p = T[:, :3, 3]
            rec.log(f"{paths.CHUNK}/{side}", rr.LineStrips3D([p], colors=SIDE_COLOURS[side], radii=0.005))
            rec.log(f"{paths.CHUNK}/{side}/knots", rr.Points3D(p, colors=SIDE_COLOURS[side], radii=0.008))
        rec.log(f"{paths.CHUNK}/look_at", rr.LineStrips3D([look], colors=LOOK_COLOUR, radii=0.004))
        for stage, ms in c.timings_ms.items():
            if math.isfinite(ms):
                rec.log(f"{paths.PLOTS}/policy/{stage}_ms", rr.Scalars(float(ms)))
        self.drawn["chunk"] += 1
        return True

    # ------------------------------------------------------------------------------------------ scene
    def scene(self, s: SceneStatus) -> bool:
        self._time(s.t_ns)
        rec = self.rec
        key = (s.scene, s.seed, tuple((g.body, g.kind, g.size.tobytes(), g.pose.tobytes()) for g in s.geoms))
        if key != self._scene_key:
            self._scene_key = key
            by_body: dict[str, list[Any]] = {}
            for g in s.geoms:
                mesh = primitive_mesh(_KIND_TYPES[g.kind], g.size)
                if mesh is not None:
                    T = pose7_to_T(g.pose)
                    by_body.setdefault(g.body, []).append(mesh.transformed(T[:3, :3], T[:3, 3]).colored(g.rgba))
            rec.log(paths.SCENE, rr.Clear(recursive=True))
            for body, parts in by_body.items():
                m = merge(parts)
                rec.log(
                    f"{paths.SCENE}/{body}",
                    rr.Mesh3D(vertex_positions=m.vertices, triangle_indices=m.faces, vertex_colors=m.colors),
                )
            self.event(f"scene {s.scene} (seed {s.seed}): {len(s.geoms)} shapes", "INFO", s.t_ns, "sim")
        for body, pose in s.bodies.items():
            rec.log(f"{paths.SCENE}/{body}", pose_transform(pose))
        if self._success is not None and s.success != self._success:
            self.event(f"task success: {s.success}", "INFO", s.t_ns, "sim")
        self._success = s.success
        rec.log(f"{paths.PLOTS}/scene/success", rr.Scalars(1.0 if s.success else 0.0))
        self.drawn["scene"] += 1
        return True

    # ------------------------------------------------------------------------------------------ health
    def health(self, h: Health) -> bool:
        """Metrics as plots, trouble as events. Logged at the newest robot time seen (a service's own clock may
        differ: the policy server never follows the sim's)."""
        t = self.now_ns if self.now_ns is not None else h.t_ns
        self._time(t)
        rec = self.rec
        for name, v in h.metrics.items():
            if math.isfinite(v):
                rec.log(paths.health_metric(h.service, name), rr.Scalars(float(v)))
        prev = self._health.get(h.service)
        self._health[h.service] = h
        svc = h.service
        before = prev.counters if prev is not None else {}
        for name, n in h.counters.items():
            level = event_level(name)
            d = n - before.get(name, 0)
            if level is not None and d > 0:
                self.event(f"{name} +{d} (total {n})", level, t, svc)
        for name, sh in h.streams.items():
            d = sh.rejected - (prev.streams[name].rejected if prev is not None and name in prev.streams else 0)
            if d > 0:
                self.event(f"{name}: {d} rejected messages (total {sh.rejected})", "WARN", t, svc)
        if prev is None or h.state != prev.state:
            self.event(f"state {h.state}", "ERROR" if h.state == "fault" else "INFO", t, svc)
        for err in h.errors[len(prev.errors) if prev is not None else 0 :]:
            self.event(err, "ERROR", t, svc)
        self.drawn["health"] += 1
        return True
