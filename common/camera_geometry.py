"""Camera geometry shared by the camera driver, the sim and the calibration tool.

- ``view_intrinsics``: the pinhole ``Intrinsics`` of a published (letterboxed) image.
- ``letterbox``: pad an image, depth map or pointmap with zero rows to the view's size.
- ``rectify_pair``: the rectification rotations and the rectified left frame of a calibrated stereo pair.
- ``Undistorter``: raw camera image (pinhole + distortion or fisheye) -> a view's centred pinhole image, rotated
  by a rectification if given, with supersampling and ``INTER_AREA`` like the training data's resize.
- ``output_T_link_camera``: the published frame of an output in its link (mount, plus the rectification).

Pixel convention (OpenCV, ``common.pointmap``): integer coordinates are pixel centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from common.calibration import CalibrationFile, CameraIntrinsics, StereoPairCalibration, View
from common.geometry import T_inv, make_T, pose7_to_T
from common.schemas import Intrinsics


def view_intrinsics(view: View) -> Intrinsics:
    """Intrinsics of the published image (letterbox included): centred principal point, square pixels."""
    return Intrinsics(
        width=view.width,
        height=view.height,
        fx=view.fx,
        fy=view.fx,
        cx=(view.width - 1) / 2.0,
        cy=view.pad_top + (view.inner_height - 1) / 2.0,
    )


def inner_K(view: View, left_margin_px: int = 0) -> np.ndarray:
    """3x3 K of the view's content rows (no letterbox); ``left_margin_px`` extra columns on the left shift cx."""
    f = view.fx
    return np.array(
        [[f, 0.0, (view.width - 1) / 2.0 + left_margin_px], [0.0, f, (view.inner_height - 1) / 2.0], [0.0, 0.0, 1.0]]
    )


def letterbox(a: np.ndarray, view: View) -> np.ndarray:
    """Pad (inner_height, W, ...) to (height, W, ...) with zeros, centred (black RGB, depth 0, no point)."""
    if a.shape[:2] != (view.inner_height, view.width):
        raise ValueError(f"letterbox expects {view.inner_height}x{view.width}, got {a.shape[:2]}")
    if view.inner_height == view.height:
        return a
    out = np.zeros((view.height, *a.shape[1:]), dtype=a.dtype)
    out[view.pad_top : view.pad_top + view.inner_height] = a
    return out


@dataclass(frozen=True)
class RectifiedStereo:
    """``R_left``/``R_right``: rotations taking physical camera coordinates to rectified ones (``p_rect = R p``).
    ``T_left_rect``: the rectified left frame in the physical left frame. ``baseline_m``: the right rectified
    camera sits at ``(baseline_m, 0, 0)`` in the rectified left frame."""

    R_left: np.ndarray
    R_right: np.ndarray
    baseline_m: float
    T_left_rect: np.ndarray


def rectify_pair(left: CameraIntrinsics, right: CameraIntrinsics, pair: StereoPairCalibration) -> RectifiedStereo:
    """Bouguet rectification (``cv2.stereoRectify``) of a calibrated pair; the rotations depend on the extrinsics
    only, so they hold for pinhole and fisheye pairs alike."""
    T_lr = pose7_to_T(np.asarray(pair.T_left_right))
    T_rl = T_inv(T_lr)  # p_right = T_rl p_left
    R1, R2, *_ = cv2.stereoRectify(
        left.K(),
        np.zeros(5),
        right.K(),
        np.zeros(5),
        (left.width, left.height),
        T_rl[:3, :3],
        T_rl[:3, 3].reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY,
        alpha=-1,
    )
    c_right = R1 @ T_lr[:3, 3]
    if c_right[0] <= 0 or np.hypot(c_right[1], c_right[2]) > 1e-6 * max(1.0, abs(c_right[0])):
        raise ValueError(
            f"stereo pair {pair.left}/{pair.right}: the right camera is not on the rectified +x axis "
            f"({c_right.round(6).tolist()}); are left and right swapped?"
        )
    return RectifiedStereo(R1, R2, float(c_right[0]), make_T(R1.T, np.zeros(3)))


def scale_K(K: np.ndarray, s: float) -> np.ndarray:
    """K of the same camera sampled ``s`` times denser (pixel centres at integers: c' = (c + 0.5) s - 0.5)."""
    out = np.array(K, dtype=np.float64)
    out[0, 0] *= s
    out[1, 1] *= s
    out[0, 2] = (out[0, 2] + 0.5) * s - 0.5
    out[1, 2] = (out[1, 2] + 0.5) * s - 0.5
    return out


class Undistorter:
    """Remaps one camera's raw images to an ideal pinhole ``K_out`` of ``size_out`` = (width, height).

    ``R``: rectification rotation (``p_out = R p_camera``), identity for a plain undistortion. ``supersample``:
    the remap runs at that many times the output resolution, then ``INTER_AREA`` shrinks it (anti-aliasing; the
    training images were area-resized from 1920x1440). Pixels the camera does not see are black / 0.
    """

    def __init__(
        self,
        cam: CameraIntrinsics,
        K_out: np.ndarray,
        size_out: tuple[int, int],
        R: np.ndarray | None = None,
        *,
        supersample: int = 2,
    ) -> None:
        if supersample < 1:
            raise ValueError(f"supersample must be >= 1, got {supersample}")
        self.cam = cam
        self.size_out = size_out
        self.supersample = s = supersample
        R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
        size = (size_out[0] * s, size_out[1] * s)
        P = scale_K(K_out, s)
        if cam.model == "fisheye":
            m1, m2 = cv2.fisheye.initUndistortRectifyMap(cam.K(), cam.D(), R, P, size, cv2.CV_32FC1)
        else:
            m1, m2 = cv2.initUndistortRectifyMap(cam.K(), cam.D(), R, P, size, cv2.CV_32FC1)
        # Rays outside the sensor map outside the image: remap fills them with the border value (0).
        self.coverage = float(np.mean((m1 >= 0) & (m1 <= cam.width - 1) & (m2 >= 0) & (m2 <= cam.height - 1)))
        self._m1, self._m2 = cv2.convertMaps(m1, m2, cv2.CV_16SC2)

    @classmethod
    def for_view(
        cls, cam: CameraIntrinsics, view: View, R: np.ndarray | None = None, *, supersample: int = 2
    ) -> Undistorter:
        """To a view's content rows (``view.inner_height`` x ``view.width``)."""
        return cls(cam, inner_K(view), (view.width, view.inner_height), R, supersample=supersample)

    @property
    def in_shape(self) -> tuple[int, int]:
        return (self.cam.height, self.cam.width)

    def __call__(self, raw: np.ndarray) -> np.ndarray:
        if raw.shape[:2] != self.in_shape:
            raise ValueError(f"camera image is {raw.shape[:2]}, the calibration is for {self.in_shape}")
        out = cv2.remap(raw, self._m1, self._m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        if self.supersample > 1:
            out = cv2.resize(out, self.size_out, interpolation=cv2.INTER_AREA)
        return out


def output_T_link_camera(calib: CalibrationFile, output: str) -> tuple[str, np.ndarray]:
    """(link, 4x4 pose of the output's published optical frame in that link): the physical camera's mount,
    followed by the rectification rotation for a stereo output."""
    o = calib.output(output)
    cam = calib.output_camera(output)
    mount = calib.mount(cam)
    T = pose7_to_T(np.asarray(mount.T_link_camera))
    if o.stereo is not None:
        pair = calib.pair(o.stereo)
        rect = rectify_pair(calib.camera(pair.left), calib.camera(pair.right), pair)
        T = T @ rect.T_left_rect
    return mount.link, T
