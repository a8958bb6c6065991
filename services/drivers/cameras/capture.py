"""Record a calibration dataset live: every camera through the driver's own sources, the joints from
``state/robot``, one shot per keypress or per interval, written in the ``calibration.dataset`` format.

    python -m services.drivers.cameras.capture --config deploy/robot.yaml --dataset calib/ds_0412 \\
        [--cameras head_left,head_right] [--every 2.0] [--count 20] [--append] [--min-corners 12]

Procedure (services/drivers/cameras/README.md, "Calibration", has the whole calibration procedure)
1. Stop the camera driver (the tool opens the cameras itself, from the driver's config: same devices, same
   trigger roles and stereo sync, same timestamps: the calibration file's ``timing`` where it has one, else the
   device clock where the source has one, without latency correction; ``--receive-stamps CAM,...`` stamps
   those on receive instead, e.g. a UVC camera whose driver gives no buffer timestamps). The robot driver (or
   the sim) must be publishing ``state/robot``.
2. A new ``--dataset`` directory gets a ``dataset.yaml`` for the configured cameras (GenICam -> pinhole, UVC ->
   fisheye, ``head`` stereo from head_left/head_right, static-board mounts on the camera links): edit it before
   solving if the setup differs. An existing dataset's spec is used as it is; one that already holds shots is
   refused unless ``--append`` (new shots continue the numbering; no image file is ever replaced).
3. Move the robot (or the board) to a pose, let it settle, press Enter (``q`` + Enter or end of input quits),
   or let ``--every S`` take one every S seconds until ``--count N`` shots are written. A live line on a
   terminal shows the ChArUco corners each camera sees and how long the robot has been still.
4. A shot is written only if all of these hold, else it is refused with every reason listed:
   - every camera delivered a frame exposed after the request (within ``frame_timeout_s``);
   - the frames are time-aligned: capture times within ``max_skew_ms`` of each other, a stereo pair's
     within the driver's ``stereo.pair_tolerance_ms``;
   - the robot stood still from ``still_s`` before the first exposure to the last one: robot states cover
     that window without gaps over ``max_state_gap_ms``, every joint slower than ``max_joint_speed`` and
     moving less than ``max_joint_travel``, the base slower than ``max_base_speed``;
   - every camera sees at least ``min_corners`` ChArUco corners.
   The shot stores the images, the joints of the robot state nearest the exposures, and both capture times.
5. ``python -m calibration solve DATASET --out calib/rby1.yaml``.

Time alignment is not what the geometry needs (board and robot are static during a shot; that is what the
still window checks, and it is far longer than any camera's latency); the skew bound catches a camera that
delivers stale frames. The last stdout line is a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import logging
import queue
import sys
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from calibration.board import BoardDetector
from calibration.dataset import Dataset, DatasetSpec, MountSpec, next_index, write_shot
from common.calibration import CameraTiming, load_calibration
from common.clock import WallClock
from common.config import load_config
from common.errors import ConfigError, HommiError, options
from common.robot_model import SDK_NAMES
from common.schemas import RobotState
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.frames import TimedFrame
from services.drivers.cameras.pipeline import (
    SoftwareTrigger,
    SourceFactory,
    default_source_factory,
    make_reader,
    pair_roles,
)
from services.drivers.cameras.reader import CameraReader, ReaderThread
from services.drivers.cameras.source import GenICamSource, Role

log = logging.getLogger("hommi.cameras.capture")
MS = 1_000_000


class CaptureLimits(BaseModel):
    """When a shot is good enough to keep (every violated limit is a stated reason for refusing it)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    min_corners: int = Field(default=12, ge=4, description="ChArUco corners every camera must see")
    max_skew_ms: float = Field(default=30.0, gt=0, le=1000, description="max spread of a shot's capture times (ms)")
    pair_tolerance_ms: float = Field(default=2.0, gt=0, le=50, description="max capture-time difference of a pair")
    still_s: float = Field(default=0.5, gt=0, le=10, description="the robot is still this long before the shot (s)")
    max_joint_speed: float = Field(default=0.01, gt=0, description="max |dq| of any joint while still (rad/s)")
    max_joint_travel: float = Field(default=0.002, gt=0, description="max motion of any joint while still (rad)")
    max_base_speed: float = Field(default=0.005, gt=0, description="max base |vx|, |vy| (m/s) and |wz| (rad/s)")
    max_state_gap_ms: float = Field(default=50.0, gt=0, description="max gap between robot states (ms)")
    frame_timeout_s: float = Field(default=2.0, gt=0, le=60, description="wait this long for fresh frames (s)")
    state_wait_s: float = Field(default=0.5, ge=0, le=10, description="wait this long for a state after the frames")


