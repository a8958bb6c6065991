"""The camera pipeline without transport: sources -> readers -> (pairing) -> processing -> ``CameraFrame``s.

Threads: one reader per physical camera (blocking reads), one worker per published camera id (rectification
and matching release the GIL, so the head's SGBM runs beside the wrist undistortion), and for software-synced
stereo one trigger thread. A worker always takes the newest capture (older unprocessed ones are counted as
``skipped``). Frames leave through ``on_frame(kind, CameraFrame)`` on the worker thread.

``T_base_camera`` of a frame is the camera link's pose at the frame's capture time (``poses.LinkPoseHistory``,
fed by ``add_state``) composed with the calibrated mount; a frame the robot states do not cover is not
published (``no_pose``).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from common.calibration import CalibrationFile, CameraTiming
from common.errors import ConfigError, options
from common.geometry import T_to_pose7
from common.schemas import CameraFrame, RobotState
from common.stats import Window
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.frames import TimedFrame
from services.drivers.cameras.pairing import StereoPairer
from services.drivers.cameras.poses import LinkPoseHistory
from services.drivers.cameras.processing import MonoOutput, StereoOutput
from services.drivers.cameras.reader import CameraReader, ReaderThread
from services.drivers.cameras.source import FrameSource, GenICamSource, Role, UvcSource
from services.drivers.cameras.timing import DeviceClock, FrameTimer

log = logging.getLogger("hommi.cameras")
_ENCODING = {"rgb": "rgb8", "depth": "depth32f", "pointmap": "xyz32f"}

#: (physical camera name, its source config, trigger role) -> FrameSource
SourceFactory = Callable[[str, Any, Role], FrameSource]


def default_source_factory(cfg: CamerasConfig, now_ns: Callable[[], int]) -> SourceFactory:
    """Real devices: GenICam through harvesters, UVC through OpenCV."""
    producers: list[str] | None = None

    def make(name: str, src: Any, role: Role) -> FrameSource:
        nonlocal producers
        if isinstance(src, GenICamSource):
            from services.drivers.cameras.genicam import GenICamCamera, find_producers

            if producers is None:
                producers = find_producers(cfg.gentl_producers)
            return GenICamCamera(name, src, producers=producers, role=role, rate_hz=cfg.rate_hz, now_ns=now_ns)
        from services.drivers.cameras.uvc import UvcCamera

        return UvcCamera(name, src, rate_hz=cfg.rate_hz, now_ns=now_ns)

    return make


def pair_roles(sync: str) -> tuple[Role, Role]:
    """Trigger roles of a stereo pair's (left, right) camera: hardware sync = the left triggers the right."""
    return ("primary", "secondary") if sync == "hardware" else ("software", "software")


def make_reader(
    cfg: CamerasConfig,
    source: FrameSource,
    timing: CameraTiming,
    *,
    now_ns: Callable[[], int],
    on_error: Callable[[str], None],
) -> CameraReader:
    """A reader of ``source`` timed by ``timing``, with the config's timeouts (the driver's and the tools')."""
    if timing.stamp == "device" and not source.has_device_clock:
        raise ConfigError(
            f"camera {source.name}: timing.stamp is 'device' but {type(source).__name__} has no device clock"
        )
    return CameraReader(
        source,
        FrameTimer(timing, DeviceClock() if timing.stamp == "device" else None),
        now_ns=now_ns,
        read_timeout_s=cfg.read_timeout_s,
        stall_s=cfg.stall_s,
        reconnect_s=cfg.reconnect_s,
        clock_sync_s=cfg.clock_sync_s,
        on_error=on_error,
    )


class SoftwareTrigger:
    """A thread sending TriggerSoftware to every open ``software``-role reader's source at ``rate_hz``."""

    def __init__(self, readers: list[CameraReader], rate_hz: float) -> None:
        self.readers = readers
        self.period = 1.0 / rate_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="cam-trigger", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        period = self.period
        nxt = time.monotonic()
        while not self._stop.is_set():
            nxt += period
            for r in self.readers:
                if r.state == "open":
                    try:
                        r.source.trigger()
                    except Exception as e:
                        log.warning("software trigger failed", extra={"camera": r.name, "error": str(e)})
            delay = nxt - time.monotonic()
            if delay < -period:
                nxt = time.monotonic()
            self._stop.wait(max(0.0, delay))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


@dataclass
class _Slot:
    """Newest unprocessed capture of one output (a pair for stereo, a frame for mono)."""

    cond: threading.Condition = field(default_factory=threading.Condition)
    item: tuple[TimedFrame, TimedFrame | None] | None = None
    skipped: int = 0


@dataclass
class OutputStats:
    published: int = 0
    skipped: int = 0
    no_pose: int = 0
    errors: int = 0
    process_ms: Window = field(default_factory=lambda: Window(200))
    latency_ms: Window = field(default_factory=lambda: Window(200))  # capture -> published (robot clock)
    last_capture_ns: int | None = None


