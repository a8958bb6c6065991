"""The live calibration capture tool (``services.drivers.cameras.capture``).

Unit checks on synthetic frames and states: a still robot with aligned frames and a visible board makes a
shot; a moving robot (joint speed, joint travel, base speed, state gaps, states that do not cover the still
window), misaligned frames (shot skew, stereo pair), too few ChArUco corners are each refused with the reason;
an existing dataset is never overwritten.

End to end (integration): the hardware-triggered head pair through FakeHarvester, fed with rendered ChArUco
boards of known geometry, ``state/robot`` published over an in-process zenoh router, shots per keypress ->
``python -m calibration solve`` recovers both cameras' intrinsics within the calibration tests' tolerances
(focal lengths 0.5 %, principal point 2 px) and the pair's extrinsics within 0.15 deg and 1 mm (the
calibration tests' 0.05 deg is for a pair fitted with the true intrinsics; here they are fitted from the same
~20 shots, and the pair fit keeps them fixed: a principal point 0.5 px off alone turns the pair by 0.08 deg
at f = 360 px); a moving robot is refused there too.
"""

from __future__ import annotations

import json
import queue
import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from calibration.board import BoardDetector, board_image
from calibration.dataset import Dataset, write_shot
from common.calibration import BoardSpec
from common.errors import ConfigError
from common.schemas import RobotState
from services.drivers.cameras.capture import (
    CaptureLimits,
    ShotWriter,
    StateHistory,
    check_still,
    default_spec,
    evaluate,
    pick_aligned,
    still_for_s,
)
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.frames import RawFrame, TimedFrame

MS = 1_000_000
SPEC = BoardSpec()
LIM = CaptureLimits()
T0 = 10_000 * MS
IDENT = np.array([0.0, 0, 0, 1, 0, 0, 0])


def board_frame() -> np.ndarray:
    """A frontal board (all 40 inner corners) on a grey 320x240 RGB image."""
    img = np.full((240, 320), 110, np.uint8)
    b = board_image(SPEC, 700.0, margin_px=8)
    y, x = (240 - b.shape[0]) // 2, (320 - b.shape[1]) // 2
    img[y : y + b.shape[0], x : x + b.shape[1]] = b
    return np.repeat(img[..., None], 3, axis=-1)


BOARD = board_frame()
BLANK = np.full((240, 320, 3), 110, np.uint8)


def frame(cam: str, t_ns: int, img: np.ndarray = BOARD, seq: int = 0) -> TimedFrame:
    return TimedFrame(cam, seq, t_ns, RawFrame(img, t_ns + 10 * MS))


