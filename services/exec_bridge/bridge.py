"""The execution bridge's logic, free of zenoh and of any clock: every call gets ``now_ns`` (robot clock).

Per internal tick (``tick_hz``) the service hands in replies and asks ``poll`` for an immediate hold; per target
tick (``target_hz``) it asks ``target``; per request tick (``request_hz``) it asks ``make_request``.

Observations off the critical path (``obs_frames: stream``, the default): every camera frame that is a policy
input is resized to the policy's ``obs_spec`` as it arrives and returned by ``on_frame`` as a ``PolicyFrame`` for
the service to stream to the server; a request then names its frames by seq (``frame_refs``) and carries only
proprioception and poses. A frame that was not streamed (before the handshake) goes inline; after a
``missing_frames`` reply every frame goes inline for ``inline_fallback_s``.

With ``privileged`` on, the sim's SceneObjects nearest each window step go into the window (the expert backend's
input). ``new_episode`` starts a lockstep episode afresh (a sim reset): histories before its start, the plan and
the in-flight request are dropped, the next window carries the new episode id.

Holds are explicit states with a reason (``waiting`` before the first chunk, ``buffer_dry``, ``policy_lost``,
``stale_state``, ``stale_camera``, ``stale_action``); entering one is published at once, and leaving one blends
from the held target into the plan over ``resume_blend_s`` so nothing jumps.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from common import action_layout as al
from common.codec import Deferred
from common.errors import DecodeError, PolicyError
from common.geometry import T_to_pose7, make_T, mat_from_rot6d, point_ahead, pose7_to_T, rot6d_from_mat
from common.pointmap import downsample_nearest, pointmap_at
from common.robot_model import HEAD_FORWARD_AXIS
from common.schemas import (
    PRIVILEGED_INPUT,
    ActionChunk,
    CameraFrame,
    ObservationWindow,
    PolicyFrame,
    PolicyMeta,
    RobotState,
    SceneObjects,
    WbcTarget,
)
from common.stats import Window
from services.exec_bridge.config import ExecBridgeConfig
from services.exec_bridge.history import FrameHistory, ObjectsHistory, StateHistory
from services.exec_bridge.schedule import HEAD_POS, HEAD_ROT6D, WITH_HEAD_DIM, ScheduledBuffer, interp_actions

MS = 1_000_000
STREAMED_SEQS = 64  # per input: how many streamed seqs the bridge remembers (a window names the last few)
log = logging.getLogger("hommi.exec_bridge")


@dataclass
class InFlight:
    request_id: int
    anchor_ns: int
    sent_ns: int


def _pose7_compose(T_a_b: np.ndarray, pose_b_c: np.ndarray) -> np.ndarray:
    return T_to_pose7(T_a_b @ pose7_to_T(pose_b_c))


def target_from_action(a: np.ndarray, seq: int, start_ns: int, duration_ns: int) -> WbcTarget:
    """A WbcTarget from a buffer row (23-D, or ``WITH_HEAD_DIM`` with a head pose)."""
    T_l, T_r, look, widths = al.unpack(a[: al.ACTION_DIM])
    head = None
    if a.shape[-1] == WITH_HEAD_DIM:
        head = T_to_pose7(make_T(mat_from_rot6d(a[HEAD_ROT6D]), a[HEAD_POS]))
    return WbcTarget(
        seq=seq,
        start_ns=start_ns,
        duration_ns=duration_ns,
        ee_left=T_to_pose7(T_l),
        ee_right=T_to_pose7(T_r),
        look_at=look,
        head_pose=head,
        gripper_widths=np.clip(widths, 0.0, None),
    )


def head_columns(head_pose: np.ndarray) -> np.ndarray:
    """Head poses (..., 7) as the buffer's extra columns (position, 6D rotation)."""
    T = np.asarray([pose7_to_T(p) for p in np.asarray(head_pose).reshape(-1, 7)])
    cols = np.concatenate([T[:, :3, 3], rot6d_from_mat(T[:, :3, :3])], axis=-1)
    return cols.reshape(*np.asarray(head_pose).shape[:-1], 9)


def action_from_target(t: WbcTarget) -> np.ndarray:
    a = al.pack(pose7_to_T(t.ee_left), pose7_to_T(t.ee_right), t.look_at, t.gripper_widths)
    return a if t.head_pose is None else np.concatenate([a, head_columns(t.head_pose)])


