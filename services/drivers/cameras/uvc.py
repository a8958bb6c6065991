"""UVC cameras (USB video class, e.g. fisheye wrist cameras) through OpenCV ``VideoCapture`` on V4L2.

OpenCV's interface as used here::

    cap = cv2.VideoCapture("/dev/v4l/by-id/...", cv2.CAP_V4L2)   # cap.isOpened() is False for a missing device
    cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG")); cap.set(cv2.CAP_PROP_FRAME_WIDTH, 1280); ...
    ok, bgr = cap.read()                                         # ok False: unplugged or stalled
    cap.get(cv2.CAP_PROP_POS_MSEC)       # V4L2: the dequeued buffer's timestamp (ms), 0 before the first frame
    cap.release()

Timestamps: OpenCV's V4L2 backend returns the last dequeued buffer's ``timestamp`` as ``CAP_PROP_POS_MSEC``
(``tv_sec * 1000 + tv_usec / 1000``, 0 before the first frame). uvcvideo stamps buffers on CLOCK_MONOTONIC
(``V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC``) at the start of the frame, so it does not carry the jitter of when our
read got scheduled. That counter is this camera's "device clock": ``clock_sample`` latches CLOCK_MONOTONIC
between two robot-clock reads (on the robot host the robot clock *is* CLOCK_MONOTONIC, so the mapping is the
identity, but nothing assumes it), and ``timing.stamp: device`` in the calibration file selects these stamps
(``timing.FrameTimer`` checks each against the receive time and falls back, counted and reported, when one is
unusable). A driver without buffer timestamps reads 0: the frame gets no device stamp. With
``timing.stamp: receive`` frames are stamped on arrival instead. Frames are BGR; they leave this module RGB.
"""

from __future__ import annotations

import contextlib
import glob
import math
import os
import time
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
    """One UVC camera (``FrameSource``). ``now_ns`` is the robot clock, ``monotonic_ns`` the clock V4L2 stamps
    buffers on (CLOCK_MONOTONIC)."""

    has_device_clock = True

    def __init__(
        self,
        name: str,
        cfg: UvcSource,
        *,
        rate_hz: float,
        now_ns: Callable[[], int],
        capture_factory: Callable[[str], Any] = _open_capture,
        monotonic_ns: Callable[[], int] = time.monotonic_ns,
    ) -> None:
        self.name = name
        self.cfg = cfg
        self.rate_hz = rate_hz
        self.now_ns = now_ns
        self.monotonic_ns = monotonic_ns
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
        ms = float(cap.get(cv2.CAP_PROP_POS_MSEC))
        device_ns = round(ms * 1e6) if math.isfinite(ms) and ms > 0 else None  # 0: no buffer timestamps
        return RawFrame(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), receive, device_ns)

    def close(self) -> None:
        cap, self._cap = self._cap, None
        if cap is not None:
            with contextlib.suppress(Exception):
                cap.release()

    def trigger(self) -> None:
        return None

    def clock_sample(self) -> ClockSample | None:
        before = self.now_ns()
        mono = self.monotonic_ns()
        return ClockSample(before, mono, self.now_ns())
