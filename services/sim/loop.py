"""``SimLoop``: the deterministic control-step sequence, shared by both service modes and in-process users.

One control step ``k`` at sim time ``t_k``:

1. ``tick()``: the RobotState and the privileged SceneObjects at ``t_k`` (every ``state_every`` steps), a capture
   of every camera whose schedule is due at ``t_k`` (queued for delivery and rendered meanwhile on the plant's
   render thread, from a copy of the state at ``t_k``), every queued frame whose delivery time is ``<= t_k``
   (``receive_ns = t_k``; waits for its render if need be), and a SceneStatus every ``1 / scene_status_hz`` of
   sim time;
2. ``advance(command)``: apply the newest command (or none) and step physics to ``t_{k+1}``.

``new_episode(episode, seed)`` resets the plant between two steps (a ``SimReset``): fresh layout, start posture,
camera schedules and noise from ``seed``; time continues, from the next multiple of ``episode_align_s``, so an
episode's sensor and control timing is the same whichever episode it is and the run stays monotonic.

The service publishes what ``tick`` returns (plus, in lockstep, the Clock for step ``k``) before it calls
``advance``. Nothing here reads a wall clock.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common.schemas import CameraFrame, RobotCommand, RobotState, SceneObjects, SceneSnapshot, SceneStatus
from services.sim.frames import CameraSchedule, to_messages
from services.sim.plant import CAPTURE_CAMERAS, SimPlant
from services.sim.scene_geometry import body_poses, scene_shapes
from tasks.scene_state import SceneState, Verdict


@dataclass
class TickOutput:
    """Everything the sim emits at one control step."""

    step: int
    t_ns: int
    state: RobotState | None
    frames: list[tuple[str, CameraFrame]] = field(default_factory=list)  # (kind, frame), delivery order
    status: SceneStatus | None = None
    status_changed: bool = False
    captured: list[str] = field(default_factory=list)  # cameras captured at this step (rendering meanwhile)
    objects: SceneObjects | None = None
    render_ms: dict[str, float] = field(default_factory=dict)  # per camera delivered at this step: its capture


class SimLoop:
    """Steps a ``SimPlant`` at the control rate and schedules its sensors."""

    def __init__(
        self,
        plant: SimPlant,
        wanted: Callable[[str, str], bool] | None = None,
        *,
        drop_busy_captures: bool = False,
    ) -> None:
        """``wanted(camera_id, kind)``: whether a stream is published at all (the service asks zenoh whether
        anybody subscribes); unwanted streams are not rendered or computed. None: every stream.
        ``drop_busy_captures`` (real time only: it makes the frames depend on the render thread's speed): captures
        that come due while the previous capture is still being rendered are dropped, counted in ``dropped``, and
        their seqs skipped."""
        self.plant = plant
        self.wanted = wanted
        self.drop_busy_captures = drop_busy_captures
        self.dropped: dict[str, int] = {}  # camera -> captures dropped because the render thread was busy
        self._rendering: Future[Any] | None = None  # the newest capture handed to the render thread
        self.cfg = plant.cfg
        self.step = 0
        self.state_seq = 0
        self.episode = 0
        self._status_every_ns = round(1e9 / self.cfg.scene_status_hz)
        self.scene_geoms, self._scene_bodies = scene_shapes(plant.model, plant.idx.robot_bodies)
        self.render_history: dict[str, deque[float]] = {}
        for cam in CAPTURE_CAMERAS:
            if getattr(self.cfg.cameras, cam).enabled:
                self.render_history[cam] = deque(maxlen=200)
        self.schedules: dict[str, CameraSchedule] = {}
        self._start_episode()

    def _start_episode(self) -> None:
        p = self.plant
        self.episode_start_ns = p.t_ns
        self._next_status_ns = p.t_ns
        self.last_success: bool | None = None
        self._initial = _snapshot(p.initial_state)
        old = self.schedules
        self.schedules = {}
        for i, cam in enumerate(CAPTURE_CAMERAS):
            c = getattr(self.cfg.cameras, cam)
            if c.enabled:
                rng = np.random.default_rng([p.seed, 2 + i])
                # Fresh timing and noise from the seed, but seqs continue: a subscriber's lockstep catch-up waits
                # for the seq the Clock names and would not wait for a restarted (lower) one.
                first = old[cam].next_seq if cam in old else 0
                self.schedules[cam] = CameraSchedule(cam, c, p.t_ns, rng, first_seq=first)

    def new_episode(self, episode: int, seed: int) -> None:
        """Reset the plant for episode ``episode`` (between ``advance`` and the next ``tick``)."""
        if episode <= self.episode:
            raise ValueError(f"episode {episode} does not follow the current episode {self.episode}")
        align = round(self.cfg.episode_align_s * 1e9)
        t = self.plant.t_ns
        start = -(-t // align) * align if align > 0 else t
        self.plant.reset(seed, t_ns=start)
        self.episode = episode
        self._start_episode()

    @property
    def t_ns(self) -> int:
        return self.plant.t_ns

    def tick(self) -> TickOutput:
        p = self.plant
        t = p.t_ns
        state = None
        objects = None
        verdict = None  # the success predicate at t, evaluated once for the SceneObjects and the SceneStatus
        if self.step % self.cfg.state_every == 0:
            state = p.state(seq=self.state_seq)
            objects, verdict = self._objects(self.state_seq)
            self.state_seq += 1
        out = TickOutput(self.step, t, state, objects=objects)
        due = [cam for cam, sch in self.schedules.items() if sch.due(t)]
        if due and self.drop_busy_captures and self._rendering is not None and not self._rendering.done():
            for cam in due:
                self.schedules[cam].skip()
                self.dropped[cam] = self.dropped.get(cam, 0) + 1
            due = []
        out.captured = due
        if due:
            # rendered on the plant's render thread while physics goes on; needed at delivery (latency later)
            streams = None
            if self.wanted is not None:
                w = self.wanted
                streams = {cam: {k for k in p.capture_kinds(cam)[cam] if w(cam, k)} for cam in due}
            capture = self._rendering = p.capture_async(due, streams)
            for cam in due:
                self.schedules[cam].push(t, capture, p.capture_kinds(cam))
        for sch in self.schedules.values():
            for pending in sch.pop_due(t):
                out.frames.extend(to_messages(pending, receive_ns=t))
                if pending.camera_id == pending.capture_camera:
                    ms = sum(i.render_ms for i in pending.capture.result()[pending.capture_camera])
                    out.render_ms[pending.capture_camera] = ms
                    self.render_history[pending.capture_camera].append(ms)
        if t >= self._next_status_ns:
            self._next_status_ns = t + self._status_every_ns
            ev = p.evaluate() if verdict is None else verdict
            out.status = SceneStatus(
                scene=p.scene.name,
                seed=p.seed,
                t_ns=t,
                success=ev.success,
                detail=ev.detail,
                geoms=self.scene_geoms,
                bodies=body_poses(p.model, p.data, self._scene_bodies),
            )
            out.status_changed = ev.success != self.last_success
            self.last_success = ev.success
        return out

    def _objects(self, seq: int) -> tuple[SceneObjects, Verdict]:
        """The SceneObjects at ``t`` and the success verdict in it (one read of the scene state for both)."""
        p = self.plant
        st = p.scene_state()
        v = p.evaluate(st)
        c = p.contacts
        msg = SceneObjects(
            seq=seq,
            capture_ns=p.t_ns,
            scene=p.scene.name,
            seed=p.seed,
            episode=self.episode,
            episode_start_ns=self.episode_start_ns,
            state=_snapshot(st),
            initial=self._initial,
            success=v.success,
            detail=v.detail,
            collisions=c.collisions,
            collision_steps=c.collision_steps,
            furniture_contact=c.furniture_now,
            object_contact=c.object_now,
        )
        return msg, v

    def advance(self, command: RobotCommand | None) -> None:
        self.plant.step(command)
        self.step += 1

    def render_p50_ms(self) -> dict[str, float]:
        hist = {cam: list(h) for cam, h in list(self.render_history.items())}
        return {cam: float(np.median(h)) for cam, h in hist.items() if h}


def _snapshot(st: SceneState) -> SceneSnapshot:
    return SceneSnapshot(poses=dict(st.poses), joints=dict(st.joints), speeds=dict(st.speeds))
