"""Headless Chromium (Debian's ``chromium`` + ``chromium-driver``) driven by selenium, for checking the web viewer.

``chromium --headless --screenshot`` returns before the viewer's WebAssembly has drawn anything, so the page is
loaded with selenium and screenshots are taken once the canvas shows data. The viewer renders through WebGL2 on
SwiftShader; ``renderer=webgl`` avoids the WebGPU path, which crashes headless (../shared/docs/notes-viz.md).
"""

from __future__ import annotations

import contextlib
import io
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
INSTALL_HINT = "apt-get install -y --no-install-recommends chromium chromium-driver (.ci/run does this)"


def missing() -> str | None:
    """Why the browser check cannot run here, or None."""
    for exe in (CHROMIUM, CHROMEDRIVER):
        if not Path(exe).is_file() and shutil.which(Path(exe).name) is None:
            return f"{exe} is not installed: {INSTALL_HINT}"
    return None


FLAGS = (
    "--headless=new",
    "--no-sandbox",
    "--disable-dev-shm-usage",
    "--disable-breakpad",  # no crash handler processes that outlive the browser
    "--disable-extensions",
    "--disable-background-networking",
    "--no-first-run",
    "--mute-audio",
)


class Browser:
    """One headless Chromium session; leaving the ``with`` block ends every process it started, even when the
    renderer no longer answers (``quit`` alone can leave a busy browser running)."""

    def __init__(self, width: int = 1280, height: int = 800) -> None:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service

        self._profile = tempfile.TemporaryDirectory(prefix="hommi-chromium-")
        opts = webdriver.ChromeOptions()
        for a in (*FLAGS, f"--window-size={width},{height}", f"--user-data-dir={self._profile.name}"):
            opts.add_argument(a)
        opts.binary_location = shutil.which("chromium") or CHROMIUM
        self.driver = webdriver.Chrome(service=Service(shutil.which("chromedriver") or CHROMEDRIVER), options=opts)
        # A starved renderer can leave a command unanswered: give up on it after 30 s (not 3 x 120 s) and retry.
        self.driver.command_executor.client_config.timeout = 30

    def __enter__(self) -> Browser:
        return self

    def __exit__(self, *exc: object) -> None:
        import psutil

        procs: list[psutil.Process] = []
        with contextlib.suppress(Exception):
            procs = psutil.Process(self.driver.service.process.pid).children(recursive=True)
        with contextlib.suppress(Exception):
            self.driver.quit()
        # Anything of this session still alive (matched by its own profile directory) is ended.
        for p in psutil.process_iter(["cmdline"]):
            with contextlib.suppress(psutil.Error):
                if any(self._profile.name in a for a in p.info["cmdline"] or ()):
                    procs.append(p)
        for p in procs:
            with contextlib.suppress(psutil.Error):
                p.kill()
        psutil.wait_procs(procs, timeout=5)
        self._profile.cleanup()

    def open(self, url: str) -> None:
        sep = "&" if "?" in url else "?"
        self.driver.get(f"{url}{sep}renderer=webgl")

    def screenshot(self, path: Path | None = None) -> np.ndarray:
        """The page as an (H, W, 3) uint8 array (also written to ``path`` as PNG)."""
        from PIL import Image

        png = self.driver.get_screenshot_as_png()
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(png)
        return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))

    def wait_for(
        self,
        check: Callable[[np.ndarray], bool],
        timeout_s: float,
        every_s: float = 1.0,
        describe: Callable[[np.ndarray], object] | None = None,
        save_to: Path | None = None,
    ) -> np.ndarray:
        """Screenshots until ``check(image)`` holds; TimeoutError with ``describe(last image)`` otherwise (the last
        image saved to ``save_to`` for a person to look at). A screenshot the busy renderer does not deliver in time
        (chromedriver gives up after 10 s) is retried."""
        from selenium.common.exceptions import TimeoutException
        from urllib3.exceptions import HTTPError

        deadline = time.monotonic() + timeout_s
        img: np.ndarray | None = None
        while True:
            try:
                img = self.screenshot()
            except (TimeoutException, HTTPError, TimeoutError):
                img = None
            if img is not None and check(img):
                return img
            if time.monotonic() > deadline:
                last = (describe or stats)(img) if img is not None else "no screenshot"
                if img is not None and save_to is not None:
                    save_png(save_to, img)
                raise TimeoutError(f"viewer never passed the check within {timeout_s} s (last: {last})")
            time.sleep(every_s)


def save_png(path: Path, img: np.ndarray) -> None:
    from PIL import Image

    path.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(img).save(path)


def stats(img: np.ndarray) -> dict[str, float]:
    """Pixel statistics of an image region: grey-level std, share of strongly coloured pixels, distinct colours."""
    a = img.reshape(-1, 3).astype(np.int32)
    sat = a.max(axis=1) - a.min(axis=1)
    q = (a // 16) * np.array([256, 16, 1])
    return {
        "std": float(a.mean(axis=1).std()),
        "coloured": float((sat > 60).mean()),
        "colours": float(len(np.unique(q.sum(axis=1)))),
    }


def changed(a: np.ndarray, b: np.ndarray) -> float:
    """Share of pixels that differ by more than 24 grey levels between two images of one region."""
    return float((np.abs(a.astype(np.int32) - b.astype(np.int32)).max(axis=-1) > 24).mean())