# ---------------------------------------------------------------------------------------------- robot state
class StateHistory:
    """The last seconds of ``RobotState`` (thread-safe: zenoh's callback thread adds, the tool reads)."""

    def __init__(self, keep_s: float = 10.0) -> None:
        self.keep_ns = round(keep_s * 1e9)
        self._states: deque[RobotState] = deque()
        self._lock = threading.Lock()
        self.received = 0
        self.rejected = 0

    def add(self, st: RobotState) -> None:
        with self._lock:
            if self._states and st.capture_ns <= self._states[-1].capture_ns:
                self.rejected += 1  # out of order or repeated
                return
            self._states.append(st)
            self.received += 1
            while self._states and self._states[0].capture_ns < st.capture_ns - self.keep_ns:
                self._states.popleft()

    def snapshot(self) -> list[RobotState]:
        with self._lock:
            return list(self._states)

    @property
    def newest(self) -> RobotState | None:
        with self._lock:
            return self._states[-1] if self._states else None


def _motion(st: RobotState, lim: CaptureLimits) -> str | None:
    """Why ``st`` is not a standing-still state, or None."""
    if st.dq.size:
        i = int(np.argmax(np.abs(st.dq)))
        if abs(st.dq[i]) > lim.max_joint_speed:
            return f"joint {st.joint_names[i]} at {st.dq[i]:+.4f} rad/s (max {lim.max_joint_speed})"
    b = np.abs(st.base_velocity)
    if b.max() > lim.max_base_speed:
        return f"base moving (vx, vy, wz) = {np.round(st.base_velocity, 4).tolist()} (max {lim.max_base_speed})"
    return None


def still_for_s(states: list[RobotState], lim: CaptureLimits) -> float:
    """How long the robot has been standing still up to the newest state (s)."""
    if not states or _motion(states[-1], lim) is not None:
        return 0.0
    first = states[-1]
    for st in reversed(states):
        if _motion(st, lim) is not None:
            break
        first = st
    return (states[-1].capture_ns - first.capture_ns) / 1e9


