"""What a recording says about where it came from: project version, git commit, host, config."""

from __future__ import annotations

import contextlib
import datetime as dt
import importlib.metadata
import platform
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def project_version() -> str:
    try:
        return importlib.metadata.version("hommi-runtime")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def git_commit() -> str:
    """The checkout's commit (``-dirty`` if it has local changes), or "" when git or the repo is missing."""
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        head = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=REPO, capture_output=True, text=True, timeout=2, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=REPO,
            capture_output=True,
            text=True,
            timeout=2,
            check=False,
        ).stdout.strip()
        return head + ("-dirty" if dirty else "")
    return ""


def provenance() -> dict[str, str]:
    return {
        "project": "hommi-runtime",
        "project_version": project_version(),
        "git_commit": git_commit(),
        "host": platform.node(),
        "python": platform.python_version(),
        "started_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }
