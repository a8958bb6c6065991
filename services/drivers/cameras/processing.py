"""Raw camera images -> the images the policy was trained on (no transport, no clocks).

- ``StereoOutput`` (head): rectify both images to the output view's pinhole (``common.camera_geometry``), with
  ``margin_px`` extra columns on the left so the matcher's search range covers the whole published width;
  depth from the configured matcher (``common.stereo``: SGBM on the CPU by default, a plug-in otherwise),
  optionally at a reduced ``depth_scale``; depth outside ``[min_depth_m, max_depth_m]`` is 0; pointmap in the
  rectified left camera's optical frame (OpenCV axes); everything letterboxed like the training data.
- ``MonoOutput`` (wrists): undistort (pinhole or fisheye) to the view's pinhole and letterbox.

Training data (notes-data.md): RGB uint8 in RGB order, 4:3 content letterboxed to squares (head 512, wrists
224), INTER_AREA resize; the head pointmap is float32 metres in the head optical frame, (0, 0, 0) = no point,
including the letterbox rows.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from common.calibration import CalibrationFile, View
from common.camera_geometry import Undistorter, inner_K, letterbox, output_T_link_camera, rectify_pair, view_intrinsics
from common.pointmap import depth_to_pointmap
from common.schemas import Intrinsics
from common.stereo import RectifiedPair, SgbmMatcher, StereoDepth, make_matcher


@dataclass
class Products:
    """One capture's published arrays (None for streams not requested) and the time each stage took (ms)."""

    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    pointmap: np.ndarray | None = None
    stage_ms: dict[str, float] = field(default_factory=dict)


def _scaled_view(view: View, s: float) -> View:
    if s == 1.0:
        return view
    w, h = round(view.width * s), round(view.inner_height * s)
    return View(width=w, height=h, inner_height=h, fx=view.fx * w / view.width)


class StereoOutput:
    """A stereo output (``outputs.<name>.stereo`` in the calibration file)."""

    def __init__(
        self,
        calib: CalibrationFile,
        name: str,
        *,
        streams: tuple[str, ...],
        matcher: str = "sgbm",
        matcher_options: dict[str, Any] | None = None,
        margin_px: int | None = None,
        depth_scale: float = 1.0,
        min_depth_m: float = 0.1,
        max_depth_m: float = 4.0,
        supersample: int = 2,
    ) -> None:
        o = calib.output(name)
        if o.stereo is None:
            raise ValueError(f"output {name!r} is not a stereo output")
        pair = calib.pair(o.stereo)
        self.name = name
        self.streams = streams
        self.view = o.view
        self.intrinsics: Intrinsics = view_intrinsics(o.view)
        self.link, self.T_link_camera = output_T_link_camera(calib, name)
        left, right = calib.camera(pair.left), calib.camera(pair.right)
        rect = rectify_pair(left, right, pair)
        self.baseline_m = rect.baseline_m
        self.depth_scale = depth_scale
        self.need_depth = bool({"depth", "pointmap"} & set(streams))
        dview = _scaled_view(o.view, depth_scale)
        pair_geom = RectifiedPair(dview.width, dview.inner_height, dview.fx, rect.baseline_m)
        m = make_matcher(matcher, pair_geom, matcher_options)
        if margin_px is None:
            margin_px = m.max_disparity + 1 if isinstance(m, SgbmMatcher) else 0
        self.margin_px = int(margin_px)  # at the depth resolution
        self.stereo = StereoDepth(
            dview.fx, rect.baseline_m, matcher=m, min_depth_m=min_depth_m, max_depth_m=max_depth_m
        )
        # Both images rectified once at full view resolution, with the margin (scaled) on the left.
        self._margin_full = round(self.margin_px / depth_scale) if self.need_depth else 0
        size = (o.view.width + self._margin_full, o.view.inner_height)
        K = inner_K(o.view, self._margin_full)
        self._und_left = Undistorter(left, K, size, rect.R_left, supersample=supersample)
        self._und_right = (
            Undistorter(right, K, size, rect.R_right, supersample=supersample) if self.need_depth else None
        )
        self.raw_shape = (left.height, left.width)

    def process(self, left: np.ndarray, right: np.ndarray | None) -> Products:
        out = Products()
        t0 = time.perf_counter()
        ml = self._margin_full
        rl = self._und_left(left)
        rgb = rl[:, ml:]
        if self.need_depth:
            if right is None or self._und_right is None:
                raise ValueError(f"output {self.name}: depth needs the right image")
            rr = self._und_right(right)
            t1 = time.perf_counter()
            out.stage_ms["rectify"] = (t1 - t0) * 1e3
            if self.depth_scale != 1.0:
                size = (round(rl.shape[1] * self.depth_scale), round(rl.shape[0] * self.depth_scale))
                dl = cv2.resize(rl, size, interpolation=cv2.INTER_AREA)
                dr = cv2.resize(rr, size, interpolation=cv2.INTER_AREA)
            else:
                dl, dr = rl, rr
            d = self.stereo.depth(dl, dr)[:, self.margin_px :]
            t2 = time.perf_counter()
            out.stage_ms["match"] = (t2 - t1) * 1e3
            if d.shape != rgb.shape[:2]:
                d = cv2.resize(d, (rgb.shape[1], rgb.shape[0]), interpolation=cv2.INTER_NEAREST)
            depth = letterbox(np.ascontiguousarray(d), self.view)
            if "depth" in self.streams:
                out.depth = depth
            if "pointmap" in self.streams:
                out.pointmap = depth_to_pointmap(depth, self.intrinsics)
            out.stage_ms["pointmap"] = (time.perf_counter() - t2) * 1e3
        else:
            out.stage_ms["rectify"] = (time.perf_counter() - t0) * 1e3
        if "rgb" in self.streams:
            out.rgb = letterbox(np.ascontiguousarray(rgb), self.view)
        return out


class MonoOutput:
    """A single-camera output (``outputs.<name>.camera``): undistorted RGB only."""

    def __init__(self, calib: CalibrationFile, name: str, *, supersample: int = 2) -> None:
        o = calib.output(name)
        if o.camera is None:
            raise ValueError(f"output {name!r} is not a single-camera output")
        cam = calib.camera(o.camera)
        self.name = name
        self.streams = ("rgb",)
        self.view = o.view
        self.intrinsics = view_intrinsics(o.view)
        self.link, self.T_link_camera = output_T_link_camera(calib, name)
        self._und = Undistorter.for_view(cam, o.view, supersample=supersample)
        self.raw_shape = (cam.height, cam.width)

    def process(self, image: np.ndarray) -> Products:
        t0 = time.perf_counter()
        rgb = letterbox(self._und(image), self.view)
        return Products(rgb=rgb, stage_ms={"undistort": (time.perf_counter() - t0) * 1e3})
