"""Measure a camera's latency against the robot clock with a blinking stimulus, and store it in the robot's
calibration file (``cameras.<camera>.timing``), where the driver reads it.

    python -m services.drivers.cameras.latency --config deploy/robot.yaml --camera wrist_left \\
        --stimulus led:/dev/ttyUSB0 --roi 600,300,80,80 [--toggles 40] [--write]

Procedure
1. Stop the camera driver (the tool opens the camera itself, with the driver's config and timestamp mode).
2. Put the stimulus in front of the camera: an LED on the RTS line of a USB-serial adapter (``led:/dev/ttyUSB0``;
   RTS switches within microseconds of the ioctl), or a full-screen window (``screen``; a monitor adds its own
   display latency, often 10-40 ms: measure it once with the LED beside it and pass ``--stimulus-latency-ms``).
   The lit stimulus should fill the ``--roi`` (x,y,w,h in raw image pixels); use a fixed exposure.
3. The tool toggles the stimulus ``--toggles`` times at random intervals (so each toggle falls at a random phase
   of the frame clock), stamps each toggle on the robot clock, and reads frames stamped exactly as the driver
   stamps them (device clock mapped to the robot clock, or receive time), without latency correction.
4. For each toggle it finds the first frame whose ROI brightness crossed the midpoint between the dark and the
   lit level: that frame's mid-exposure is at most one frame period T after the toggle, uniformly, so
   ``stamp - toggle = latency + U(0, T)``: the estimate is the mid-range of those delays minus T/2 (for a
   uniform spread about T/n precise, far better than a mean), after dropping delays more than 0.6 T from the
   median (late deliveries).
5. ``--write`` stores {stamp, latency_ms, spread_ms, samples, measured} in the calibration file.

Latency here is "stamp minus mid-exposure time": positive for receive stamps (exposure + readout + transfer +
driver), about -exposure/2 for device stamps that mark the start of exposure.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import json
import os
import struct
import sys
import termios
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from typing import Protocol

import numpy as np

from common.calibration import CameraTiming, load_calibration, save_calibration
from common.clock import WallClock
from common.config import load_config
from common.errors import ConfigError, HommiError
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.pipeline import default_source_factory
from services.drivers.cameras.reader import CameraReader
from services.drivers.cameras.timing import DeviceClock, FrameTimer


class Stimulus(Protocol):
    def set(self, on: bool) -> None:
        """Switch the stimulus; returns once it has switched (the caller stamps the time right after)."""

    def close(self) -> None: ...


class SerialRtsLed:
    """An LED (with resistor) between RTS and GND of a USB-serial adapter, switched by ``TIOCMBIS/TIOCMBIC``."""

    def __init__(self, port: str) -> None:
        try:
            self.fd = os.open(port, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as e:
            raise ConfigError(f"LED stimulus: cannot open serial port {port!r}: {e}") from e
        self._bits = struct.pack("I", termios.TIOCM_RTS)

    def set(self, on: bool) -> None:
        fcntl.ioctl(self.fd, termios.TIOCMBIS if on else termios.TIOCMBIC, self._bits)

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self.set(False)
            os.close(self.fd)


class ScreenStimulus:
    """A full-screen black/white window (tkinter); add the display's own latency with --stimulus-latency-ms."""

    def __init__(self) -> None:
        try:
            import tkinter
        except ImportError as e:
            raise ConfigError("screen stimulus needs tkinter (apt-get install python3-tk); or use led:PORT") from e
        self.root = tkinter.Tk()
        self.root.attributes("-fullscreen", True)
        self.root.configure(background="black")
        self.root.update()

    def set(self, on: bool) -> None:
        self.root.configure(background="white" if on else "black")
        self.root.update_idletasks()
        self.root.update()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.root.destroy()


@dataclass(frozen=True)
class LatencyEstimate:
    latency_ms: float
    spread_ms: float
    samples: int
    period_ms: float
    min_ms: float  # smallest stamp - toggle seen (a lower bound of the latency)

    def timing(self, stamp: str) -> CameraTiming:
        return CameraTiming(
            stamp=stamp,  # type: ignore[arg-type]
            latency_ms=round(self.latency_ms, 3),
            spread_ms=round(self.spread_ms, 3),
            samples=self.samples,
            measured=datetime.now(UTC).isoformat(timespec="seconds"),
        )


def estimate_latency(
    toggles: list[tuple[int, bool]],
    frames: list[tuple[int, float]],
    *,
    search_ns: tuple[int, int] = (-100_000_000, 500_000_000),
) -> LatencyEstimate:
    """``toggles``: (robot time, new state lit?); ``frames``: (stamp, ROI brightness) in stamp order.
    A toggle counts when the frame before its first new-state frame shows the old state."""
    if len(frames) < 10 or len(toggles) < 5:
        raise HommiError(f"latency: too little data ({len(frames)} frames, {len(toggles)} toggles)")
    t = np.array([f[0] for f in frames], dtype=np.int64)
    b = np.array([f[1] for f in frames], dtype=np.float64)
    lo, hi = np.percentile(b, 5), np.percentile(b, 95)
    if hi - lo < 10:
        raise HommiError(f"latency: the ROI barely changes (dark {lo:.0f}, lit {hi:.0f}); check --roi and exposure")
    lit = b > 0.5 * (lo + hi)
    period = float(np.median(np.diff(t)))
    d = []
    for s, on in toggles:
        i0 = int(np.searchsorted(t, s + search_ns[0]))
        i1 = int(np.searchsorted(t, s + search_ns[1]))
        for i in range(max(i0, 1), i1):
            if lit[i] == on and lit[i - 1] != on:
                d.append(float(t[i] - s))
                break
    if len(d) < 5:
        raise HommiError(f"latency: found only {len(d)} of {len(toggles)} toggles in the frames")
    a = np.sort(np.array(d))
    med = float(np.median(a))
    a = a[np.abs(a - med) <= 0.6 * period]  # a uniform spread over one period never reaches further: outliers
    mid = 0.5 * (a[0] + a[-1])
    return LatencyEstimate(
        latency_ms=(mid - period / 2) / 1e6,
        spread_ms=float(np.median(np.abs(a - med))) / 1e6,
        samples=len(d),
        period_ms=period / 1e6,
        min_ms=float(a.min()) / 1e6,
    )


