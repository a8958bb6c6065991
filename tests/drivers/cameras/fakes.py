"""Named fakes at the hardware boundary: ``FakeHarvester`` (harvesters' ``Harvester`` / ``ImageAcquirer`` /
``Buffer`` interface, raising the real ``genicam`` exceptions) and ``FakeVideoCapture`` (OpenCV's).

A ``FakeGenICamDevice`` is one simulated camera: it exposes at times set by its trigger nodes (free run at
``AcquisitionFrameRate``; ``TriggerSource Line3`` = when its wired primary exposes; ``Software`` = on
``TriggerSoftware``), keeps its own timestamp counter (offset + drift against the robot clock), delivers each
frame ``transfer_ns`` after exposure, holds at most ``num_buffers`` undelivered frames (older ones are lost, so
the frame counter skips), and can be unplugged. Images come from ``render(exposure_ns) -> RGB`` and are sent
in the configured pixel format (Bayer mosaics are built from the RGB image).

Time is a ``FakeClock``: ``fetch`` advances it to the next delivery instead of sleeping, so tests are exact.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from genicam import gentl

Render = Callable[[int], np.ndarray]


class FakeClock:
    """Robot clock for tests: ``now_ns``; ``advance``/``advance_to`` move it (never backwards)."""

    def __init__(self, t0_ns: int = 1_000_000_000) -> None:
        self.t = t0_ns
        self._lock = threading.Lock()

    def now_ns(self) -> int:
        return self.t

    def advance(self, dt_ns: int) -> None:
        with self._lock:
            self.t += max(0, int(dt_ns))

    def advance_to(self, t_ns: int) -> None:
        with self._lock:
            self.t = max(self.t, int(t_ns))


def mosaic_rggb(rgb: np.ndarray) -> np.ndarray:
    """An RGB image as the BayerRG8 sensor would deliver it (one colour sample per pixel)."""
    m = np.empty(rgb.shape[:2], dtype=np.uint8)
    m[0::2, 0::2] = rgb[0::2, 0::2, 0]
    m[0::2, 1::2] = rgb[0::2, 1::2, 1]
    m[1::2, 0::2] = rgb[1::2, 0::2, 1]
    m[1::2, 1::2] = rgb[1::2, 1::2, 2]
    return m


class FakeNode:
    def __init__(self, value: Any = None, on_execute: Callable[[], None] | None = None) -> None:
        self._value = value
        self._on_execute = on_execute
        self.writes: list[Any] = []

    @property
    def value(self) -> Any:
        if callable(self._value):
            return self._value()
        return self._value

    @value.setter
    def value(self, v: Any) -> None:
        self.writes.append(v)
        self._value = v

    def execute(self) -> None:
        if self._on_execute is None:
            raise gentl.InvalidParameterException("not a command node")
        self._on_execute()


class FakeNodeMap:
    """Attribute access like ``genicam.genapi.NodeMap``; a node the device lacks is an AttributeError."""

    def __init__(self, nodes: dict[str, FakeNode]) -> None:
        self.__dict__["_nodes"] = nodes

    def __getattr__(self, name: str) -> FakeNode:
        nodes = self.__dict__["_nodes"]
        if name not in nodes:
            raise AttributeError(name)
        return nodes[name]

    def __dir__(self) -> list[str]:
        return list(self.__dict__["_nodes"])


@dataclass
class _Frame:
    frame_id: int
    exposure_ns: int
    deliver_ns: int


@dataclass
class FakeGenICamDevice:
    serial: str
    clock: FakeClock
    render: Render
    width: int = 64
    height: int = 48
    transfer_ns: int = 8_000_000
    device_offset_ns: int = 5_000_000_000_000  # the camera counter started long before the robot host
    device_drift: float = 20e-6  # 20 ppm fast
    plugged: bool = True
    has_latch: bool = True
    primary: FakeGenICamDevice | None = None  # Line3 wiring (hardware trigger)
    exposures: list[int] = field(default_factory=list)
    _pending: list[_Frame] = field(default_factory=list)
    _next_id: int = 0
    _next_free_run: int | None = None
    _followers: list[FakeGenICamDevice] = field(default_factory=list)
    acquiring: bool = False
    num_buffers: int = 4
    nodes: FakeNodeMap = field(init=False)

    def __post_init__(self) -> None:
        n = {
            name: FakeNode(v)
            for name, v in {
                "TriggerMode": "Off",
                "TriggerSelector": "FrameStart",
                "TriggerSource": "Software",
                "TriggerActivation": "RisingEdge",
                "AcquisitionMode": "Continuous",
                "AcquisitionFrameRateEnable": False,
                "AcquisitionFrameRate": 20.0,
                "LineSelector": "Line0",
                "LineMode": "Input",
                "LineSource": "Off",
                "PixelFormat": "BayerRG8",
                "ExposureAuto": "Continuous",
                "ExposureTime": 5000.0,
                "GainAuto": "Continuous",
                "Gain": 0.0,
            }.items()
        }
        n["TriggerSoftware"] = FakeNode(on_execute=self._software_trigger)
        if self.has_latch:
            n["TimestampLatch"] = FakeNode(on_execute=self._latch)
            n["TimestampLatchValue"] = FakeNode(0)
        self.nodes = FakeNodeMap(n)
        if self.primary is not None:
            self.primary._followers.append(self)

    # device clock -------------------------------------------------------------------------------------
    def device_time(self, robot_ns: int) -> int:
        return int(robot_ns * (1.0 + self.device_drift)) + self.device_offset_ns

    def _latch(self) -> None:
        self._check_plugged()
        self.nodes.TimestampLatchValue._value = self.device_time(self.clock.now_ns())

    # exposures ----------------------------------------------------------------------------------------
    def _mode(self) -> str:
        if self.nodes.TriggerMode.value != "On":
            return "free_run"
        return "line" if self.nodes.TriggerSource.value == "Line3" else "software"

    def _expose(self, t_ns: int) -> None:
        if not (self.acquiring and self.plugged):
            return
        self.exposures.append(t_ns)
        self._pending.append(_Frame(self._next_id, t_ns, t_ns + self.transfer_ns))
        self._next_id += 1
        while len(self._pending) > self.num_buffers:
            self._pending.pop(0)  # buffer overrun: the oldest frame is lost
        for f in self._followers:
            if f._mode() == "line":
                f._expose(t_ns)

    def _software_trigger(self) -> None:
        self._check_plugged()
        if self._mode() == "software":
            self._expose(self.clock.now_ns())

    def run_until(self, t_ns: int) -> None:
        """Free-running exposures up to ``t_ns`` (the fake's notion of the camera running by itself)."""
        if self._mode() != "free_run" or not self.acquiring:
            return
        period = round(1e9 / float(self.nodes.AcquisitionFrameRate.value))
        if self._next_free_run is None:
            self._next_free_run = self.clock.now_ns() + period // 3
        while self._next_free_run <= t_ns:
            self._expose(self._next_free_run)
            self._next_free_run += period

    def _check_plugged(self) -> None:
        if not self.plugged:
            raise gentl.IoException(f"device {self.serial} not reachable")

    def take(self, timeout_s: float) -> _Frame:
        """The next delivered frame, advancing the fake clock up to ``timeout_s``."""
        deadline = self.clock.now_ns() + round(timeout_s * 1e9)
        while True:
            self._check_plugged()
            now = self.clock.now_ns()
            self.run_until(now + 1)
            for p in [self.primary] if self.primary is not None else []:
                p.run_until(now + 1)
            ready = [f for f in self._pending if f.deliver_ns <= now]
            if ready:
                f = ready[0]
                self._pending.remove(f)
                return f
            nxt = min([f.deliver_ns for f in self._pending], default=None)
            if nxt is None or nxt > deadline:
                step = min(deadline, now + 1_000_000) if nxt is None else deadline
                if now >= deadline:
                    raise gentl.TimeoutException()
                self.clock.advance_to(step)
                continue
            self.clock.advance_to(nxt)


@dataclass
class FakeComponent:
    data: np.ndarray
    width: int
    height: int
    data_format: str


class FakeBufferModule:
    def __init__(self, frame_id: int) -> None:
        self.frame_id = frame_id


class FakeBuffer:
    def __init__(self, comp: FakeComponent, timestamp_ns: int, frame_id: int, on_queue: Callable[[], None]) -> None:
        self.payload = type("Payload", (), {"components": [comp]})()
        self.timestamp_ns = timestamp_ns
        self.module = FakeBufferModule(frame_id)
        self._on_queue = on_queue
        self.queued = False

    def queue(self) -> None:
        self.queued = True
        self._on_queue()

    def __enter__(self) -> FakeBuffer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.queue()


class FakeImageAcquirer:
    def __init__(self, dev: FakeGenICamDevice) -> None:
        self.dev = dev
        self.remote_device = type("RemoteDevice", (), {"node_map": dev.nodes})()
        self.num_buffers = 4
        self.outstanding = 0
        self.destroyed = False

    def start(self, *, run_as_thread: bool = False) -> None:
        self.dev._check_plugged()
        self.dev.num_buffers = self.num_buffers
        self.dev.acquiring = True
        self.dev._pending.clear()
        self.dev._next_free_run = None

    def stop(self) -> None:
        self.dev.acquiring = False

    def destroy(self) -> None:
        self.destroyed = True
        self.dev.acquiring = False

    def fetch(self, *, timeout: float = 0, is_raw: bool = False, cycle_s: float | None = None) -> FakeBuffer:
        f = self.dev.take(timeout)
        rgb = self.dev.render(f.exposure_ns)
        fmt = str(self.dev.nodes.PixelFormat.value)
        data = mosaic_rggb(rgb) if fmt == "BayerRG8" else rgb
        comp = FakeComponent(data.reshape(-1).copy(), rgb.shape[1], rgb.shape[0], fmt)
        self.outstanding += 1
        return FakeBuffer(comp, self.dev.device_time(f.exposure_ns), f.frame_id, self._queued)

    def _queued(self) -> None:
        self.outstanding -= 1


class FakeDeviceInfo:
    def __init__(self, dev: FakeGenICamDevice) -> None:
        self.serial_number = dev.serial
        self.property_dict = {"serial_number": dev.serial, "model": "FakeBFS-PGE-23S3C", "vendor": "FakeFLIR"}


class FakeHarvester:
    """``harvesters.core.Harvester`` over a list of fake devices (only plugged ones enumerate)."""

    def __init__(self, devices: list[FakeGenICamDevice]) -> None:
        self.devices = devices
        self.files: list[str] = []
        self.device_info_list: list[FakeDeviceInfo] = []
        self.created: list[FakeImageAcquirer] = []
        self.was_reset = False

    def add_file(self, file_path: str, check_existence: bool = False, check_validity: bool = False) -> None:
        if file_path not in self.files:
            self.files.append(file_path)

    def update(self) -> None:
        self.device_info_list = [FakeDeviceInfo(d) for d in self.devices if d.plugged and self.files]

    def create(self, search_key: Any = None, *, config: Any = None) -> FakeImageAcquirer:
        if not isinstance(search_key, dict):
            raise ValueError("undefined search key given: provide valid search key")
        hits = [d for d in self.devices if d.plugged and d.serial == search_key.get("serial_number")]
        if len(hits) != 1:
            raise ValueError("no device found: provide sufficient search key")
        ia = FakeImageAcquirer(hits[0])
        self.created.append(ia)
        return ia

    def reset(self) -> None:
        self.was_reset = True


class FakeVideoCapture:
    """``cv2.VideoCapture`` of one UVC device: frames at ``fps`` on the fake clock, ``transfer_ns`` late, BGR.

    ``CAP_PROP_POS_MSEC`` is the last read buffer's V4L2 timestamp (OpenCV's V4L2 backend): ``buffer_stamp(k,
    exposure_ns)`` of frame ``k`` (ms; e.g. the exposure on CLOCK_MONOTONIC), 0 before the first read and
    always 0 when ``buffer_stamp`` is None (a driver without buffer timestamps)."""

    def __init__(
        self,
        clock: FakeClock,
        render: Render,
        *,
        width: int = 64,
        height: int = 48,
        transfer_ns: int = 30_000_000,
        present: bool = True,
        buffer_stamp: Callable[[int, int], float] | None = None,
    ) -> None:
        import cv2

        self._cv2 = cv2
        self.clock = clock
        self.render = render
        self.size = (width, height)
        self.transfer_ns = transfer_ns
        self.present = present
        self.unplugged = False
        self.props: dict[int, float] = {}
        self.released = False
        self._next: int | None = None
        self._t0 = 0
        self.exposures: list[int] = []
        self.buffer_stamp = buffer_stamp
        self._frames = 0
        self._pos_msec = 0.0

    def isOpened(self) -> bool:
        return self.present and not self.unplugged and not self.released

    def set(self, prop: int, value: float) -> bool:
        self.props[prop] = value
        return True

    def get(self, prop: int) -> float:
        cv2 = self._cv2
        if prop == cv2.CAP_PROP_FRAME_WIDTH:
            return float(self.size[0])
        if prop == cv2.CAP_PROP_FRAME_HEIGHT:
            return float(self.size[1])
        if prop == cv2.CAP_PROP_POS_MSEC:
            return self._pos_msec
        return self.props.get(prop, 0.0)

    def read(self) -> tuple[bool, np.ndarray | None]:
        """The newest frame that has arrived (one V4L2 buffer: older ones are gone), else wait for the next."""
        if not self.isOpened():
            return False, None
        period = round(1e9 / float(self.props.get(self._cv2.CAP_PROP_FPS, 20.0)))
        if self._next is None:
            self._t0 = self.clock.now_ns()
            self._next = 0
        now = self.clock.now_ns()
        k = max(self._next, (now - self.transfer_ns - self._t0) // period)
        exposure = self._t0 + k * period
        self.clock.advance_to(exposure + self.transfer_ns)
        self._next = k + 1
        if self.unplugged:
            return False, None
        self.exposures.append(exposure)
        if self.buffer_stamp is not None:
            self._pos_msec = float(self.buffer_stamp(self._frames, exposure))
        self._frames += 1
        rgb = self.render(exposure)
        return True, self._cv2.cvtColor(rgb, self._cv2.COLOR_RGB2BGR)

    def release(self) -> None:
        self.released = True


class WallFakeClock(FakeClock):
    """The robot's monotonic clock for real-time tests: fakes that 'advance' it sleep instead."""

    def __init__(self) -> None:
        import time

        self._time = time
        super().__init__(time.monotonic_ns())

    def now_ns(self) -> int:
        return self._time.monotonic_ns()

    def advance(self, dt_ns: int) -> None:
        self._time.sleep(max(0, dt_ns) / 1e9)

    def advance_to(self, t_ns: int) -> None:
        self._time.sleep(max(0, t_ns - self.now_ns()) / 1e9)
