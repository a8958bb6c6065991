"""Camera timing: when each camera captures, when its frames are delivered, and the wire messages.

- Capture: camera ``c`` captures at the first control step at or after ``phase + n / rate``; ``capture_ns`` is
  the sim time of that step, i.e. the time the image was rendered.
- Delivery: ``capture_ns + latency + U(-jitter, +jitter)`` (seeded; never negative, never before the same
  camera's previous frame, so frames arrive in order). A frame is published at the first control step at or
  after its delivery time, and ``receive_ns`` is that step's time (what a host would stamp on arrival).
"""

from __future__ import annotations

from collections import deque
from concurrent.futures import Future
from dataclasses import dataclass, field

import numpy as np

from common.schemas import CameraFrame, Intrinsics
from services.sim.config import CameraConfig

_ENCODING = {"rgb": "rgb8", "depth": "depth32f", "pointmap": "xyz32f"}


@dataclass
class CameraImages:
    """What one camera produced at one capture (arrays are owned by this object)."""

    camera_id: str
    intrinsics: Intrinsics
    T_base_camera: np.ndarray  # (7,) OpenCV optical frame in the base frame
    rgb: np.ndarray | None = None
    depth: np.ndarray | None = None
    pointmap: np.ndarray | None = None
    render_ms: float = 0.0

    def streams(self) -> dict[str, np.ndarray]:
        out = {}
        for kind in ("rgb", "depth", "pointmap"):
            a = getattr(self, kind)
            if a is not None:
                out[kind] = a
        return out


Capture = Future[dict[str, list[CameraImages]]]  # a capture being rendered: capture camera -> its images


@dataclass
class PendingFrame:
    """One camera's images of a capture (being rendered), waiting for their delivery time."""

    deliver_ns: int
    capture_ns: int
    seq: int
    capture: Capture
    capture_camera: str  # the camera that was captured ('head' also yields 'head_right')
    camera_id: str
    kinds: tuple[str, ...]

    @property
    def images(self) -> CameraImages:
        """The rendered images (waits for the render thread if it is not done yet)."""
        for img in self.capture.result()[self.capture_camera]:
            if img.camera_id == self.camera_id:
                return img
        raise RuntimeError(f"capture of {self.capture_camera!r} has no images of {self.camera_id!r}")


def to_messages(p: PendingFrame, receive_ns: int) -> list[tuple[str, CameraFrame]]:
    """``(kind, CameraFrame)`` for every published stream of a pending frame."""
    out = []
    img = p.images
    arrays = img.streams()
    for kind in p.kinds:
        a = arrays.get(kind)
        if a is None:
            continue
        out.append(
            (
                kind,
                # built without re-validating the sim's own arrays (a full-size float min/max per frame); every
                # subscriber validates what it receives, and tests/sim/test_loop.py checks these decode
                CameraFrame.model_construct(
                    camera_id=img.camera_id,
                    seq=p.seq,
                    capture_ns=p.capture_ns,
                    receive_ns=receive_ns,
                    encoding=_ENCODING[kind],  # type: ignore[arg-type]
                    intrinsics=img.intrinsics,
                    T_base_camera=img.T_base_camera,
                    data=a,
                ),
            )
        )
    return out


@dataclass
class CameraSchedule:
    """Capture times and delivery delays of one camera."""

    camera: str
    cfg: CameraConfig
    start_ns: int
    rng: np.random.Generator
    next_capture_ns: int = 0
    captures: int = 0
    first_seq: int = 0  # seq of the first capture: a new episode's schedule continues the last one's seqs
    last_deliver_ns: int = 0
    queue: deque[PendingFrame] = field(default_factory=deque)

    def __post_init__(self) -> None:
        self.period_ns = round(1e9 / self.cfg.rate_hz)
        self.next_capture_ns = self.start_ns + round(self.cfg.phase_ms * 1e6)

    def due(self, t_ns: int) -> bool:
        """Whether the camera captures at control step ``t_ns`` (advances the schedule if so)."""
        if t_ns < self.next_capture_ns:
            return False
        self.next_capture_ns += ((t_ns - self.next_capture_ns) // self.period_ns + 1) * self.period_ns
        return True

    def delay_ns(self) -> int:
        jitter = self.rng.uniform(-1.0, 1.0) * self.cfg.jitter_ms if self.cfg.jitter_ms > 0 else 0.0
        return max(0, round((self.cfg.latency_ms + jitter) * 1e6))

    def push(self, capture_ns: int, capture: Capture, kinds: dict[str, tuple[str, ...]]) -> None:
        """Queue one capture of this camera (being rendered; all its images share ``seq`` and delivery time;
        ``kinds``: camera id -> published streams)."""
        deliver = max(capture_ns + self.delay_ns(), self.last_deliver_ns)
        self.last_deliver_ns = deliver
        for cam_id, k in kinds.items():
            self.queue.append(PendingFrame(deliver, capture_ns, self.next_seq, capture, self.camera, cam_id, k))
        self.captures += 1

    def skip(self) -> None:
        """A capture that was due but is not taken (the render thread was busy): its seq is not used, as a camera's
        frame counter runs on past a dropped frame."""
        self.captures += 1

    @property
    def next_seq(self) -> int:
        """The seq of the next capture. Seqs never go back within a run (consumers dedupe and wait by seq)."""
        return self.first_seq + self.captures

    def pop_due(self, t_ns: int) -> list[PendingFrame]:
        out = []
        while self.queue and self.queue[0].deliver_ns <= t_ns:
            out.append(self.queue.popleft())
        return out