def policy_input(kind: str, f: CameraFrame, shape: list[int] | tuple[int, ...]) -> np.ndarray:
    """A camera frame's array as the policy takes it: RGB area-resized, pointmaps nearest-downsampled (one point
    per patch) to ``shape[:2]``; unchanged when it already has that size. A depth frame (``kind`` "depth") gives
    the pointmap input: its patch-centre pixels back-projected with the frame's pinhole intrinsics, bit for bit
    the points of downsampling the camera's pointmap (``common.pointmap.pointmap_at``). Inline and streamed
    inputs both come from here, so a streamed frame is the bytes the inline window would hold."""
    h, w = int(shape[0]), int(shape[1])
    data = f.data
    if kind == "depth":
        return pointmap_at(data, f.intrinsics, (h, w))
    if data.shape[:2] == (h, w):
        return data
    if kind == "rgb":
        return cv2.resize(np.ascontiguousarray(data), (w, h), interpolation=cv2.INTER_AREA)
    return downsample_nearest(data, (h, w))


def source_of(name: str, inputs: list[str]) -> tuple[str, str] | None:
    """The bridge input (kind, camera) that serves the policy input ``name``: 'rgb/<cam>' itself,
    'pointmap/<cam>' the camera's pointmap or else its depth."""
    kind, _, cam = name.partition("/")
    for k in (kind, "depth") if kind == "pointmap" else (kind,):
        if f"{k}/{cam}" in inputs:
            return k, cam
    return None


def jpeg_encode(rgb: np.ndarray, quality: int) -> np.ndarray:
    """RGB uint8 (H, W, 3) -> the JPEG file bytes as a uint8 vector (``PolicyFrame`` encoding ``jpeg``)."""
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.reshape(-1)


def gaze_of(state: RobotState, distance: float = 1.0) -> np.ndarray:
    """The point ``distance`` ahead of the head along its forward axis."""
    return point_ahead(state.head_pose, HEAD_FORWARD_AXIS, distance)