def roi_brightness(img: np.ndarray, roi: tuple[int, int, int, int] | None) -> float:
    if roi is not None:
        x, y, w, h = roi
        img = img[y : y + h, x : x + w]
    return float(img.mean())


def measure(
    reader: CameraReader,
    stimulus: Stimulus,
    now_ns: Callable[[], int],
    *,
    toggles: int,
    rng: np.random.Generator,
    roi: tuple[int, int, int, int] | None,
    period_s: float,
    sleep: Callable[[float], None] = time.sleep,
    gap_s: tuple[float, float] = (0.35, 0.65),
    stimulus_latency_ns: int = 0,
) -> LatencyEstimate:
    """Toggle ``toggles`` times at random gaps while reading frames (one thread, blocking reads). A blocking
    read returns right after a frame arrived, so each toggle first waits a random fraction of the frame period
    ``period_s``: otherwise every toggle would sit at the same phase of the frame clock and bias the result."""
    frames: list[tuple[int, float]] = []
    marks: list[tuple[int, bool]] = []
    state = False
    stimulus.set(False)
    due = now_ns() + round(rng.uniform(*gap_s) * 1e9)
    end = None
    while end is None or now_ns() < end:
        f = reader.poll()
        if f is not None:
            frames.append((f.capture_ns, roi_brightness(f.raw.image, roi)))
        elif reader.state == "down":
            raise HommiError(f"latency: camera {reader.name} is down: {reader.last_error}")
        if end is None and now_ns() >= due:
            sleep(float(rng.uniform(0.0, period_s)))
            state = not state
            stimulus.set(state)
            marks.append((now_ns() + stimulus_latency_ns, state))
            due = now_ns() + round(rng.uniform(*gap_s) * 1e9)
            if len(marks) == toggles:
                end = now_ns() + 500_000_000
    return estimate_latency(marks, frames)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m services.drivers.cameras.latency", description=__doc__.split("\n")[0])
    p.add_argument("--config", required=True, help="the camera driver's config (deployment file)")
    p.add_argument("--camera", required=True, help="physical camera name (a key of 'sources')")
    p.add_argument("--stimulus", required=True, help="led:/dev/ttyUSBn or screen")
    p.add_argument("--roi", help="x,y,w,h of the stimulus in raw image pixels (default: whole image)")
    p.add_argument("--toggles", type=int, default=40)
    p.add_argument("--stamp", choices=["device", "receive"], help="default: the calibration file's, else receive")
    p.add_argument("--stimulus-latency-ms", type=float, default=0.0, help="the stimulus's own delay (screens)")
    p.add_argument("--write", action="store_true", help="store the result in the calibration file")
    a = p.parse_args(argv)
    try:
        cfg = load_config(CamerasConfig, "cameras", a.config)
        calib = load_calibration(cfg.calibration)
        if a.camera not in cfg.sources:
            raise ConfigError(f"unknown camera {a.camera!r}; sources: {sorted(cfg.sources)}")
        prev = calib.camera(a.camera).timing
        stamp = a.stamp or (prev.stamp if prev is not None else "receive")
        clock = WallClock()
        source = default_source_factory(cfg, clock.now_ns)(a.camera, cfg.sources[a.camera], "free_run")
        timing = CameraTiming(stamp=stamp, latency_ms=0.0)
        reader = CameraReader(
            source,
            FrameTimer(timing, DeviceClock() if stamp == "device" else None),
            now_ns=clock.now_ns,
            read_timeout_s=0.5,
            stall_s=3.0,
        )
        stim: Stimulus = ScreenStimulus() if a.stimulus == "screen" else SerialRtsLed(a.stimulus.removeprefix("led:"))
        roi = tuple(int(x) for x in a.roi.split(",")) if a.roi else None
        try:
            est = measure(
                reader,
                stim,
                clock.now_ns,
                toggles=a.toggles,
                rng=np.random.default_rng(),
                roi=roi,  # type: ignore[arg-type]
                period_s=1.0 / cfg.rate_hz,
                stimulus_latency_ns=round(a.stimulus_latency_ms * 1e6),
            )
        finally:
            stim.close()
            reader.close()
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(1)
    res = {"camera": a.camera, "stamp": stamp, **est.__dict__}
    if a.write:
        cam = calib.camera(a.camera).model_copy(update={"timing": est.timing(stamp)})
        save_calibration(calib.model_copy(update={"cameras": {**calib.cameras, a.camera: cam}}), cfg.calibration)
        res["written"] = cfg.calibration
    print(json.dumps(res))


if __name__ == "__main__":
    main()
