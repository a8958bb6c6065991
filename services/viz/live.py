"""The live viewer: zenoh subscriptions into latest-only slots, one drawing thread, one health-polling thread.

- Subscriptions (raw callbacks, no decoding): RGB of every drawn camera and the head depth (latest only; drawn
  as points), the robot state (latest only), WBC targets and action chunks (the last 16 each: small, and every
  hold and chunk is worth seeing), the scene status (latest). The pipeline never waits for the viewer: a callback
  only stores the sample's payload.
- Drawing thread at ``tick_hz``: takes what arrived, decodes it (undecodable samples are counted and shown as
  events) and draws it with ``viz.draw.Drawer``; rerun may block this thread when a viewer is slow, which only
  means more samples are replaced in the slots.
- Health thread: every ``health_period_s`` asks each pipeline service for its health (``health/<svc>``) and hands
  the answers to the drawing thread.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections import deque
from typing import Any

import zenoh

from common import codec
from common.errors import DecodeError
from common.keys import Keys
from common.schemas import ActionChunk, CameraFrame, Health, Message, RobotState, SceneStatus, WbcTarget
from common.service import Runtime, query_health
from common.stats import Window
from services.viz.config import VizConfig
from services.viz.slots import Slot
from viz import blueprint
from viz.draw import Drawer
from viz.robot import RobotKinematics
from viz.serve import ViewerAddress, close, new_recording, serve

log = logging.getLogger("hommi.viz")


def stream_table(keys: Keys, cfg: VizConfig) -> list[tuple[str, str, type[Message], int]]:
    """(slot name, key expression, schema, depth) of every subscription, in drawing order (state first: frames
    are placed with the state of their capture time)."""
    out: list[tuple[str, str, type[Message], int]] = [("state", keys.robot_state, RobotState, 1)]
    for cam in cfg.draw.cameras:
        out.append((f"rgb_{cam}", keys.camera(cam, "rgb"), CameraFrame, 1))
    if "head" in cfg.draw.cameras:
        # depth, not the pointmap: a third of the bytes, and the sim renders no pointmap nobody else needs
        out.append(("depth_head", keys.camera("head", "depth"), CameraFrame, 1))
    actions = f"{keys.prefix}/policy/actions/{cfg.policy_clients}"
    out += [
        ("target", keys.wbc_target, WbcTarget, 16),
        ("chunk", actions, ActionChunk, 16),
        ("scene", keys.scene_status, SceneStatus, 1),
    ]
    return out


class LiveViewer:
    def __init__(self, rt: Runtime, cfg: VizConfig) -> None:
        self.rt = rt
        self.cfg = cfg
        self.slots: dict[str, Slot] = {}
        self.schemas: dict[str, type[Message]] = {}
        self._subs: list[Any] = []
        self._health: deque[Health] = deque(maxlen=4 * max(1, len(cfg.health_services)))
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self.rejected = 0
        self.draw_ms = Window(200)
        self.address: ViewerAddress | None = None
        self.drawer: Drawer | None = None
        self.ready = threading.Event()
        self.failed: BaseException | None = None

    # ------------------------------------------------------------------------------------------ set-up
    def start(self) -> ViewerAddress:
        cfg = self.cfg
        self.rec = new_recording()
        self.address = serve(
            self.rec,
            blueprint.live_blueprint(cfg.draw.cameras),
            bind=cfg.bind,
            grpc_port=cfg.grpc_port,
            web_port=cfg.web_port,
            advertise_host=cfg.advertise_host,
            cors_allow_origin=cfg.cors_allow_origin,
            memory_limit=cfg.memory_limit,
            newest_first=cfg.newest_first,
            save=cfg.save,
        )
        table = stream_table(self.rt.keys, cfg)
        # Every counter exists before the health thread can read them (it copies the dict while we count).
        for name in ("rejected", "health_errors", *(f"drawn_{n}" for n, *_ in table)):
            self.rt.count(name, 0)
        for name, key, schema, depth in table:
            slot = Slot(name, depth)
            self.slots[name] = slot
            self.schemas[name] = schema
            self._subs.append(self.rt.session.declare_subscriber(key, self._callback(slot)))
        self._threads = [
            threading.Thread(target=self._draw_loop, name="viz-draw", daemon=True),
            threading.Thread(target=self._health_loop, name="viz-health", daemon=True),
        ]
        for t in self._threads:
            t.start()
        return self.address

    @staticmethod
    def _callback(slot: Slot) -> Any:
        def cb(sample: zenoh.Sample) -> None:
            slot.put(str(sample.key_expr), sample.payload)  # ZBytes: no copy here

        return cb

    def stop(self) -> None:
        self._stop.set()
        for s in self._subs:
            with contextlib.suppress(Exception):
                s.undeclare()
        self._subs.clear()
        for t in self._threads:
            t.join(0.5)  # the drawing thread may sit in a rerun call a slow viewer blocks; it is a daemon
        with contextlib.suppress(Exception):
            close(self.rec, timeout_s=0.5)

    # ------------------------------------------------------------------------------------------ threads
    def _draw_loop(self) -> None:
        try:
            robot = (
                RobotKinematics(self.cfg.draw.mjcf, mesh_keep=self.cfg.draw.mesh_keep) if self.cfg.draw.robot else None
            )
            self.drawer = Drawer(self.rec, self.cfg.draw, robot)
            self.drawer.setup()
        except BaseException as e:  # the service reports it and stops
            self.failed = e
            self.ready.set()
            return
        self.ready.set()
        period = 1.0 / self.cfg.tick_hz
        next_t = time.monotonic()
        while not self._stop.is_set():
            t0 = time.perf_counter()
            self.draw_once()
            self.draw_ms.add((time.perf_counter() - t0) * 1e3)
            next_t = max(next_t + period, time.monotonic())
            self._stop.wait(max(0.0, next_t - time.monotonic()))

    def draw_once(self) -> None:
        """Draw everything that arrived since the last call (the drawing thread; tests call it directly)."""
        drawer = self.drawer
        if drawer is None:
            return
        for name, slot in self.slots.items():
            for sample in slot.take():
                try:
                    msg = codec.decode(sample.payload.to_bytes(), self.schemas[name])
                except DecodeError as e:
                    self.rejected += 1
                    self.rt.count("rejected")
                    if self.rejected <= 20 or self.rejected % 100 == 0:
                        drawer.event(f"rejected message on {sample.key}: {e}", "WARN")
                    continue
                if drawer.message(msg):
                    self.rt.count(f"drawn_{name}")
        while self._health:
            drawer.health(self._health.popleft())

    def _health_loop(self) -> None:
        keys = self.rt.keys
        while not self._stop.wait(self.cfg.health_period_s):
            for svc in self.cfg.health_services:
                try:
                    h = query_health(self.rt.session, keys, svc, timeout=self.cfg.health_timeout_s)
                except Exception as e:  # an undecodable or failing answer: count it, keep polling
                    self.rt.count("health_errors")
                    log.debug("health query failed", extra={"service": svc, "error": str(e)})
                    continue
                if h is not None:
                    self._health.append(h)

    # ------------------------------------------------------------------------------------------ health
    def metrics(self) -> dict[str, float]:
        out: dict[str, float] = {**self.draw_ms.summary("draw_ms")}
        for name, slot in list(self.slots.items()):
            out[f"{name}_received"] = float(slot.received)
            out[f"{name}_dropped"] = float(slot.dropped)
        return out
