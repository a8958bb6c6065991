"""Camera errors: each names the camera and what was found instead."""

from __future__ import annotations

from common.errors import HommiError


class CameraError(HommiError):
    """A camera cannot be used as configured."""


class CameraNotFound(CameraError):
    """The configured device is not there (message lists the devices that are)."""


class CameraDisconnected(CameraError):
    """The device stopped delivering (unplugged, link down, producer error)."""


class CameraTimeout(CameraError):
    """No frame within the read timeout (the device may still be there)."""
