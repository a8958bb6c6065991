"""What a camera source delivers (``RawFrame``), the frame after timing (``TimedFrame``) and pixel conversion.

Colour order: every image past a source is RGB (``CameraFrame`` ``rgb8``); OpenCV capture is BGR and GenICam
Bayer mosaics are demosaiced here (PFNC ``BayerRG8`` = an RGGB sensor = ``cv2.COLOR_BayerRGGB2RGB``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.drivers.cameras.errors import CameraError

#: PFNC pixel format -> (channels in the buffer, conversion to RGB or None)
PIXEL_FORMATS: dict[str, tuple[int, int | None]] = {
    "BayerRG8": (1, cv2.COLOR_BayerRGGB2RGB),
    "BayerGB8": (1, cv2.COLOR_BayerGBRG2RGB),
    "BayerGR8": (1, cv2.COLOR_BayerGRBG2RGB),
    "BayerBG8": (1, cv2.COLOR_BayerBGGR2RGB),
    "RGB8": (3, None),
    "BGR8": (3, cv2.COLOR_BGR2RGB),
    "Mono8": (1, cv2.COLOR_GRAY2RGB),
}


def to_rgb(data: np.ndarray, width: int, height: int, pixel_format: str) -> np.ndarray:
    """A GenICam payload (1-D uint8, as harvesters delivers it) -> (H, W, 3) uint8 RGB (a new array)."""
    spec = PIXEL_FORMATS.get(pixel_format)
    if spec is None:
        raise CameraError(f"unsupported pixel format {pixel_format!r}; supported: {', '.join(PIXEL_FORMATS)}")
    ch, code = spec
    if data.dtype != np.uint8 or data.size != width * height * ch:
        raise CameraError(f"{pixel_format} {width}x{height} needs {width * height * ch} bytes, got {data.size}")
    img = data.reshape(height, width, ch) if ch == 3 else data.reshape(height, width)
    return cv2.cvtColor(img, code) if code is not None else img.copy()


@dataclass(frozen=True)
class RawFrame:
    """One image as a source delivered it. ``receive_ns``: robot clock when it reached the host;
    ``device_ns``: the camera's own timestamp (its clock), if it has one; ``frame_id``: the device's frame counter
    (gaps are dropped frames), if it has one."""

    image: np.ndarray  # (H, W, 3) uint8 RGB
    receive_ns: int
    device_ns: int | None = None
    frame_id: int | None = None


@dataclass(frozen=True)
class TimedFrame:
    """A raw frame with its capture time on the robot clock (latency-corrected) and the reader's sequence."""

    camera: str
    seq: int
    capture_ns: int
    raw: RawFrame