def check_still(states: list[RobotState], t0: int, t1: int, lim: CaptureLimits) -> tuple[RobotState | None, list[str]]:
    """Was the robot still from ``t0 - still_s`` to ``t1`` (robot clock)? Returns the state nearest the middle
    of ``[t0, t1]`` and the reasons it was not (empty = still)."""
    if not states:
        return None, ["no robot state received (is the robot driver or the sim publishing state/robot?)"]
    start = t0 - round(lim.still_s * 1e9)
    if states[-1].capture_ns < t1:
        lag = (t1 - states[-1].capture_ns) / 1e6
        return None, [f"no robot state after the last frame (newest state {lag:.0f} ms older)"]
    if states[0].capture_ns > start:
        have = (t1 - states[0].capture_ns) / 1e9
        return None, [f"robot states cover only {have:.2f} s before the shot; need {lim.still_s} s still"]
    i0 = max(0, int(np.searchsorted([s.capture_ns for s in states], start, side="right")) - 1)
    win = [s for s in states[i0:] if s.capture_ns <= t1] + [s for s in states[i0:] if s.capture_ns > t1][:1]
    why: list[str] = []
    gaps = np.diff([s.capture_ns for s in win]) / 1e6
    if gaps.size and gaps.max() > lim.max_state_gap_ms:
        why.append(f"robot states {gaps.max():.0f} ms apart (max {lim.max_state_gap_ms} ms)")
    moving = [m for m in (_motion(s, lim) for s in win) if m is not None]
    if moving:
        why.append(f"robot moving: {moving[0]}")
    names = win[0].joint_names
    if any(s.joint_names != names for s in win):
        why.append("robot state joint names changed during the shot")
    else:
        q = np.stack([s.q for s in win]) if names else np.zeros((len(win), 0))
        if q.size:
            travel = q.max(axis=0) - q.min(axis=0)
            j = int(np.argmax(travel))
            if travel[j] > lim.max_joint_travel:
                why.append(f"robot moving: joint {names[j]} moved {travel[j]:.4f} rad (max {lim.max_joint_travel})")
    mid = (t0 + t1) // 2
    nearest = min(win, key=lambda s: abs(s.capture_ns - mid))
    return nearest, why