class ExecBridge:
    def __init__(self, cfg: ExecBridgeConfig, count: Callable[[str, int], None]) -> None:
        self.cfg = cfg
        self._count = count
        horizon = int(cfg.history_s * 1e9)
        self.frames: dict[tuple[str, str], FrameHistory] = {}
        for name in cfg.inputs:
            kind, _, cam = name.partition("/")
            self.frames[(kind, cam)] = FrameHistory(horizon)
        self.states = StateHistory(horizon, int(cfg.state_latency_ms * MS))
        self.objects = ObjectsHistory(horizon)
        self.episode = 0
        self.buffer = ScheduledBuffer(cfg.overlap, int(cfg.crossfade_ms * MS))
        self.meta: PolicyMeta | None = None
        self.alive = False
        self.in_flight: InFlight | None = None
        self.next_request_id = 0
        self.seq = 0
        self.exec_latency_ns = int(cfg.exec_latency_ms * MS)
        self.duration_ns = int(cfg.target_duration_s * 1e9)
        self.last_target: WbcTarget | None = None
        self.hold_reason: str | None = "waiting"
        self.resume_from: tuple[int, np.ndarray] | None = None  # (start time, held action)
        self.had_chunk = False
        self._warned: dict[str, int] = {}
        self.streamed: dict[str, deque[int]] = {}  # input name -> seqs streamed to the current server
        self.inline_until_ns = 0  # after a missing_frames reply: frames inline until then
        # metrics
        self.rtt_ms = Window(200, 2)
        self.anchor_age_ms = Window(200, 0)
        self.slack_ms = Window(200, 0)
        self.skew_ms = Window(200, 0)

    def count(self, name: str, n: int = 1) -> None:
        self._count(name, n)

    # -------------------------------------------------------------------------------------------- inputs
    def frame_time(self, f: CameraFrame) -> int:
        cam = self.cfg.cameras[f.camera_id]
        base = f.capture_ns if cam.timestamp == "capture" else f.receive_ns
        return base - int(cam.latency_ms * MS)

    def on_frame(self, kind: str, f: CameraFrame, now_ns: int = 0) -> PolicyFrame | None:
        """Keep the frame; if it is a policy input and frames are streamed, the ``PolicyFrame`` to stream."""
        hist = self.frames.get((kind, f.camera_id))
        if hist is None:
            return None
        t = self.frame_time(f)
        if not hist.add(t, f):
            return None
        return self._stream(kind, f, t, now_ns)

    def streaming(self, now_ns: int) -> bool:
        return self.cfg.obs_frames == "stream" and now_ns >= self.inline_until_ns

    def _stream(self, kind: str, f: CameraFrame, t_ns: int, now_ns: int) -> PolicyFrame | None:
        meta = self.meta
        name = f"{'pointmap' if kind == 'depth' else kind}/{f.camera_id}"
        if not self.alive or meta is None or name not in meta.obs_spec or not self.streaming(now_ns):
            return None
        if source_of(name, self.cfg.inputs) != (kind, f.camera_id):
            return None  # the camera's pointmap serves it, not its depth
        data = policy_input(kind, f, meta.obs_spec[name])
        enc = "rgb8" if kind == "rgb" else "xyz32f"
        q = self.cfg.stream_jpeg_quality
        if kind == "rgb" and q > 0:
            data, enc = jpeg_encode(data, q), "jpeg"
        self.streamed.setdefault(name, deque(maxlen=STREAMED_SEQS)).append(f.seq)
        self.count("frames_streamed")
        return PolicyFrame(
            client_id=self.cfg.client_id,
            input=name,
            seq=f.seq,
            t_ns=max(0, t_ns),
            encoding=enc,  # type: ignore[arg-type]
            data=data,
        )

    def on_state(self, st: RobotState) -> None:
        self.states.add(st)

    def on_objects(self, o: Deferred[SceneObjects]) -> None:
        """Keep the sim's privileged state by its capture time; it is validated only if a window uses it (100 Hz
        in, a few per 10 Hz request out: ``make_request``)."""
        self.objects.add(int(o.fields["capture_ns"]), o)

    def new_episode(self, episode: int, start_ns: int) -> None:
        """A sim reset: forget everything before ``start_ns`` and start without a plan (holding: waiting)."""
        for h in self.frames.values():
            h.drop_before(start_ns)
        self.states.drop_before(start_ns)
        self.objects.drop_before(start_ns)
        self.buffer.clear()
        self.in_flight = None
        self.last_target = None
        self.hold_reason = "waiting"
        self.resume_from = None
        self.had_chunk = False
        self.episode = episode
        self.count("episodes")

    def set_policy(self, alive: bool, meta: PolicyMeta | None, now_ns: int) -> None:
        """Liveliness / handshake changes. Any change flushes the plan and the in-flight request."""
        if alive and meta is not None:
            for name in meta.obs_spec:
                if "/" in name and source_of(name, self.cfg.inputs) is None:
                    raise PolicyError(
                        f"the policy needs input {name!r} which this bridge does not subscribe to; "
                        f"inputs are {self.cfg.inputs}"
                    )
            if meta.action_dim != al.ACTION_DIM:
                raise PolicyError(f"policy action_dim {meta.action_dim} != {al.ACTION_DIM}")
            if PRIVILEGED_INPUT in meta.obs_spec and not self.cfg.privileged:
                raise PolicyError(
                    f"policy {meta.model_id!r} needs the sim's privileged state: set exec_bridge.privileged=true"
                )
        if (alive, meta) != (self.alive, self.meta):
            width = WITH_HEAD_DIM if meta is not None and meta.head_pose else al.ACTION_DIM
            self.buffer = ScheduledBuffer(self.cfg.overlap, int(self.cfg.crossfade_ms * MS), width)
            self.in_flight = None
            self.streamed.clear()  # a new (or restarted) server holds none of the frames streamed so far
        if self.alive and not alive:
            self.count("policy_lost")
        self.alive = alive
        self.meta = meta if alive else None

    # -------------------------------------------------------------------------------------------- requests
    def make_request(self, now_ns: int) -> ObservationWindow | None:
        """A synchronised observation window, or None (reason counted)."""
        meta = self.meta
        if not self.alive or meta is None:
            self.count("request_no_policy")
            return None
        if self.in_flight is not None:
            if now_ns - self.in_flight.sent_ns < self.cfg.request_timeout_ms * MS:
                self.count("request_skipped_in_flight")
                return None
            self.count("request_timeouts")
            self.in_flight = None
        anchor_hist = self.frames[("rgb", self.cfg.anchor_camera)]
        anchor = anchor_hist.latest_t
        if anchor is None:
            self.count("obs_no_frames")
            return None
        if now_ns - anchor > self.cfg.max_obs_age_ms * MS:
            self.count("obs_stale")
            return None
        steps = meta.obs_steps
        obs_dt = int(meta.obs_spec.get("obs_dt_ns", [meta.dt_ns])[0])
        times = anchor - obs_dt * np.arange(steps - 1, -1, -1, dtype=np.int64)
        tol = int(self.cfg.max_skew_ms * MS)
        rgb: dict[str, np.ndarray] = {}
        pms: dict[str, np.ndarray] = {}
        refs: dict[str, np.ndarray] = {}
        T_cam: dict[str, np.ndarray] = {}
        caps: dict[str, np.ndarray] = {}
        ext = int(self.cfg.state_extrapolate_ms * MS)
        stream = self.streaming(now_ns)
        for name, shape in meta.obs_spec.items():
            if "/" not in name:
                continue
            kind, _, cam = name.partition("/")
            src = source_of(name, self.cfg.inputs)
            assert src is not None  # checked by set_policy
            hist = self.frames[src]
            hits, poses, tcap = [], [], []
            for tj in times:
                hit = hist.nearest(int(tj), tol)
                if hit is None:
                    self.count("obs_missing_frames")
                    return None
                t_f, f = hit
                self.skew_ms.add(abs(t_f - int(tj)) / MS)
                hits.append(f)
                pp = self.states.at(t_f, ext)
                if pp is None:
                    self.count("obs_state_gap")
                    return None
                poses.append(_pose7_compose(pose7_to_T(pp.base_pose), f.T_base_camera))
                tcap.append(t_f)
            sent = self.streamed.get(name, ())
            if stream and all(f.seq in sent for f in hits):
                refs[name] = np.array([f.seq for f in hits], dtype=np.int64)
            else:
                if stream:
                    self.count("obs_inline_not_streamed")
                (rgb if kind == "rgb" else pms)[cam] = np.stack([policy_input(src[0], f, shape) for f in hits])
            T_cam.setdefault(cam, np.stack(poses))
            caps.setdefault(cam, np.array(tcap, dtype=np.int64))
        props = [self.states.at(int(t), ext) for t in times]
        if any(p is None for p in props):
            self.count("obs_state_gap")
            return None
        privileged: list[SceneObjects] = []
        if self.cfg.privileged:
            for tj in times:
                hit = self.objects.nearest(int(tj), tol)
                if hit is None:
                    self.count("obs_no_privileged")
                    return None
                try:
                    privileged.append(hit[1].get())
                except DecodeError:  # counted as rejected by its inbox; no window with a substitute
                    self.count("obs_privileged_invalid")
                    return None
        horizon_ns = meta.action_horizon * meta.dt_ns
        req = ObservationWindow(
            client_id=self.cfg.client_id,
            request_id=self.next_request_id,
            episode=self.episode,
            anchor_ns=int(anchor),
            deadline_ns=int(anchor + horizon_ns - self.exec_latency_ns),
            dt_ns=obs_dt,
            timestamps_ns=times,
            rgb=rgb,
            pointmaps=pms,
            T_odom_camera=T_cam,
            capture_ns=caps,
            ee_left=np.stack([p.ee_left for p in props]),  # type: ignore[union-attr]
            ee_right=np.stack([p.ee_right for p in props]),  # type: ignore[union-attr]
            gripper_widths=np.stack([p.gripper_widths for p in props]),  # type: ignore[union-attr]
            base_pose=np.stack([p.base_pose for p in props]),  # type: ignore[union-attr]
            head_pose=np.stack([p.head_pose for p in props]),  # type: ignore[union-attr]
            frame_refs=refs,
            privileged=privileged,
        )
        self.anchor_age_ms.add((now_ns - anchor) / MS)
        return req

    def request_sent(self, req: ObservationWindow, now_ns: int) -> None:
        self.in_flight = InFlight(req.request_id, req.anchor_ns, now_ns)
        self.next_request_id += 1
        self.count("requests")

    def on_reply(self, chunk: ActionChunk, now_ns: int) -> bool:
        """Merge a reply into the plan if it answers the latest request; False if rejected (counted).

        Only a reply that really answers the in-flight request (same client, request id and anchor) ends it: a
        forged or duplicate reply with a guessed request id is rejected and the real one is still awaited.
        """
        fl = self.in_flight
        if fl is None or chunk.request_id != fl.request_id or chunk.client_id != self.cfg.client_id:
            self.count("replies_late")
            return False
        if chunk.anchor_ns != fl.anchor_ns:
            self._reject("replies_invalid", "reply anchor does not match the request", chunk, sent=fl.anchor_ns)
            return False
        self.in_flight = None
        meta = self.meta
        if meta is not None and (chunk.dt_ns != meta.dt_ns or chunk.actions.shape[0] > meta.action_horizon):
            self._reject("replies_invalid", "reply dt or length does not match the policy metadata", chunk)
            return False
        self.rtt_ms.add((now_ns - fl.sent_ns) / MS)
        if chunk.status == "missing_frames" and self.cfg.obs_frames == "stream":
            self.inline_until_ns = now_ns + int(self.cfg.inline_fallback_s * 1e9)
            self.count("inline_fallbacks")
        if chunk.status != "ok":
            self.count(f"replies_{chunk.status}")
            return False
        head = chunk.head_pose if self.buffer.width == WITH_HEAD_DIM else None
        if self.buffer.width == WITH_HEAD_DIM and head is None:
            self._reject("replies_invalid", "reply lacks the head poses its policy metadata promised", chunk)
            return False
        try:
            al.unpack(chunk.actions)  # rejects degenerate rotations
        except ValueError:
            self._reject("replies_invalid", "reply has degenerate rotations", chunk)
            return False
        actions = self._bounded(chunk)
        if actions is None:
            return False
        rows = actions if head is None else np.concatenate([actions, head_columns(head)], axis=-1)
        res = self.buffer.merge(chunk.times_ns(), rows, now_ns, self.exec_latency_ns)
        self.count("replies")
        self.count("stale_dropped", res.dropped_stale)
        if res.kept == 0:
            self.count("chunks_all_stale")
        else:
            self.had_chunk = True
        return True

    def _bounded(self, chunk: ActionChunk) -> np.ndarray | None:
        """Edge checks of a schema-valid chunk against the measured robot: every TCP target within
        ``max_tcp_distance_m`` of the base (else the chunk is rejected), every look-at point at least
        ``min_gaze_distance_m`` from the head (else pushed out to it along the same ray, or straight ahead of the
        head if it sits on it). Returns the actions to merge, or None."""
        st = self.states.latest
        if st is None:
            return chunk.actions
        a = np.array(chunk.actions, dtype=np.float64)
        base = np.asarray(st.base_pose[:3])
        far = 0.0
        for sl in (al.LEFT_POS, al.RIGHT_POS):
            far = max(far, float(np.max(np.linalg.norm(a[:, sl] - base, axis=1))))
        if far > self.cfg.max_tcp_distance_m:
            self._reject(
                "replies_out_of_reach",
                "reply puts a TCP target out of reach: chunk rejected",
                chunk,
                distance_m=round(far, 3),
                limit_m=self.cfg.max_tcp_distance_m,
            )
            return None
        head = np.asarray(st.head_pose[:3])
        d = a[:, al.LOOK_AT] - head
        dist = np.linalg.norm(d, axis=1)
        near = dist < self.cfg.min_gaze_distance_m
        if near.any():
            ahead = gaze_of(st, 1.0) - head
            for i in np.flatnonzero(near):
                u = d[i] / dist[i] if dist[i] > 1e-6 else ahead / np.linalg.norm(ahead)
                a[i, al.LOOK_AT] = head + self.cfg.min_gaze_distance_m * u
            self.count("lookat_clamped", int(near.sum()))
            self._warn("lookat_clamped", "look-at point at the head: moved out", min_distance_m=float(dist.min()))
        return a

    def _reject(self, counter: str, text: str, chunk: ActionChunk, **extra: object) -> None:
        self.count(counter)
        self._warn(counter, text, request_id=chunk.request_id, model_id=chunk.model_id, **extra)

    def _warn(self, kind: str, text: str, **extra: object) -> None:
        """A log line per kind of edge event: the first 5, then every 100th (the counters count all)."""
        n = self._warned.get(kind, 0) + 1
        self._warned[kind] = n
        if n <= 5 or n % 100 == 0:
            log.warning(text, extra={"kind": kind, "count": n, **extra})

    # -------------------------------------------------------------------------------------------- targets
    def _hold_reason(self, now_ns: int) -> str | None:
        if not self.alive:
            return "policy_lost" if self.had_chunk else "waiting"
        st = self.states.latest_t
        if st is None or now_ns - st > self.cfg.max_state_age_ms * MS:
            return "stale_state"
        cam = self.frames[("rgb", self.cfg.anchor_camera)].latest_t
        if cam is None or now_ns - cam > self.cfg.max_obs_age_ms * MS:
            return "stale_camera" if self.had_chunk else "waiting"
        return None

    def _hold_target(self, start_ns: int, reason: str) -> WbcTarget | None:
        base = self.last_target
        if base is None:
            st = self.states.latest
            if st is None:
                return None  # nothing known yet: no target at all (the WBC keeps holding on its own watchdog)
            base = WbcTarget(
                seq=0,
                start_ns=start_ns,
                duration_ns=self.duration_ns,
                ee_left=st.ee_left,
                ee_right=st.ee_right,
                look_at=gaze_of(st),
                head_pose=st.head_pose if self.buffer.width == WITH_HEAD_DIM else None,
                gripper_widths=st.gripper_widths,
            )
        self.seq += 1
        return base.model_copy(
            update={
                "seq": self.seq,
                "start_ns": start_ns,
                "duration_ns": self.duration_ns,
                "hold": True,
                "hold_reason": reason,
            }
        )

    def _enter_hold(self, reason: str) -> None:
        if self.hold_reason != reason:
            self.count(f"hold_{reason}")
            self.count("holds")
        self.hold_reason = reason
        self.resume_from = None

    def poll(self, now_ns: int) -> WbcTarget | None:
        """Internal tick: a hold target to publish right now if a hold reason appeared (None otherwise)."""
        reason = self._hold_reason(now_ns)
        if reason is None or reason in (self.hold_reason, "waiting"):
            return None
        if reason == "policy_lost":
            self.buffer.clear()
            self.in_flight = None
        self._enter_hold(reason)
        t = self._hold_target(now_ns, reason)
        if t is not None:
            self.last_target = t
        return t

    def target(self, t_ns: int, now_ns: int) -> WbcTarget | None:
        """The 10 Hz target for tick time ``t_ns``: the plan sampled at ``t_ns + duration``, or a hold."""
        reason = self._hold_reason(now_ns)
        sample = None
        tau = t_ns + self.duration_ns
        if reason is None:
            sample = self.buffer.sample(tau)
            if sample is None:
                reason = "buffer_dry" if self.had_chunk else "waiting"
            elif tau < now_ns + self.exec_latency_ns:
                # This tick ran so late (a loaded host) that the plan's point is no longer reachable in time:
                # hold instead of sending it (nothing stale is executed; counted as what it is).
                self.count("late_tick_holds")
                reason = "stale_action"
            elif (
                sample.t_lo < sample.arrival_lo + self.exec_latency_ns
                or sample.t_hi < sample.arrival_hi + self.exec_latency_ns
            ):
                # Defence in depth: merge already dropped these, so this never fires unless logic is broken.
                self.count("stale_executed")
                reason = "stale_action"
        if reason is not None:
            if reason == "policy_lost":
                self.buffer.clear()
            self._enter_hold(reason)
            self.count("hold_ticks")
            t = self._hold_target(t_ns, reason)
            if t is not None:
                self.last_target = t
            return t
        assert sample is not None
        action = sample.action
        if self.hold_reason is not None:
            # leaving a hold: blend from the held target over resume_blend_s
            self.count("resumes")
            held = action_from_target(self.last_target) if self.last_target is not None else None
            self.resume_from = (t_ns, held) if held is not None and self.cfg.resume_blend_s > 0 else None
            self.hold_reason = None
        if self.resume_from is not None:
            t0, held = self.resume_from
            w = (tau - t0) / (self.cfg.resume_blend_s * 1e9 + self.duration_ns)
            if w >= 1.0:
                self.resume_from = None
            else:
                action = interp_actions(held, action, max(0.0, w))
        self.slack_ms.add((tau - max(sample.arrival_lo, sample.arrival_hi) - self.exec_latency_ns) / MS)
        self.seq += 1
        tgt = target_from_action(action, self.seq, t_ns, self.duration_ns)
        self.last_target = tgt
        self.count("targets")
        self.buffer.trim_before(now_ns)
        return tgt

    def metrics(self) -> dict[str, float]:
        out: dict[str, float] = {}
        out |= self.rtt_ms.summary("rtt_ms")
        out |= self.anchor_age_ms.summary("anchor_age_ms")
        out |= self.slack_ms.summary("slack_ms")
        out |= self.skew_ms.summary("skew_ms")
        out["buffer_len"] = float(len(self.buffer))
        out["holding"] = 0.0 if self.hold_reason is None else 1.0
        return out
