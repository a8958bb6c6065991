"""The live viewer checked in a real browser: a lockstep pipeline with the viz service, its web viewer loaded in
headless Chromium; the 3D view and the head image must be drawn and must change as sim time moves on.

Screenshots are kept under ``out/viz/`` (printed), the first one as ``browser_live.png``.
"""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from common import codec
from common.config import read_yaml
from common.keys import Keys
from common.schemas import RobotState
from tests.conftest import free_port
from tests.integration.pipeline import lockstep_config
from tests.integration.procs import REPO, env, session, wait_port
from tests.viz import browser

pytestmark = pytest.mark.integration
ARTEFACTS = REPO / "out" / "viz"
# Regions of the default layout (fractions of the page: x0, y0, x1, y1): the 3D view is the left 60 % above the
# plots, the head camera the top of the right column.
WORLD_REGION = (0.03, 0.12, 0.57, 0.62)
HEAD_REGION = (0.63, 0.10, 0.97, 0.38)


def crop(img: np.ndarray, region: tuple[float, float, float, float]) -> np.ndarray:
    h, w = img.shape[:2]
    x0, y0, x1, y1 = region
    return img[int(y0 * h) : int(y1 * h), int(x0 * w) : int(x1 * w)]


def world_drawn(img: np.ndarray) -> bool:
    """The 3D view shows its dark background with the robot and the coloured head points on it."""
    s = browser.stats(crop(img, WORLD_REGION))
    dark = float(crop(img, WORLD_REGION).mean()) < 140  # not the white welcome page
    return dark and s["colours"] >= 40 and s["coloured"] >= 0.003


def head_drawn(img: np.ndarray) -> bool:
    s = browser.stats(crop(img, HEAD_REGION))
    return s["std"] >= 8 and s["colours"] >= 25


def describe(img: np.ndarray) -> dict[str, object]:
    """Why a screenshot fails the checks: each region's statistics and brightness."""
    return {
        "world": {**browser.stats(crop(img, WORLD_REGION)), "mean": float(crop(img, WORLD_REGION).mean())},
        "head": browser.stats(crop(img, HEAD_REGION)),
        "world_drawn": world_drawn(img),
        "head_drawn": head_drawn(img),
    }


class SimTime:
    """The newest robot-state time seen on the bus."""

    def __init__(self, port: int) -> None:
        self.t_ns = 0
        self._s = session(port)
        self._sub = self._s.declare_subscriber(Keys("rby1").robot_state, self._on)
        self._lock = threading.Lock()

    def _on(self, sample: object) -> None:
        st = codec.decode(sample.payload.to_bytes(), RobotState)  # type: ignore[attr-defined]
        with self._lock:
            self.t_ns = max(self.t_ns, st.capture_ns)

    def wait_past(self, t_ns: int, timeout_s: float) -> None:
        deadline = time.monotonic() + timeout_s
        while self.t_ns < t_ns:
            if time.monotonic() > deadline:
                raise TimeoutError(f"sim time stuck at {self.t_ns / 1e9:.2f} s, wanted {t_ns / 1e9:.2f} s")
            time.sleep(0.1)

    def close(self) -> None:
        self._sub.undeclare()
        self._s.close()


def _viz_config(tmp: Path, port: int, grpc: int, web: int) -> Path:
    # the expert backend: the robot does the laundry task (a scripted drift would leave the view's framing while a
    # slow browser catches up)
    path = lockstep_config(tmp, port, scene="laundry", backend={"name": "expert", "options": {"scene": "laundry"}})
    cfg = read_yaml(path)
    cfg["common"]["lockstep_timeout_s"] = 60.0  # the browser shares the 2 cores: start-up can take a while
    cfg["viz"] = {**cfg.get("viz", {}), "bind": "127.0.0.1", "grpc_port": grpc, "web_port": web}
    cfg["viz"]["advertise_host"] = "127.0.0.1"
    # Lighter than the defaults (the browser renders on the CPU next to the whole pipeline).
    cfg["viz"]["draw"] = {"image_hz": 5.0, "points_hz": 2.0, "state_hz": 10.0, "points_grid": 48}
    path.write_text(yaml.safe_dump(cfg))
    return path


def _viewer_url(err: Path, p: subprocess.Popen[bytes], timeout_s: float) -> str:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = re.search(r"^viz: open (\S+)$", err.read_text(), re.M) if err.exists() else None
        if m:
            return m.group(1)
        assert p.poll() is None, err.read_text()[-3000:]
        time.sleep(0.2)
    raise TimeoutError(f"the viz service printed no address:\n{err.read_text()[-3000:]}")


def _say(t0: float, what: str) -> None:
    print(f"[browser check +{time.monotonic() - t0:5.1f} s] {what}", flush=True)


@pytest.mark.timeout(900)
def test_web_viewer_draws_the_robot_and_the_cameras_and_follows_sim_time(tmp_path: Path) -> None:
    why = browser.missing()
    if why:
        pytest.fail(why)
    port, grpc, web = free_port(), free_port(), free_port()
    config = _viz_config(tmp_path, port, grpc, web)
    out, err = tmp_path / "launch.out", tmp_path / "launch.err"
    with open(out, "wb") as fo, open(err, "wb") as fe:
        # The pipeline runs niced: in lockstep it takes both cores as fast as it can, and a software-rendering
        # Chromium starved of CPU stopped answering screenshots for minutes on a slower 2-core VM (a lockstep
        # run's outcome does not depend on its speed; the browser's check does).
        p = subprocess.Popen(
            ["nice", "-n", "10", sys.executable, "-m", "deploy.launch", "--config", str(config), "--with", "viz"],
            cwd=REPO,
            env=env(),
            stdout=fo,
            stderr=fe,
        )
    clock: SimTime | None = None
    t0 = time.monotonic()
    try:
        url = _viewer_url(err, p, 120.0)
        wait_port(web, 30.0)
        wait_port(port, 30.0)
        clock = SimTime(port)
        clock.wait_past(1, 240.0)
        _say(t0, f"sim running; opening {url}")
        ARTEFACTS.mkdir(parents=True, exist_ok=True)
        with browser.Browser() as b:
            b.open(url)
            _say(t0, "page loaded")
            first = b.wait_for(
                lambda im: world_drawn(im) and head_drawn(im),
                timeout_s=240.0,
                describe=describe,
                save_to=ARTEFACTS / "browser_timeout.png",
            )
            t1 = clock.t_ns
            b.screenshot(ARTEFACTS / "browser_live.png")
            _say(t0, f"3D view and head image drawn at sim time {t1 / 1e9:.2f} s")
            clock.wait_past(t1 + 2_000_000_000, 240.0)  # two more seconds of sim time
            _say(t0, f"sim time {clock.t_ns / 1e9:.2f} s")
            later = b.wait_for(
                lambda im: (
                    browser.changed(crop(first, WORLD_REGION), crop(im, WORLD_REGION)) > 0.01
                    and browser.changed(crop(first, HEAD_REGION), crop(im, HEAD_REGION)) > 0.01
                ),
                timeout_s=120.0,
            )
            b.screenshot(ARTEFACTS / "browser_later.png")
            _say(t0, "both regions changed")
        print(f"\nscreenshots: {ARTEFACTS / 'browser_live.png'} {ARTEFACTS / 'browser_later.png'}")
        assert world_drawn(later) and head_drawn(later)
        assert p.poll() is None, "the pipeline stopped while the browser watched"
    finally:
        if clock is not None:
            clock.close()
        if p.poll() is None:
            p.send_signal(signal.SIGINT)
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