class CameraPipeline:
    """Everything between the devices and the wire for one robot."""

    def __init__(
        self,
        cfg: CamerasConfig,
        calib: CalibrationFile,
        *,
        now_ns: Callable[[], int],
        on_frame: Callable[[str, CameraFrame], None],
        on_error: Callable[[str], None],
        source_factory: SourceFactory | None = None,
    ) -> None:
        self.cfg = cfg
        self.calib = calib
        self.now_ns = now_ns
        self.on_frame = on_frame
        self.on_error = on_error
        factory = source_factory or default_source_factory(cfg, now_ns)
        self.outputs: dict[str, StereoOutput | MonoOutput] = {}
        self.readers: dict[str, CameraReader] = {}
        self.pairers: dict[str, StereoPairer] = {}
        self.stats: dict[str, OutputStats] = {}
        self._slots: dict[str, _Slot] = {}
        self._side: dict[str, tuple[str, int]] = {}  # physical camera -> (output, 0 left | 1 right | -1 mono)
        self._threads: list[ReaderThread] = []
        self._workers: list[threading.Thread] = []
        self._trigger: SoftwareTrigger | None = None
        self._stop = threading.Event()
        self._poses_lock = threading.Lock()
        st = cfg.stereo
        for name, kinds in cfg.streams.items():
            if name not in calib.outputs:
                raise ConfigError(
                    f"streams.{name}: not an output of the calibration; outputs: {options(calib.outputs)}"
                )
            o = calib.outputs[name]
            if o.stereo is not None:
                pair = calib.pair(o.stereo)
                out: StereoOutput | MonoOutput = StereoOutput(
                    calib,
                    name,
                    streams=tuple(kinds),
                    matcher=st.matcher,
                    matcher_options=st.matcher_options,
                    margin_px=st.margin_px,
                    depth_scale=st.depth_scale,
                    min_depth_m=st.min_depth_m,
                    max_depth_m=st.max_depth_m,
                    supersample=cfg.supersample,
                )
                needs_right = out.need_depth
                cams = [(pair.left, 0), *([(pair.right, 1)] if needs_right else [])]
                roles: dict[int, Role] = dict(enumerate(pair_roles(st.sync)))
                if not needs_right:
                    roles = {0: "free_run"}
                if needs_right:
                    self.pairers[name] = StereoPairer(round(st.pair_tolerance_ms * 1e6), resync_after=st.resync_after)
            else:
                if set(kinds) != {"rgb"}:
                    raise ConfigError(f"streams.{name}: a single-camera output publishes rgb only, got {kinds}")
                out = MonoOutput(calib, name, supersample=cfg.supersample)
                cams = [(str(o.camera), -1)]
                roles = {-1: "free_run"}
            self.outputs[name] = out
            self.stats[name] = OutputStats()
            self._slots[name] = _Slot()
            for cam, side in cams:
                self._add_reader(cam, name, side, roles[side], factory)
        self.poses = LinkPoseHistory(
            [o.link for o in self.outputs.values()], extrapolate_ns=round(cfg.max_state_age_ms * 1e6)
        )
        self._software = [r for r in self.readers.values() if getattr(r.source, "role", None) == "software"]

    def _add_reader(self, cam: str, output: str, side: int, role: Role, factory: SourceFactory) -> None:
        if cam in self._side:
            raise ConfigError(f"camera {cam} feeds two outputs ({self._side[cam][0]}, {output}); one each")
        src_cfg = self.cfg.sources.get(cam)
        if src_cfg is None:
            raise ConfigError(
                f"output {output} needs camera {cam!r}: add it to 'sources' (have {options(self.cfg.sources)})"
            )
        intr = self.calib.camera(cam)
        if isinstance(src_cfg, UvcSource) and (src_cfg.width, src_cfg.height) != (intr.width, intr.height):
            raise ConfigError(
                f"sources.{cam}: capture {src_cfg.width}x{src_cfg.height} but the calibration is for "
                f"{intr.width}x{intr.height}"
            )
        timing = intr.timing
        if timing is None:
            raise ConfigError(
                f"camera {cam}: the calibration file has no latency measurement (cameras.{cam}.timing); run "
                "python -m services.drivers.cameras.latency"
            )
        source = factory(cam, src_cfg, role)
        self.readers[cam] = make_reader(self.cfg, source, timing, now_ns=self.now_ns, on_error=self.on_error)
        self._side[cam] = (output, side)

    # ------------------------------------------------------------------------------------------ inputs
    def add_state(self, st: RobotState) -> None:
        with self._poses_lock:
            self.poses.add(st)

    def on_raw(self, f: TimedFrame) -> None:
        """A timed frame from a reader (reader thread)."""
        output, side = self._side[f.camera]
        slot = self._slots[output]
        if side < 0:
            self._offer(slot, (f, None))
            return
        pairer = self.pairers.get(output)
        if pairer is None:
            self._offer(slot, (f, None))
            return
        with slot.cond:
            pairs = pairer.push(side, f)
            resync = pairer.take_resync()
        if resync:
            log.warning("stereo pair out of sync: re-latching both clocks", extra={"output": output})
            for cam, (o, _s) in self._side.items():
                if o == output:
                    self.readers[cam].resync_clock()
        if pairs:
            self._offer(slot, pairs[-1])

    def _offer(self, slot: _Slot, item: tuple[TimedFrame, TimedFrame | None]) -> None:
        with slot.cond:
            if slot.item is not None:
                slot.skipped += 1
            slot.item = item
            slot.cond.notify()

    # ------------------------------------------------------------------------------------------ processing
    def process(self, name: str, item: tuple[TimedFrame, TimedFrame | None]) -> list[tuple[str, CameraFrame]]:
        """Process one capture of output ``name`` into its published frames (also used by tests directly)."""
        out = self.outputs[name]
        stats = self.stats[name]
        left, right = item
        t0 = time.perf_counter()
        if isinstance(out, StereoOutput):
            prod = out.process(left.raw.image, right.raw.image if right is not None else None)
        else:
            prod = out.process(left.raw.image)
        stats.process_ms.add((time.perf_counter() - t0) * 1e3)
        with self._poses_lock:
            T_base_link = self.poses.at(out.link, left.capture_ns)
        if T_base_link is None:
            stats.no_pose += 1
            return []
        pose = T_to_pose7(T_base_link @ out.T_link_camera)
        frames = []
        for kind in out.streams:
            data = getattr(prod, kind)
            frames.append(
                (
                    kind,
                    CameraFrame(
                        camera_id=name,
                        seq=left.seq,
                        capture_ns=left.capture_ns,
                        receive_ns=left.raw.receive_ns,
                        encoding=_ENCODING[kind],  # type: ignore[arg-type]
                        intrinsics=out.intrinsics,
                        T_base_camera=pose,
                        data=data,
                    ),
                )
            )
        stats.last_capture_ns = left.capture_ns
        return frames

    def _worker(self, name: str) -> None:
        slot = self._slots[name]
        stats = self.stats[name]
        while not self._stop.is_set():
            with slot.cond:
                if slot.item is None:
                    slot.cond.wait(0.1)
                item, slot.item = slot.item, None
                stats.skipped = slot.skipped
            if item is None:
                continue
            try:
                frames = self.process(name, item)
            except Exception as e:  # report, keep the pipeline running
                stats.errors += 1
                self.on_error(f"camera output {name}: processing failed: {type(e).__name__}: {e}")
                continue
            for kind, f in frames:
                self.on_frame(kind, f)
            if frames:
                stats.published += 1
                stats.latency_ms.add((self.now_ns() - item[0].capture_ns) / 1e6)

    # ------------------------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        for r in self.readers.values():
            t = ReaderThread(r, self.on_raw)
            self._threads.append(t)
            t.start()
        for name in self.outputs:
            w = threading.Thread(target=self._worker, args=(name,), name=f"cam-out-{name}", daemon=True)
            self._workers.append(w)
            w.start()
        if self._software:
            self._trigger = SoftwareTrigger(self._software, self.cfg.rate_hz)
            self._trigger.start()

    def stop(self) -> None:
        self._stop.set()
        if self._trigger is not None:
            self._trigger.stop()
        for t in self._threads:
            t.stop()
        for w in self._workers:
            w.join(2.0)

    # ------------------------------------------------------------------------------------------ health
    @property
    def all_open(self) -> bool:
        return all(r.state == "open" for r in self.readers.values())

    def counters(self) -> dict[str, int]:
        c: dict[str, int] = {}
        for cam, r in self.readers.items():
            for k, v in r.counts.items():
                c[f"{cam}_{k}"] = v
            if r.clock is not None:
                c[f"{cam}_clock_rejected"] = r.clock.rejected
        for name, p in self.pairers.items():
            c[f"{name}_pairs"] = p.pairs
            c[f"{name}_unpaired_left"] = p.unpaired[0]
            c[f"{name}_unpaired_right"] = p.unpaired[1]
            c[f"{name}_pair_resyncs"] = p.resyncs
        for name, s in self.stats.items():
            c[f"{name}_published"] = s.published
            c[f"{name}_skipped"] = s.skipped
            c[f"{name}_no_pose"] = s.no_pose
            c[f"{name}_errors"] = s.errors
        return c

    def metrics(self) -> dict[str, float]:
        m: dict[str, float] = {}
        now = self.now_ns()
        for cam, r in self.readers.items():
            m[f"{cam}_up"] = 1.0 if r.state == "open" else 0.0
            if r.timer.timing.stamp == "device":  # 0 while frames fall back to receive stamps (or none yet)
                m[f"{cam}_device_stamps"] = 1.0 if r.device_stamps else 0.0
        for name, s in self.stats.items():
            m.update(s.process_ms.summary(f"{name}_process_ms"))
            m.update(s.latency_ms.summary(f"{name}_latency_ms"))
            if s.last_capture_ns is not None:
                m[f"{name}_age_ms"] = (now - s.last_capture_ns) / 1e6
        for name, p in self.pairers.items():
            m[f"{name}_pair_skew_ms"] = p.last_skew_ns / 1e6
        return {k: float(np.round(v, 3)) for k, v in m.items()}
