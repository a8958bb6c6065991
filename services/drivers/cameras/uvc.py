"""UVC cameras (USB video class, e.g. fisheye wrist cameras) through OpenCV ``VideoCapture`` on V4L2.

OpenCV's interface as used here::

    cap = cv2.VideoCapture("/dev/v4l/by-id/...", cv2.CAP_V4L2)   # cap.isOpened() is False for a missing device
    cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG")); cap.set(cv2.CAP_PROP_FRAME_WIDTH, 1280); ...
    ok, bgr = cap.read()                                         # ok False: unplugged or stalled
    cap.release()

UVC frames carry no usable device timestamp here: frames are stamped on arrival (``receive`` timing) and the
measured latency is subtracted. Frames are BGR; they leave this module RGB.
"""

from __future__ import annotations

import contextlib
import glob
import os
from collections.abc import Callable
from typing import Any

import cv2
import numpy as np

from services.drivers.cameras.errors import CameraDisconnected, CameraNotFound, CameraTimeout
from services.drivers.cameras.frames import RawFrame
from services.drivers.cameras.source import UvcSource
from services.drivers.cameras.timing import ClockSample


def _open_capture(device: str) -> Any:
    return cv2.VideoCapture(device, cv2.CAP_V4L2)


class UvcCamera:
    """One UVC camera (``FrameSource``). ``now_ns`` is the robot clock."""

    has_device_clock = False

    def __init__(
        self,
        name: str,
        cfg: UvcSource,
        *,
        rate_hz: float,
        now_ns: Callable[[], int],
        capture_factory: Callable[[str], Any] = _open_capture,
    ) -> None:
        self.name = name
        self.cfg = cfg
        self.rate_hz = rate_hz
        self.now_ns = now_ns
        self._factory = capture_factory
        self._cap: Any = None

    def open(self) -> None:
        self.close()
        cap = self._factory(self.cfg.device)
        if cap is None or not cap.isOpened():
            with contextlib.suppress(Exception):
                cap.release()
            present = sorted(glob.glob("/dev/video*")) + sorted(glob.glob("/dev/v4l/by-id/*"))
            where = "exists but cannot be opened" if os.path.exists(self.cfg.device) else "does not exist"
            raise CameraNotFound(f"camera {self.name}: {self.cfg.device} {where}; video devices: {present or 'none'}")
        c = self.cfg
        cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*c.fourcc))
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, c.width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, c.height)
        cap.set(cv2.CAP_PROP_FPS, self.rate_hz)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, c.buffers)
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if (w, h) != (c.width, c.height):
            cap.release()
            raise CameraNotFound(f"camera {self.name}: {c.device} delivers {w}x{h}, configured {c.width}x{c.height}")
        self._cap = cap

    def read(self, timeout_s: float) -> RawFrame:
        # VideoCapture.read blocks for at most the driver's select timeout (~10 s on V4L2); a False return is
        # a stall or an unplug: the reader reopens the device either way.
        cap = self._cap
        if cap is None:
            raise CameraDisconnected(f"camera {self.name}: not open")
        ok, bgr = cap.read()
        receive = self.now_ns()
        if not ok or bgr is None:
            if not cap.isOpened():
                raise CameraDisconnected(f"camera {self.name}: {self.cfg.device} closed")
            raise CameraTimeout(f"camera {self.name}: no frame")
        if bgr.shape[:2] != (self.cfg.height, self.cfg.width) or bgr.dtype != np.uint8 or bgr.ndim != 3:
            raise CameraDisconnected(f"camera {self.name}: unexpected frame {bgr.shape} {bgr.dtype}")
        return RawFrame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), receive)

    def close(self) -> None:
        cap, self._cap = self._cap, None
        if cap is not None:
            with contextlib.suppress(Exception):
                cap.release()

    def trigger(self) -> None:
        return None

    def clock_sample(self) -> ClockSample | None:
        return None
