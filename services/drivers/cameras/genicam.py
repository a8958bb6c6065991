"""GenICam cameras (the FLIR Blackfly S head pair, GigE Vision) through ``harvesters`` and a GenTL producer.

harvesters' interface as used here (harvesters 1.4, ``harvesters.core``)::

    h = Harvester(); h.add_file("/opt/spinnaker/lib/spinnaker-gentl/Spinnaker_GenTL.cti"); h.update()
    h.device_info_list                          # DeviceInfo objects (.serial_number, .property_dict, ...)
    ia = h.create({"serial_number": "21234567"})   # ValueError when no / several devices match
    ia.remote_device.node_map.<Node>.value = v  # GenICam features; Command nodes: .execute()
    ia.num_buffers = 4; ia.start()
    with ia.fetch(timeout=0.5) as buf:          # genicam.gentl.TimeoutException after timeout (s)
        c = buf.payload.components[0]           # c.data (1-D uint8), c.width, c.height, c.data_format (PFNC)
        buf.timestamp_ns, buf.module.frame_id   # device timestamp (ns, the camera's clock), frame counter
    ia.stop(); ia.destroy(); h.reset()

Incomplete buffers never reach us (``fetch`` re-queues them and waits on); a lost link surfaces as a
``genicam.gentl`` / ``genicam.genapi`` ``GenericException`` from ``fetch`` -> ``CameraDisconnected``.

Roles set the trigger nodes (SFNC names, as on the FLIR BFS): ``free_run`` and ``primary`` run at
``AcquisitionFrameRate``; the primary drives its exposure signal out on Line1 (``LineSource ExposureActive``),
which is wired to the secondary's Line3 (``TriggerSource Line3``, hardware-synchronised pair); ``software``
exposes on every ``TriggerSoftware`` command. ``node_settings`` in the config are applied after these.
"""

from __future__ import annotations

import contextlib
import glob
import os
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from services.drivers.cameras.errors import CameraDisconnected, CameraError, CameraNotFound, CameraTimeout
from services.drivers.cameras.frames import RawFrame, to_rgb
from services.drivers.cameras.source import GenICamSource, NodeValue, Role
from services.drivers.cameras.timing import ClockSample

ENV_GENTL = "GENICAM_GENTL64_PATH"
#: (latch command, latched value) node pairs, SFNC first, then the GigE Vision legacy names
LATCH_NODES = (("TimestampLatch", "TimestampLatchValue"), ("GevTimestampControlLatch", "GevTimestampValue"))


def role_nodes(role: Role, rate_hz: float) -> list[tuple[str, NodeValue]]:
    """GenICam node settings for a trigger role, in the order they must be written."""
    nodes: list[tuple[str, NodeValue]] = [("TriggerMode", "Off"), ("AcquisitionMode", "Continuous")]
    if role in ("free_run", "primary"):
        nodes += [("AcquisitionFrameRateEnable", True), ("AcquisitionFrameRate", float(rate_hz))]
    if role == "primary":
        nodes += [("LineSelector", "Line1"), ("LineMode", "Output"), ("LineSource", "ExposureActive")]
    if role == "secondary":
        nodes += [
            ("TriggerSelector", "FrameStart"),
            ("TriggerSource", "Line3"),
            ("TriggerActivation", "RisingEdge"),
            ("TriggerMode", "On"),
        ]
    if role == "software":
        nodes += [("TriggerSelector", "FrameStart"), ("TriggerSource", "Software"), ("TriggerMode", "On")]
    return nodes


def find_producers(configured: list[str]) -> list[str]:
    """The GenTL producer files (.cti): the configured ones, else every .cti in ``$GENICAM_GENTL64_PATH``."""
    if configured:
        missing = [p for p in configured if not Path(p).is_file()]
        if missing:
            raise CameraError(f"GenTL producer files do not exist: {missing}")
        return list(configured)
    dirs = [d for d in os.environ.get(ENV_GENTL, "").split(os.pathsep) if d]
    found = sorted({f for d in dirs for f in glob.glob(os.path.join(d, "*.cti"))})
    if not found:
        raise CameraError(
            f"no GenTL producer: set 'gentl_producers' in the cameras config or ${ENV_GENTL} "
            "(FLIR: install Spinnaker, which provides Spinnaker_GenTL.cti)"
        )
    return found


def _default_harvester() -> Any:
    try:
        from harvesters.core import Harvester
    except ImportError as e:
        raise CameraError("GenICam cameras need harvesters: pip install 'hommi-runtime[cameras]'") from e
    return Harvester()


def _genicam_errors() -> tuple[type[BaseException], type[BaseException]]:
    """(timeout, any other GenTL/GenApi error) exception classes of the genicam package."""
    try:
        from genicam import genapi, gentl
    except ImportError as e:
        raise CameraError("GenICam cameras need the genicam package: pip install 'hommi-runtime[cameras]'") from e
    return gentl.TimeoutException, (gentl.GenericException, genapi.GenericException)  # type: ignore[return-value]


