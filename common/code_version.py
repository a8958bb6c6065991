"""Which code wrote something: the git commit of this checkout (recordings, dataset episodes, checkpoints).

One helper for every writer: ``code_version()`` is ``<40-hex commit>`` with ``-dirty`` appended when tracked
files have local changes, or ``""`` when git or the checkout is missing (an installed package, a tarball).
The repository is the one holding this file (``common/`` sits at its root); the answer is computed once per
process.
"""

from __future__ import annotations

import contextlib
import functools
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _git(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=5, check=True)


def git_commit(repo: Path = REPO) -> str:
    """The commit checked out at ``repo`` (``-dirty`` if tracked files changed), or "" without git or a checkout."""
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        top = Path(_git("rev-parse", "--show-toplevel", cwd=repo).stdout.strip()).resolve()
        if top != Path(repo).resolve():
            return ""  # ``repo`` is not a checkout's root (e.g. installed inside another repository)
        head = _git("rev-parse", "HEAD", cwd=repo).stdout.strip()
        dirty = _git("status", "--porcelain", "--untracked-files=no", cwd=repo).stdout.strip()
        return head + ("-dirty" if dirty else "")
    return ""


@functools.cache
def code_version() -> str:
    """``git_commit()`` of this checkout, cached for the process."""
    return git_commit(REPO)


__all__ = ["REPO", "code_version", "git_commit"]
