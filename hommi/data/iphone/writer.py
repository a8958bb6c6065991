"""Write recordings in the exact iPhUMI layout (``layout.py``), as the app does: the test fixtures, the ingest
benchmark and the simulated-human demonstrations (issue 13) all use this writer, so the ingest reads them through
the same code as a real export.

What it reproduces from the app (``DemonstrationData.logFrame``, ``VideoWriter``, ``DepthVideoWriter``):
- one ``add_frame`` per ARFrame: ``poseTimes``/``poseTransforms`` (demonstrations only), ``rgbTimes`` (appended
  even when the video writer drops the frame: ``drop_rgb=True``), ``depthTimes`` + ``depthFrameIsRepeat`` (a
  missing depth repeats the last frame), ``ultrawideRGBTimes`` (``""`` without an ultrawide frame);
- videos: H.264 in a QuickTime container (``.mp4`` name), presentation times = the ARKit clock at 1/10000 s,
  starting at the stream's first frame; depth: headerless little-endian float16 frames;
- times: ISO-8601 UTC with milliseconds of ``t_true + clock_offset_s`` (the phone's own wall clock);
- gripper-calibration recordings keep only the ultrawide video and the JSON.
"""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path
from typing import Literal

import av
import numpy as np

from hommi.data.iphone.layout import (
    SUFFIX_DEPTH,
    SUFFIX_JSON,
    SUFFIX_RGB,
    SUFFIX_ULTRAWIDE,
    RecordingName,
    format_time,
    recording_dir,
)

PTS_HZ = 10000  # the app's CMTime timescale


class VideoWriter:
    """H.264 in a QuickTime container; ``write(img, t)`` with ``t`` on the ARKit clock (s)."""

    def __init__(
        self,
        path: Path,
        width: int,
        height: int,
        *,
        fps: float = 60.0,
        crf: int = 23,
        preset: str = "veryfast",
        bframes: int = 0,
    ) -> None:
        self.path = path
        self._c = av.open(str(path), "w", format="mov")
        s = self._c.add_stream("libx264", rate=Fraction(round(fps * 1000), 1000))
        s.width, s.height, s.pix_fmt = width, height, "yuv420p"
        s.time_base = Fraction(1, PTS_HZ)
        s.codec_context.time_base = Fraction(1, PTS_HZ)
        s.options = {"crf": str(crf), "preset": preset, "bf": str(bframes)}
        self._s = s
        self._t0: float | None = None
        self._last = -1

    def write(self, img: np.ndarray, t_arkit: float) -> None:
        if self._t0 is None:
            self._t0 = t_arkit
        pts = round((t_arkit - self._t0) * PTS_HZ)
        if pts <= self._last:
            raise ValueError(f"{self.path}: frame times must increase ({t_arkit})")
        self._last = pts
        f = av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24" if img.ndim == 3 else "gray")
        f.pts = pts
        f.time_base = Fraction(1, PTS_HZ)
        for p in self._s.encode(f):
            self._c.mux(p)

    def close(self) -> None:
        for p in self._s.encode():
            self._c.mux(p)
        self._c.close()