def state(t_ns: int, q: tuple[float, float] = (0.1, -0.2), dq: tuple[float, float] = (0.0, 0.0), seq: int = 0,
          base: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> RobotState:  # fmt: skip
    return RobotState(
        seq=seq,
        capture_ns=t_ns,
        joint_names=("torso_0", "head_1"),
        q=np.array(q),
        dq=np.array(dq),
        base_pose=IDENT,
        base_velocity=np.array(base),
        ee_left=IDENT,
        ee_right=IDENT,
        head_pose=IDENT,
        gripper_widths=np.zeros(2),
    )


def still_states(t_from: int, t_to: int, period_ms: float = 10.0, **kw: object) -> list[RobotState]:
    ts = np.arange(t_from, t_to, round(period_ms * MS))
    return [state(int(t), seq=i, **kw) for i, t in enumerate(ts)]  # type: ignore[arg-type]


DET = BoardDetector(SPEC, min_corners=1)
PAIRS = [("head_left", "head_right")]


def test_still_robot_aligned_frames_and_a_visible_board_make_a_shot() -> None:
    frames = {"head_left": frame("head_left", T0), "head_right": frame("head_right", T0 + MS)}
    states = still_states(T0 - 2000 * MS, T0 + 100 * MS)
    res, st = evaluate(frames, states, DET, PAIRS, LIM)
    assert res.reasons == [] and res.corners == {"head_left": 40, "head_right": 40}
    assert st is not None and abs(st.capture_ns - T0) <= 5 * MS  # the state nearest the exposures
    assert still_for_s(states, LIM) == pytest.approx(2.09, abs=0.01)


@pytest.mark.parametrize(
    ("states", "reason"),
    [
        (still_states(T0 - 2000 * MS, T0 + 100 * MS, dq=(0.0, 0.05)), r"robot moving: joint head_1 at \+0.0500 rad/s"),
        (
            [
                state(int(t), q=(0.1, -0.2 + 1e-3 * k))
                for k, t in enumerate(range(T0 - 900 * MS, T0 + 50 * MS, 10 * MS))
            ],
            r"robot moving: joint head_1 moved 0.0\d+ rad \(max 0.002\)",
        ),
        (still_states(T0 - 2000 * MS, T0 + 100 * MS, base=(0.02, 0, 0)), "base moving"),
        (still_states(T0 - 2000 * MS, T0 + 100 * MS, period_ms=80), "robot states 80 ms apart"),
        (still_states(T0 - 200 * MS, T0 + 100 * MS), r"robot states cover only 0.\d+ s before the shot; need 0.5 s"),
        (still_states(T0 - 2000 * MS, T0 - 30 * MS), "no robot state after the last frame"),
        ([], "no robot state received"),
    ],
    ids=["joint_speed", "joint_travel", "base_speed", "state_gaps", "short_history", "stale_state", "no_state"],
)
def test_a_moving_robot_is_refused(states: list[RobotState], reason: str) -> None:
    frames = {"head_left": frame("head_left", T0), "head_right": frame("head_right", T0)}
    res, _ = evaluate(frames, states, DET, PAIRS, LIM)
    assert any(re.search(reason, r) for r in res.reasons), res.reasons


def test_motion_before_the_still_window_does_not_count() -> None:
    """The robot moved until 0.6 s before the exposure, then stood still: the 0.5 s window is still."""
    moving = still_states(T0 - 2000 * MS, T0 - 600 * MS, dq=(0.3, 0.0))
    still = still_states(T0 - 600 * MS, T0 + 100 * MS)
    _, why = check_still(moving + still, T0, T0, LIM)
    assert why == []
    _, why = check_still(moving + still, T0, T0, LIM.model_copy(update={"still_s": 0.7}))
    assert why and "torso_0 at +0.3000" in why[0]


def test_misaligned_frames_are_refused() -> None:
    states = still_states(T0 - 2000 * MS, T0 + 200 * MS)
    frames = {
        "head_left": frame("head_left", T0),
        "head_right": frame("head_right", T0 + 3 * MS),
        "wrist_left": frame("wrist_left", T0 + 45 * MS),
    }
    res, _ = evaluate(frames, states, DET, PAIRS, LIM)
    assert res.reasons == [
        "frames not time-aligned: wrist_left captured 45.0 ms after head_left (max 30.0 ms)",
        "stereo pair head_left/head_right not time-aligned: 3.0 ms apart (max 2.0 ms)",
    ]


def test_pick_aligned_takes_the_nearest_frames() -> None:
    """Unsynchronised 20 Hz cameras: the newest frame of the one furthest behind and the others' nearest."""
    a = [frame("a", T0 + k * 50 * MS, seq=k) for k in range(4)]
    b = [frame("b", T0 + 20 * MS + k * 50 * MS, seq=k) for k in range(3)]
    got = pick_aligned({"a": a, "b": b})
    assert got["b"].seq == 2 and got["a"].seq == 2  # b's newest at 120 ms; a's nearest at 100 ms


def test_too_few_corners_are_refused() -> None:
    states = still_states(T0 - 2000 * MS, T0 + 100 * MS)
    half = BOARD.copy()
    half[:, 130:] = 110  # most of the board hidden
    frames = {"head_left": frame("head_left", T0), "wrist_left": frame("wrist_left", T0, BLANK)}
    res, _ = evaluate(frames, states, DET, [], LIM)
    assert res.reasons == ["too few ChArUco corners: wrist_left 0 (need 12 in every camera)"]
    res, _ = evaluate({"head_left": frame("head_left", T0, half)}, states, DET, [], LIM)
    assert len(res.reasons) == 1 and 0 < res.corners["head_left"] < 12


def _cfg(**kw: object) -> CamerasConfig:
    return CamerasConfig(
        calibration="none.yaml",
        sources={
            "head_left": {"kind": "genicam", "serial": "L"},
            "head_right": {"kind": "genicam", "serial": "R"},
            "wrist_left": {"kind": "uvc", "device": "/dev/fake0"},
        },
        **kw,  # type: ignore[arg-type]
    )


def test_a_new_dataset_gets_a_spec_and_an_existing_one_is_never_overwritten(tmp_path: Path) -> None:
    spec = default_spec(_cfg())
    assert spec.cameras == {"head_left": "pinhole", "head_right": "pinhole", "wrist_left": "fisheye"}
    assert spec.stereo == {"head": ("head_left", "head_right")}
    assert spec.mounts["head_left"].link == "link_head_2" and spec.mounts["wrist_left"].link == "link_left_arm_6"
    root = tmp_path / "ds"
    w = ShotWriter(root, spec, append=False)
    assert w.created and w.index == 0 and Dataset(root).spec == spec
    img = {"head_left": BOARD}
    write_shot(root, 0, img, {"torso_0": 0.1})
    write_shot(root, 1, img, {"torso_0": 0.2})
    before = {p: p.read_bytes() for p in root.rglob("*") if p.is_file()}
    with pytest.raises(ConfigError, match="already holds 2 shots: pass --append"):
        ShotWriter(root, spec, append=False)
    with pytest.raises(ConfigError, match=r"shot 1 would overwrite \['head_left/0001.png'\]; nothing written"):
        write_shot(root, 1, {"head_left": BLANK}, {})
    assert {p: p.read_bytes() for p in root.rglob("*") if p.is_file()} == before
    w = ShotWriter(root, None, append=True)  # appending continues after the highest index
    assert not w.created and w.index == 2 and w.existing == 2
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("x")
    with pytest.raises(ConfigError, match=r"not empty and has no dataset\.yaml"):
        ShotWriter(junk, spec, append=False)


def test_state_history_keeps_order_and_age() -> None:
    h = StateHistory(keep_s=1.0)
    for s in still_states(T0, T0 + 3000 * MS):
        h.add(s)
    h.add(state(T0))  # older than the newest: out of order
    snap = h.snapshot()
    assert h.rejected == 1 and snap[-1].capture_ns - snap[0].capture_ns <= 1000 * MS


# ------------------------------------------------------------------------------------------------ end to end
class _Keys:
    """stdin for the tool: lines put by the test."""

    def __init__(self) -> None:
        self.q: queue.Queue[str | None] = queue.Queue()

    def __iter__(self):  # type: ignore[no-untyped-def]
        while (line := self.q.get()) is not None:
            yield line + "\n"


class _Out:
    def __init__(self) -> None:
        self.lines: list[str] = []
        self._lock = threading.Lock()

    def write(self, s: str) -> int:
        with self._lock:
            self.lines += [x for x in s.splitlines() if x.strip()]
        return len(s)

    def flush(self) -> None:
        pass

    def shots(self) -> list[str]:
        with self._lock:
            return [x for x in self.lines if "] shot " in x]


@pytest.mark.integration  # renders 24 stereo views, ~10 s of real-time capture, a solve
def test_capture_then_solve_recovers_the_head_pair(port: int, tmp_path: Path) -> None:
    import zenoh

    from calibration.__main__ import main as calibration_cli
    from calibration.synthetic import SyntheticCamera, board_plane, board_views
    from calibration.synthetic_rig import T_left_right, head_camera
    from common import codec
    from common.calibration import load_calibration
    from common.geometry import T_inv, pose7_to_T, rotation_angle
    from common.keys import Keys
    from common.service import zenoh_config
    from services.drivers.cameras.capture import capture_live
    from services.drivers.cameras.genicam import GenICamCamera
    from tests.drivers.cameras.fakes import FakeGenICamDevice, FakeHarvester, WallFakeClock
    from tests.harness import client_config, router

    cam = head_camera(0.375)
    T_lr = T_left_right()
    plane = board_plane(SPEC, np.eye(4))
    sc = SyntheticCamera(cam, 2)
    det = BoardDetector(SPEC)
    views = []
    for T in board_views(cam, SPEC, 24, np.random.default_rng(7), distance_m=(0.35, 0.7), min_visible=0.9):
        left, right = sc.render(T_inv(T), [plane]).image, sc.render(T_inv(T_inv(T_lr) @ T), [plane]).image
        dl, dr = det.detect(left), det.detect(right)
        if dl is not None and dr is not None and min(len(dl), len(dr)) >= LIM.min_corners:
            views.append((left, right))
    assert len(views) >= 18
    clock = WallFakeClock()
    switch: list[tuple[int, int]] = [(0, 0)]  # (robot time, view shown from then on)

    def render(side: int):  # type: ignore[no-untyped-def]
        def f(t: int) -> np.ndarray:
            i = max(k for s, k in switch if s <= t)
            return views[i][side]

        return f

    left_dev = FakeGenICamDevice("L", clock, render(0), width=cam.width, height=cam.height, transfer_ns=8 * MS)
    right_dev = FakeGenICamDevice(
        "R", clock, render(1), width=cam.width, height=cam.height, transfer_ns=11 * MS, primary=left_dev
    )

    def factory(name: str, src: object, role: str) -> object:
        h = FakeHarvester([left_dev, right_dev])
        return GenICamCamera(
            name, src, producers=["/fake.cti"], role=role, rate_hz=20.0, now_ns=clock.now_ns,  # type: ignore[arg-type]
            harvester_factory=lambda: h,
        )  # fmt: skip

    cfg = CamerasConfig(
        zenoh=client_config(port),
        calibration=str(tmp_path / "no_calibration_yet.yaml"),
        sources={
            "head_left": {"kind": "genicam", "serial": "L", "pixel_format": "RGB8"},
            "head_right": {"kind": "genicam", "serial": "R", "pixel_format": "RGB8"},
        },
    )
    root = tmp_path / "ds"
    root.mkdir()
    (root / "dataset.yaml").write_text(
        json.dumps(
            {
                "robot_id": "rby1",
                "board": SPEC.model_dump(),
                "cameras": {"head_left": "pinhole", "head_right": "pinhole"},
                "stereo": {"head": ["head_left", "head_right"]},
                "outputs": {},
            }
        )
    )
    # the test's state publisher is a thread of this process: reader, detection and rendering threads hold the
    # GIL for tens of ms on 2 busy cores (66 ms gaps seen), which the robot driver's own process never shares
    lim = LIM.model_copy(update={"max_state_gap_ms": 250.0})
    q_still = (0.3, -0.1)
    motion = {"dq": (0.0, 0.0)}
    keys, out = _Keys(), _Out()
    result: dict[str, object] = {}
    with router(port):
        pub_s = zenoh.open(zenoh_config(client_config(port)))
        stop = threading.Event()

        def publish() -> None:
            pub = pub_s.declare_publisher(Keys("rby1").robot_state)
            i = 0
            while not stop.is_set():
                pub.put(codec.encode(state(clock.now_ns(), q=q_still, dq=motion["dq"], seq=i)))
                i += 1
                time.sleep(0.01)

        def capture() -> None:
            try:
                w = ShotWriter(root, None, append=False)
                result.update(capture_live(cfg, w, ["head_left", "head_right"], lim, source_factory=factory,
                                           keys=keys, out=out))  # type: ignore[arg-type]  # fmt: skip
            except Exception as e:
                result["error"] = e

        threads = [threading.Thread(target=publish, daemon=True), threading.Thread(target=capture, daemon=True)]
        for t in threads:
            t.start()
        try:
            time.sleep(1.5)  # the still window needs 0.5 s of states; the cameras open

            def press() -> str:
                n = len(out.shots())
                keys.q.put("")
                deadline = time.monotonic() + 30
                while len(out.shots()) == n and time.monotonic() < deadline and "error" not in result:
                    time.sleep(0.02)
                return out.shots()[-1] if len(out.shots()) > n else "no answer"

            for i in range(len(views)):
                switch.append((clock.now_ns(), i))
                time.sleep(0.1)
                for _ in range(5):  # a loaded machine may starve the publisher: wait past the gap, press again
                    if "written" in press():
                        break
                    time.sleep(lim.still_s + 0.1)
            motion["dq"] = (0.0, 0.2)  # the neck moves: refused
            time.sleep(0.2)
            press()
            keys.q.put("q")
            threads[1].join(30)
        finally:
            stop.set()
            keys.q.put(None)
            threads[0].join(5)
            pub_s.close()
    assert "error" not in result, result.get("error")
    shots = out.shots()
    assert "robot moving: joint head_1 at +0.2000 rad/s" in shots[-1], shots[-1]
    written = [s for s in shots if "written" in s]
    assert len(written) == len(views), [s for s in out.lines if "written" not in s]  # every view, <= 5 tries
    assert result["written"] == len(written) and result["refused"] == len(shots) - len(written)
    ds = Dataset(root)
    assert len(ds.shots) == len(written)
    for sh in ds.shots:
        assert sh.joints == {"torso_0": 0.3, "head_1": -0.1}
        assert set(sh.capture_ns) == {"head_left", "head_right"} and sh.state_ns is not None
        assert abs(sh.capture_ns["head_left"] - sh.capture_ns["head_right"]) < 0.2 * MS  # hardware-triggered
        assert abs(sh.state_ns - sh.capture_ns["head_left"]) < 20 * MS
    calib_out = tmp_path / "rby1.yaml"
    with pytest.raises(SystemExit) as e:
        calibration_cli(["solve", str(root), "--out", str(calib_out), "--quiet"])
    assert e.value.code == 0
    c = load_calibration(calib_out)
    for name in ("head_left", "head_right"):
        fit = c.cameras[name]
        assert abs(fit.fx / cam.fx - 1) < 0.005 and abs(fit.fy / cam.fy - 1) < 0.005, (name, fit)
        assert abs(fit.cx - cam.cx) < 2.0 and abs(fit.cy - cam.cy) < 2.0, (name, fit)
    got = pose7_to_T(np.array(c.stereo["head"].T_left_right))
    assert np.degrees(rotation_angle(got[:3, :3].T @ T_lr[:3, :3])) < 0.15
    assert np.linalg.norm(got[:3, 3] - T_lr[:3, 3]) < 1e-3


def test_cli_refuses_an_existing_dataset_and_bad_arguments(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    from services.drivers.cameras.capture import main

    cfg = tmp_path / "robot.yaml"
    cfg.write_text("cameras:\n  calibration: none.yaml\n  sources:\n    head_left: {kind: genicam, serial: L}\n")
    root = tmp_path / "ds"
    ShotWriter(root, default_spec(_cfg()), append=False)
    write_shot(root, 0, {"head_left": BOARD}, {})
    for args, msg in (
        (["--dataset", str(root)], "already holds 1 shots: pass --append"),
        (["--dataset", str(tmp_path / "new"), "--every", "0"], "--every must be > 0 s, got 0.0"),
        (["--dataset", str(tmp_path / "new"), "--set", "min_corners=2"], "min_corners"),
    ):
        with pytest.raises(SystemExit) as e:
            main(["--config", str(cfg), *args])
        assert e.value.code == 2 and msg in capsys.readouterr().err
    assert not (tmp_path / "new").exists()  # nothing created by a refused run