class GenICamCamera:
    """One GenICam camera (``FrameSource``). ``now_ns`` is the robot clock."""

    has_device_clock = True

    def __init__(
        self,
        name: str,
        cfg: GenICamSource,
        *,
        producers: list[str],
        role: Role,
        rate_hz: float,
        now_ns: Callable[[], int],
        harvester_factory: Callable[[], Any] = _default_harvester,
    ) -> None:
        self.name = name
        self.cfg = cfg
        self.producers = producers
        self.role = role
        self.rate_hz = rate_hz
        self.now_ns = now_ns
        self._factory = harvester_factory
        self._h: Any = None
        self._ia: Any = None
        self._nodes: Any = None
        self._latch: tuple[str, str] | None = None
        self._lock = threading.Lock()  # node-map access from the trigger thread vs the reader
        self._timeout_exc, self._errors = _genicam_errors()

    # ------------------------------------------------------------------------------------------ lifecycle
    def open(self) -> None:
        self.close()
        h = self._factory()
        try:
            for p in self.producers:
                h.add_file(p)
            h.update()
            serials = [str(getattr(d, "serial_number", "?")) for d in h.device_info_list]
            if self.cfg.serial not in serials:
                raise CameraNotFound(
                    f"camera {self.name}: no device with serial {self.cfg.serial!r}; "
                    f"devices found: {serials or 'none'} (producers: {self.producers})"
                )
            try:
                ia = h.create({"serial_number": self.cfg.serial})
            except (ValueError, *self._errors) as e:
                raise CameraNotFound(f"camera {self.name}: cannot open serial {self.cfg.serial!r}: {e}") from e
        except BaseException:
            with contextlib.suppress(Exception):
                h.reset()
            raise
        self._h, self._ia, self._nodes = h, ia, ia.remote_device.node_map
        try:
            self._configure()
            ia.num_buffers = self.cfg.buffers
            ia.start()
        except self._errors as e:
            self.close()
            raise CameraDisconnected(f"camera {self.name}: setup failed: {e}") from e
        except CameraError:
            self.close()
            raise

    def _configure(self) -> None:
        settings = [*role_nodes(self.role, self.rate_hz), ("PixelFormat", self.cfg.pixel_format)]
        if self.cfg.exposure_us is not None:
            settings += [("ExposureAuto", "Off"), ("ExposureTime", float(self.cfg.exposure_us))]
        if self.cfg.gain_db is not None:
            settings += [("GainAuto", "Off"), ("Gain", float(self.cfg.gain_db))]
        settings += list(self.cfg.node_settings.items())
        for node, value in settings:
            self._set(node, value)
        self._latch = next(
            (pair for pair in LATCH_NODES if all(hasattr(self._nodes, n) for n in pair)),
            None,
        )

    def _set(self, node: str, value: NodeValue) -> None:
        n = getattr(self._nodes, node, None)
        if n is None:
            raise CameraError(f"camera {self.name}: GenICam node {node!r} does not exist on this device")
        try:
            n.value = value
        except self._errors as e:
            raise CameraError(f"camera {self.name}: cannot set {node} = {value!r}: {e}") from e

    def close(self) -> None:
        ia, h = self._ia, self._h
        self._ia = self._h = self._nodes = None
        if ia is not None:
            with contextlib.suppress(Exception):
                ia.stop()
            with contextlib.suppress(Exception):
                ia.destroy()
        if h is not None:
            with contextlib.suppress(Exception):
                h.reset()

    # ------------------------------------------------------------------------------------------ frames
    def read(self, timeout_s: float) -> RawFrame:
        ia = self._ia
        if ia is None:
            raise CameraDisconnected(f"camera {self.name}: not open")
        try:
            buf = ia.fetch(timeout=timeout_s)
        except self._timeout_exc as e:
            raise CameraTimeout(f"camera {self.name}: no frame within {timeout_s} s") from e
        except self._errors as e:
            raise CameraDisconnected(f"camera {self.name}: {type(e).__name__}: {e}") from e
        receive = self.now_ns()
        try:
            with buf:
                c = buf.payload.components[0]
                img = to_rgb(c.data, int(c.width), int(c.height), str(c.data_format))
                device_ns = int(buf.timestamp_ns)
                frame_id = int(buf.module.frame_id)
        except self._errors as e:
            raise CameraDisconnected(f"camera {self.name}: reading the buffer failed: {e}") from e
        return RawFrame(img, receive, device_ns, frame_id)

    def trigger(self) -> None:
        if self.role != "software":
            return
        with self._lock:
            nodes = self._nodes
            if nodes is None:
                return
            try:
                nodes.TriggerSoftware.execute()
            except self._errors as e:
                raise CameraDisconnected(f"camera {self.name}: software trigger failed: {e}") from e

    def clock_sample(self) -> ClockSample | None:
        with self._lock:
            if self._nodes is None or self._latch is None:
                return None
            cmd, val = self._latch
            try:
                before = self.now_ns()
                getattr(self._nodes, cmd).execute()
                after = self.now_ns()
                device = int(getattr(self._nodes, val).value)
            except self._errors as e:
                raise CameraDisconnected(f"camera {self.name}: timestamp latch failed: {e}") from e
            return ClockSample(before, device, after)