class RecordingWriter:
    """One phone's recording. Call ``add_frame`` per ARFrame, then ``close()`` (returns the JSON path)."""

    def __init__(
        self,
        root: str | Path,
        name: RecordingName,
        *,
        K_main: np.ndarray,
        K_ultrawide: np.ndarray,
        main_size: tuple[int, int] = (1920, 1440),
        ultrawide_size: tuple[int, int] = (640, 480),
        sides_present: list[str] | None = None,
        gripper_calibration_run_name: str = "",
        gripper_id: str = "default",
        clock_offset_s: float = 0.0,
        arkit_clock_origin_s: float = 1000.0,
        device_identifier: str = "iPhone16,1",
        device_name: str = "iPhone 15 Pro",
        is_voice_host: bool = False,
        crf: int = 23,
        preset: str = "veryfast",
        extra: dict | None = None,
        layout: Literal["export", "flat"] = "export",
    ) -> None:
        self.name = name
        self.dir = recording_dir(Path(root), name) if layout == "export" else Path(root)
        self.dir.mkdir(parents=True, exist_ok=True)
        self.demo = name.kind == "demonstration"
        self.clock_offset_s = clock_offset_s
        self._arkit_origin = arkit_clock_origin_s
        self._t_first: float | None = None
        self.main_size, self.uw_size = main_size, ultrawide_size
        self._rgb: VideoWriter | None = None
        self._uw: VideoWriter | None = None
        self._depth = None
        self._last_depth: np.ndarray | None = None
        self._crf, self._preset = crf, preset
        self.meta: dict = {
            "poseTimes": [],
            "poseTransforms": [],
            "rgbTimes": [],
            "ultrawideRGBTimes": [],
            "depthTimes": [],
            "depthFrameIsRepeat": [],
            "frameCount": 0,
            "recordingStartTime": "",
            "side": name.side,
            "type": "demonstration" if self.demo else "gripper_calibration",
            "gripperCalibrationRunName": gripper_calibration_run_name if self.demo else "",
            "sessionName": name.session,
            "gripperID": gripper_id,
            "hasRGB": self.demo,
            "hasUltrawideRGB": True,
            "hasDepth": self.demo,
            "taskStartTimestamps": [],
            "taskEndTimestamps": [],
            "taskNames": [],
            "narrationStartTimestamps": [],
            "narrationEndTimestamps": [],
            "narrationTexts": [],
            "labelType": "None",
            "hasAudio": False,
            "isVoiceHost": is_voice_host,
            "sidesPresent": list(sides_present or [name.side]),
            "formatVersion": "v1",
            "deviceName": device_name,
            "deviceIdentifier": device_identifier,
            "mainCameraIntrinsics": np.asarray(K_main, dtype=float).tolist(),
            "ultrawideCameraIntrinsics": np.asarray(K_ultrawide, dtype=float).tolist(),
            "isErrorCorrection": False,
        }
        if extra:
            self.meta.update(extra)

    def path(self, suffix: str) -> Path:
        return self.dir / f"{self.name.name}{suffix}"

    def add_frame(
        self,
        t: float,
        T_W_I: np.ndarray | None = None,
        *,
        rgb: np.ndarray | None = None,
        ultrawide: np.ndarray | None = None,
        depth: np.ndarray | None = None,
        drop_rgb: bool = False,
    ) -> None:
        """One ARFrame at true time ``t`` (s). ``depth=None`` on a demonstration repeats the last depth frame."""
        if self._t_first is None:
            self._t_first = t
            self.meta["recordingStartTime"] = format_time(t + self.clock_offset_s)
        stamp = format_time(t + self.clock_offset_s)
        t_ark = self._arkit_origin + (t - self._t_first)
        m = self.meta
        if self.demo:
            if rgb is None:
                raise ValueError("a demonstration frame needs its main RGB image")
            if self._rgb is None:
                self._rgb = VideoWriter(
                    self.path(SUFFIX_RGB), rgb.shape[1], rgb.shape[0], crf=self._crf, preset=self._preset
                )
            if not drop_rgb:
                self._rgb.write(rgb, t_ark)
            m["rgbTimes"].append(stamp)
        if ultrawide is not None:
            if self._uw is None:
                self._uw = VideoWriter(
                    self.path(SUFFIX_ULTRAWIDE),
                    ultrawide.shape[1],
                    ultrawide.shape[0],
                    fps=10.0,
                    crf=self._crf,
                    preset=self._preset,
                )
            self._uw.write(ultrawide, t_ark)
            m["ultrawideRGBTimes"].append(stamp)
        else:
            m["ultrawideRGBTimes"].append("")
        if self.demo:
            frame = depth if depth is not None else self._last_depth
            if frame is not None:
                if self._depth is None:
                    self._depth = open(self.path(SUFFIX_DEPTH), "wb")  # noqa: SIM115 (closed in close())
                self._depth.write(np.ascontiguousarray(frame, dtype="<f2").tobytes())
                m["depthTimes"].append(stamp)
                m["depthFrameIsRepeat"].append(depth is None)
                if depth is not None:
                    self._last_depth = np.asarray(depth)
            if T_W_I is None:
                raise ValueError("a demonstration frame needs its pose")
            m["poseTimes"].append(stamp)
            m["poseTransforms"].append(np.asarray(T_W_I, dtype=np.float32).astype(float).tolist())
        m["frameCount"] += 1

    def close(self) -> Path:
        for w in (self._rgb, self._uw):
            if w is not None:
                w.close()
        if self._depth is not None:
            self._depth.close()
        p = self.path(SUFFIX_JSON)
        p.write_text(json.dumps(self.meta))
        return p


__all__ = ["PTS_HZ", "RecordingWriter", "VideoWriter"]
