"""Offline: an MCAP recording drawn on its robot-time timeline and saved as ``.rrd`` (what evaluation calls)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import msgpack
import numpy as np
import rerun as rr

from common.keys import Keys
from tests.integration.procs import REPO, env
from tests.replay.synth import write
from tests.viz import synth
from tests.viz.spy import RecordingSpy
from viz import paths
from viz.config import DrawConfig
from viz.draw import Drawer
from viz.recording import draw_recording, save_rrd

KEYS = Keys("rby1")
MS = synth.MS
RERUN_CLI = Path(rr.__file__).resolve().parents[1] / "rerun_cli" / "rerun"


def _items(steps: int = 50) -> list[tuple[str, object, int]]:
    """States every 10 ms, head RGB + pointmap every 50 ms (delivered 40 ms late), in arrival order."""
    out: list[tuple[str, object, int]] = []
    pending: list[tuple[int, object, str]] = []
    for k in range(steps):
        t = k * 10 * MS
        out.append((KEYS.robot_state, synth.state(t, base_x=0.01 * k, seq=k), t))
        if k % 5 == 0:
            rgb, pm = synth.head_frames(t, seq=k // 5)
            pending += [(t + 40 * MS, rgb, KEYS.camera("head", "rgb"))]
            pending += [(t + 40 * MS, pm, KEYS.camera("head", "pointmap"))]
        for item in [p for p in pending if p[0] <= t]:
            out.append((item[2], item[1], t))
            pending.remove(item)
    end = steps * 10 * MS
    out.append((KEYS.robot_state, b"\x93garbage", end))  # kept by the recorder, not an envelope
    out.append((KEYS.robot_state, msgpack.packb({"schema": "RobotState", "v": 1, "msg": {"seq": -1}}), end))
    return out


def test_a_recording_is_drawn_on_its_capture_times(tmp_path: Path) -> None:
    mcap = write(tmp_path / "run.mcap", _items())  # type: ignore[arg-type]
    spy = RecordingSpy()
    d = Drawer(spy, DrawConfig(robot=False, image_hz=100, points_hz=100, state_hz=100))  # type: ignore[arg-type]
    d.setup()
    s = draw_recording(d, mcap)
    assert s.messages == 50 + 2 * 10 + 2 and s.complete and not s.truncated
    assert s.rejected == 1 and s.unknown_schemas == {"": 1}
    images = spy.at(paths.cam_image("head"))
    assert len(images) == 10
    # each image sits at its capture time, not its arrival (40 ms later)
    assert [c.time[paths.TIMELINE] for c in images] == [np.timedelta64(k * 50 * MS, "ns") for k in range(10)]
    assert len(spy.at(f"{paths.HEAD_POINTS}/arm_masked")) == 10
    assert any(lvl == "WARN" and "undecodable" in text for lvl, text in spy.texts())
    assert spy.at("recording/metadata")


def test_save_rrd_writes_a_file_rerun_reads(tmp_path: Path) -> None:
    mcap = write(tmp_path / "episode_0.mcap", _items())  # type: ignore[arg-type]
    rrd = tmp_path / "rrd" / "episode_0.rrd"
    s = save_rrd(mcap, rrd, cfg=DrawConfig(robot=False))
    assert s.drawn > 0 and rrd.stat().st_size > 10_000
    p = subprocess.run(
        [str(RERUN_CLI), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120, check=False
    )
    assert p.returncode == 0, p.stdout + p.stderr


def test_the_cli_saves_a_recording(tmp_path: Path) -> None:
    mcap = write(tmp_path / "run.mcap", _items(20))  # type: ignore[arg-type]
    rrd = tmp_path / "run.rrd"
    p = subprocess.run(
        [sys.executable, "-m", "tools.viz", "--file", str(mcap), "--save", str(rrd), "--no-robot"],
        cwd=REPO,
        env=env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert p.returncode == 0, p.stderr[-2000:]
    assert rrd.is_file() and '"drawn"' in p.stdout


def test_the_cli_names_a_missing_file(tmp_path: Path) -> None:
    p = subprocess.run(
        [sys.executable, "-m", "tools.viz", "--file", str(tmp_path / "nope.mcap"), "--save", str(tmp_path / "x.rrd")],
        cwd=REPO,
        env=env(),
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert p.returncode == 1 and "does not exist" in p.stderr