# ---------------------------------------------------------------------------------------------- frames
class FrameBuffer:
    """The last few timed frames of every camera (reader threads add, the tool picks)."""

    def __init__(self, cameras: Iterable[str], depth: int = 8) -> None:
        self._frames: dict[str, deque[TimedFrame]] = {c: deque(maxlen=depth) for c in cameras}
        self._cond = threading.Condition()

    def add(self, f: TimedFrame) -> None:
        with self._cond:
            self._frames[f.camera].append(f)
            self._cond.notify_all()

    def newest(self) -> dict[str, TimedFrame]:
        with self._cond:
            return {c: q[-1] for c, q in self._frames.items() if q}

    def after(self, t_ns: int, timeout_s: float) -> tuple[dict[str, list[TimedFrame]], list[str]]:
        """Every camera's frames captured at or after ``t_ns``, waiting up to ``timeout_s`` for each to have one;
        the cameras that had none."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                got = {c: [f for f in q if f.capture_ns >= t_ns] for c, q in self._frames.items()}
                late = [c for c, fs in got.items() if not fs]
                left = deadline - time.monotonic()
                if not late or left <= 0:
                    return got, late
                self._cond.wait(min(left, 0.05))


def pick_aligned(frames: dict[str, list[TimedFrame]]) -> dict[str, TimedFrame]:
    """One frame per camera, as close in time as possible: the newest frame of the camera that is furthest
    behind, and for every other camera its frame nearest to that one."""
    ref = min((fs[-1] for fs in frames.values()), key=lambda f: f.capture_ns)
    return {c: min(fs, key=lambda f: abs(f.capture_ns - ref.capture_ns)) for c, fs in frames.items()}


def alignment_problems(shot: dict[str, TimedFrame], pairs: Iterable[tuple[str, str]], lim: CaptureLimits) -> list[str]:
    why = []
    t = {c: f.capture_ns for c, f in shot.items()}
    skew = (max(t.values()) - min(t.values())) / 1e6
    if skew > lim.max_skew_ms:
        first, last = min(t, key=t.__getitem__), max(t, key=t.__getitem__)
        why.append(f"frames not time-aligned: {last} captured {skew:.1f} ms after {first} (max {lim.max_skew_ms} ms)")
    for a, b in pairs:
        if a in t and b in t and abs(t[a] - t[b]) > lim.pair_tolerance_ms * MS:
            why.append(
                f"stereo pair {a}/{b} not time-aligned: {abs(t[a] - t[b]) / 1e6:.1f} ms apart "
                f"(max {lim.pair_tolerance_ms} ms)"
            )
    return why


# ---------------------------------------------------------------------------------------------- shots
@dataclass
class ShotResult:
    """An attempt: written (``index`` set) or refused (``reasons``), with the corners each camera saw."""

    corners: dict[str, int] = field(default_factory=dict)
    reasons: list[str] = field(default_factory=list)
    index: int | None = None
    skew_ms: float | None = None

    @property
    def ok(self) -> bool:
        return self.index is not None


def corner_counts(detector: BoardDetector, frames: dict[str, TimedFrame]) -> dict[str, int]:
    out = {}
    for cam, f in frames.items():
        d = detector.detect(f.raw.image)
        out[cam] = 0 if d is None else len(d)
    return out


def evaluate(
    frames: dict[str, TimedFrame],
    states: list[RobotState],
    detector: BoardDetector,
    pairs: Iterable[tuple[str, str]],
    lim: CaptureLimits,
) -> tuple[ShotResult, RobotState | None]:
    """Every check of a shot on frames already picked (``pick_aligned``); the reasons it fails, if any."""
    res = ShotResult()
    t = [f.capture_ns for f in frames.values()]
    res.skew_ms = (max(t) - min(t)) / 1e6
    res.reasons += alignment_problems(frames, pairs, lim)
    state, why = check_still(states, min(t), max(t), lim)
    res.reasons += why
    res.corners = corner_counts(detector, frames)
    few = {c: n for c, n in res.corners.items() if n < lim.min_corners}
    if few:
        seen = ", ".join(f"{c} {n}" for c, n in few.items())
        res.reasons.append(f"too few ChArUco corners: {seen} (need {lim.min_corners} in every camera)")
    return res, state


class ShotWriter:
    """A dataset directory opened for capture: the spec (written if new), refusal to touch existing shots
    unless appending, the next shot index."""

    def __init__(self, root: Path, spec: DatasetSpec | None, *, append: bool) -> None:
        self.root = root
        if not (root / "dataset.yaml").is_file():
            if root.exists() and any(root.iterdir()):
                raise ConfigError(f"{str(root)!r} is not empty and has no dataset.yaml: not a dataset; use a new one")
            if spec is None:
                raise ConfigError(f"{str(root)!r} has no dataset.yaml and no spec to write")
            root.mkdir(parents=True, exist_ok=True)
            (root / "dataset.yaml").write_text(yaml.safe_dump(spec.model_dump(mode="json"), sort_keys=False))
            self.created = True
        else:
            self.created = False
        if not (root / "shots.jsonl").exists():
            (root / "shots.jsonl").touch()
        ds = Dataset(root)
        self.spec = ds.spec
        self.existing = len(ds.shots)
        if ds.shots and not append:
            raise ConfigError(
                f"dataset {str(root)!r} already holds {len(ds.shots)} shots: pass --append to add to them, "
                "or choose a new directory (nothing was changed)"
            )
        self.index = next_index(ds.shots)

    def write(self, frames: dict[str, TimedFrame], state: RobotState) -> int:
        i = self.index
        write_shot(
            self.root,
            i,
            {c: f.raw.image for c, f in frames.items()},
            {n: float(q) for n, q in zip(state.joint_names, state.q, strict=True)},
            capture_ns={c: f.capture_ns for c, f in frames.items()},
            state_ns=state.capture_ns,
        )
        self.index += 1
        return i


def default_spec(cfg: CamerasConfig) -> DatasetSpec:
    """A dataset spec for the configured cameras (GenICam -> pinhole, UVC -> fisheye; head stereo; the camera
    links' static-board mounts)."""
    cams = {c: ("pinhole" if isinstance(s, GenICamSource) else "fisheye") for c, s in cfg.sources.items()}
    stereo = {"head": ("head_left", "head_right")} if {"head_left", "head_right"} <= set(cams) else {}
    links = {"head_left": SDK_NAMES.head_body, "wrist_left": SDK_NAMES.left_ee_body}
    links["wrist_right"] = SDK_NAMES.right_ee_body
    mounts = {c: MountSpec(link=links[c]) for c in cams if c in links}
    return DatasetSpec.model_validate({"robot_id": cfg.robot_id, "cameras": cams, "stereo": stereo, "mounts": mounts})


# ---------------------------------------------------------------------------------------------- the session
class CaptureSession:
    """The cameras' reader threads feeding a ``FrameBuffer``, the robot states, and shot attempts."""

    def __init__(
        self,
        cfg: CamerasConfig,
        writer: ShotWriter,
        cameras: list[str],
        states: StateHistory,
        *,
        limits: CaptureLimits,
        now_ns: Callable[[], int],
        source_factory: SourceFactory | None = None,
        receive_stamps: Iterable[str] = (),
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        spec = writer.spec
        unknown = [c for c in cameras if c not in spec.cameras]
        if unknown:
            raise ConfigError(f"--cameras {unknown}: not in the dataset's cameras {options(spec.cameras)}")
        missing = [c for c in cameras if c not in cfg.sources]
        if missing:
            raise ConfigError(f"cameras {missing} have no entry in the config's 'sources' ({options(cfg.sources)})")
        forced = set(receive_stamps)
        if forced - set(cameras):
            raise ConfigError(f"--receive-stamps {sorted(forced - set(cameras))}: not captured ({cameras})")
        self.cfg, self.writer, self.cameras, self.states, self.limits = cfg, writer, cameras, states, limits
        self.now_ns = now_ns
        self.pairs = [(a, b) for a, b in spec.stereo.values() if a in cameras and b in cameras]
        self.detector = BoardDetector(spec.board, min_corners=1)
        self.frames = FrameBuffer(cameras)
        self.on_error = on_error or (lambda text: print(f"camera error: {text}", file=sys.stderr))
        roles: dict[str, Role] = dict.fromkeys(cameras, "free_run")
        for a, b in self.pairs:
            roles[a], roles[b] = pair_roles(cfg.stereo.sync)
        calib = load_calibration(cfg.calibration) if Path(cfg.calibration).is_file() else None
        factory = source_factory or default_source_factory(cfg, now_ns)
        self.readers: dict[str, CameraReader] = {}
        self.notes: list[str] = []
        for cam in cameras:
            source = factory(cam, cfg.sources[cam], roles[cam])
            measured = calib.cameras[cam].timing if calib is not None and cam in calib.cameras else None
            if cam in forced:
                timing = CameraTiming(stamp="receive", latency_ms=measured.latency_ms if measured else 0.0)
                if measured is None or measured.stamp != "receive":
                    self.notes.append(f"{cam}: receive stamps without a latency measurement for them (not corrected)")
            elif measured is not None:
                timing = measured
            else:
                timing = CameraTiming(stamp="device" if source.has_device_clock else "receive", latency_ms=0.0)
                self.notes.append(f"{cam}: no latency measurement: {timing.stamp} stamps, not corrected")
            self.readers[cam] = make_reader(cfg, source, timing, now_ns=now_ns, on_error=self.on_error)
        self._threads = [ReaderThread(r, self.frames.add) for r in self.readers.values()]
        soft = [self.readers[c] for c in cameras if roles[c] == "software"]
        self._trigger = SoftwareTrigger(soft, cfg.rate_hz) if soft else None
        self.written = 0
        self.refused = 0

    def start(self) -> None:
        for t in self._threads:
            t.start()
        if self._trigger is not None:
            self._trigger.start()

    def stop(self) -> None:
        if self._trigger is not None:
            self._trigger.stop()
        for t in self._threads:
            t.stop()

    def attempt(self) -> ShotResult:
        """Take one shot now: fresh frames of every camera, all checks, write it or say why not."""
        lim = self.limits
        t_req = self.now_ns()
        got, late = self.frames.after(t_req, lim.frame_timeout_s)
        if late:
            res = ShotResult()
            for c in late:
                r = self.readers[c]
                how = f"{r.state}" + (f": {r.last_error}" if r.last_error else "")
                res.reasons.append(
                    f"camera {c} delivered no frame within {lim.frame_timeout_s} s (reader {how}; "
                    f"untimed frames {r.counts['untimed']})"
                )
            self.refused += 1
            return res
        frames = pick_aligned(got)
        wait_until = time.monotonic() + lim.state_wait_s
        t_last = max(f.capture_ns for f in frames.values())
        while time.monotonic() < wait_until:
            st = self.states.newest
            if st is not None and st.capture_ns >= t_last:
                break
            time.sleep(0.01)
        res, state = evaluate(frames, self.states.snapshot(), self.detector, self.pairs, lim)
        if res.reasons or state is None:
            self.refused += 1
            return res
        res.index = self.writer.write(frames, state)
        self.written += 1
        return res

    def status(self) -> str:
        """The live line: corners per camera in the newest frames, how long the robot has been still."""
        newest = self.frames.newest()
        counts = corner_counts(self.detector, newest)
        cams = " ".join(
            f"{c} {counts[c]}" + ("" if counts[c] >= self.limits.min_corners else "!") if c in counts else f"{c} -"
            for c in self.cameras
        )
        still = still_for_s(self.states.snapshot(), self.limits)
        return f"shots {self.written} | corners {cams} | robot still {still:.1f} s"


def describe(res: ShotResult) -> str:
    corners = ", ".join(f"{c} {n}" for c, n in res.corners.items())
    if res.ok:
        return f"shot {res.index} written (corners: {corners}; skew {res.skew_ms:.1f} ms)"
    return "shot refused: " + "; ".join(res.reasons)


def run_capture(
    session: CaptureSession,
    *,
    every_s: float | None,
    count: int | None,
    keys: Iterable[str] | None,
    out: IO[str] = sys.stderr,
    live: bool = False,
    status_s: float = 0.5,
) -> None:
    """Take shots on every line of ``keys`` (Enter; 'q' or end of input quits) or every ``every_s`` seconds,
    until ``count`` shots are written."""
    if (every_s is None) == (keys is None):
        raise ConfigError("take shots either per keypress or --every S, not both or neither")
    presses: queue.Queue[str | None] = queue.Queue()
    if keys is not None:

        def read_keys() -> None:
            for line in keys:
                presses.put(line.strip())
            presses.put(None)

        threading.Thread(target=read_keys, name="capture-keys", daemon=True).start()
        print("press Enter for a shot, q + Enter to quit", file=out, flush=True)
    next_shot = time.monotonic() + (every_s or 0.0)
    next_status = 0.0
    while count is None or session.written < count:
        now = time.monotonic()
        if live and now >= next_status:
            print("\r" + session.status() + " " * 4, end="", file=out, flush=True)
            next_status = now + status_s
        if every_s is not None:
            if now < next_shot:
                time.sleep(min(0.05, next_shot - now))
                continue
            next_shot = now + every_s
        else:
            try:
                key = presses.get(timeout=0.05)
            except queue.Empty:
                continue
            if key is None or key.lower() == "q":
                break
        res = session.attempt()
        total = "" if count is None else f"/{count}"
        print(("\n" if live else "") + f"[{session.written}{total}] " + describe(res), file=out, flush=True)


def _list(v: str | None) -> list[str]:
    return [x.strip() for x in v.split(",") if x.strip()] if v else []


def main(argv: list[str] | None = None, *, source_factory: SourceFactory | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m services.drivers.cameras.capture", description=__doc__.split("\n")[0])
    p.add_argument("--config", required=True, help="the camera driver's config (deployment file)")
    p.add_argument("--dataset", required=True, help="dataset directory (created with a dataset.yaml if new)")
    p.add_argument("--cameras", help="physical cameras to capture, comma-separated (default: the dataset's)")
    p.add_argument("--every", type=float, help="take a shot every S seconds instead of per keypress")
    p.add_argument("--count", type=int, help="stop after N written shots")
    p.add_argument("--append", action="store_true", help="add shots to a dataset that has some")
    p.add_argument("--receive-stamps", help="cameras stamped on receive (no usable device timestamps)")
    p.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE", help="capture limits, e.g. min_corners=20"
    )
    p.add_argument("--no-live", action="store_true", help="no live corner-count line")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(levelname)s %(name)s %(message)s")
    try:
        if a.every is not None and a.every <= 0:
            raise ConfigError(f"--every must be > 0 s, got {a.every}")
        if a.count is not None and a.count <= 0:
            raise ConfigError(f"--count must be > 0, got {a.count}")
        cfg = load_config(CamerasConfig, "cameras", a.config)
        sets = {}
        for item in a.set:
            k, _, v = item.partition("=")
            sets[k] = yaml.safe_load(v)
        try:
            limits = CaptureLimits.model_validate({"pair_tolerance_ms": cfg.stereo.pair_tolerance_ms, **sets})
        except ValidationError as e:
            raise ConfigError(f"--set {a.set}: {e}") from e
        writer = ShotWriter(Path(a.dataset), default_spec(cfg), append=a.append)
        if writer.spec.robot_id != cfg.robot_id:
            raise ConfigError(f"dataset is for robot {writer.spec.robot_id!r}, the config for {cfg.robot_id!r}")
        if writer.created:
            print(f"wrote {Path(a.dataset) / 'dataset.yaml'} (edit it before solving if the setup differs)")
        cameras = _list(a.cameras) or list(writer.spec.cameras)
        stats = capture_live(
            cfg,
            writer,
            cameras,
            limits,
            source_factory=source_factory,
            receive_stamps=_list(a.receive_stamps),
            every_s=a.every,
            count=a.count,
            keys=None if a.every is not None else sys.stdin,
            live=not a.no_live and sys.stderr.isatty(),
        )
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    print(json.dumps({"dataset": a.dataset, **stats}))


def capture_live(
    cfg: CamerasConfig,
    writer: ShotWriter,
    cameras: list[str],
    limits: CaptureLimits,
    *,
    source_factory: SourceFactory | None = None,
    receive_stamps: Iterable[str] = (),
    every_s: float | None = None,
    count: int | None = None,
    keys: Iterable[str] | None = None,
    live: bool = False,
    out: IO[str] = sys.stderr,
) -> dict[str, Any]:
    """Open a zenoh session for ``state/robot``, the cameras, and take shots (``run_capture``)."""
    import zenoh

    from common import codec
    from common.keys import Keys
    from common.service import zenoh_config

    states = StateHistory()
    session = CaptureSession(
        cfg,
        writer,
        cameras,
        states,
        limits=limits,
        now_ns=WallClock().now_ns,
        source_factory=source_factory,
        receive_stamps=receive_stamps,
    )
    for n in session.notes:
        print(f"note: {n}", file=out)
    bad: list[str] = []

    def on_state(sample: zenoh.Sample) -> None:
        try:
            states.add(codec.decode(sample.payload.to_bytes(), RobotState))
        except Exception as e:  # a bad payload is reported once and counted, never taken as a state
            states.rejected += 1
            if not bad:
                bad.append(str(e))
                print(f"error: undecodable state/robot message: {e}", file=out)

    z = zenoh.open(zenoh_config(cfg.zenoh))
    sub = z.declare_subscriber(Keys(cfg.robot_id).robot_state, on_state)
    session.start()
    try:
        run_capture(session, every_s=every_s, count=count, keys=keys, out=out, live=live)
    except KeyboardInterrupt:
        print("\ninterrupted", file=out)
    finally:
        session.stop()
        sub.undeclare()
        z.close()
    return {
        "written": session.written,
        "refused": session.refused,
        "shots": writer.existing + session.written,
        "states_received": states.received,
        "states_rejected": states.rejected,
    }


if __name__ == "__main__":
    main()
