"""The interface every camera device implements, and its configuration (one entry per physical camera)."""

from __future__ import annotations

from typing import Annotated, Literal, Protocol, runtime_checkable

from pydantic import BaseModel, ConfigDict, Field

from services.drivers.cameras.frames import PIXEL_FORMATS, RawFrame
from services.drivers.cameras.timing import ClockSample

Role = Literal["free_run", "primary", "secondary", "software"]
NodeValue = str | int | float | bool


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class GenICamSource(_Section):
    """A GigE Vision / USB3 Vision camera through a GenTL producer (``harvesters``), found by serial number."""

    kind: Literal["genicam"] = "genicam"
    serial: str = Field(min_length=1, description="device serial number (DeviceInfo.serial_number)")
    pixel_format: str = Field(default="BayerRG8", description=f"PFNC format, one of {', '.join(PIXEL_FORMATS)}")
    exposure_us: float | None = Field(default=None, gt=0, description="fixed exposure (us); None = camera's setting")
    gain_db: float | None = Field(default=None, ge=0, description="fixed gain (dB); None = camera's setting")
    buffers: int = Field(default=4, ge=2, le=64, description="GenTL buffers (a small pool keeps frames fresh)")
    node_settings: dict[str, NodeValue] = Field(
        default_factory=dict, description="extra GenICam nodes set in order after the defaults (name -> value)"
    )


class UvcSource(_Section):
    """A UVC (USB video class) camera through OpenCV ``VideoCapture`` (V4L2)."""

    kind: Literal["uvc"] = "uvc"
    device: str = Field(
        min_length=1, description="device path, e.g. /dev/v4l/by-id/usb-...-video-index0 (stable across replugs)"
    )
    fourcc: str = Field(default="MJPG", min_length=4, max_length=4, description="capture format")
    width: int = Field(default=1280, gt=0, description="capture width (px); must match the calibration")
    height: int = Field(default=720, gt=0, description="capture height (px)")
    buffers: int = Field(default=1, ge=1, le=16, description="V4L2 buffers (1 = always the newest frame)")


SourceConfig = Annotated[GenICamSource | UvcSource, Field(discriminator="kind")]


@runtime_checkable
class FrameSource(Protocol):
    """One physical camera. ``open`` raises ``CameraNotFound``; ``read`` raises ``CameraTimeout`` or
    ``CameraDisconnected``; ``close`` never raises. Not thread-safe: one reader thread owns a source (``trigger``
    and ``clock_sample`` may be called from another thread between reads, see each implementation)."""

    name: str
    has_device_clock: bool

    def open(self) -> None: ...

    def read(self, timeout_s: float) -> RawFrame: ...

    def close(self) -> None: ...

    def trigger(self) -> None:
        """Software trigger (``software`` role); a no-op for free-running sources."""

    def clock_sample(self) -> ClockSample | None:
        """Latch the device counter against the robot clock (None if the device has no clock)."""
