"""``common.code_version``: the commit of the checkout that holds the code, used by recordings and datasets."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from common.code_version import REPO, code_version, git_commit
from recording.provenance import provenance

HERE_REPO = Path(__file__).resolve().parents[2]


def _head() -> str:
    if shutil.which("git") is None:
        pytest.fail("git is not installed: the tests run in a git checkout of the project")
    proc = subprocess.run(["git", "rev-parse", "HEAD"], cwd=HERE_REPO, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        pytest.fail("not a git checkout: the tests run in a git checkout of the project")
    return proc.stdout.strip()


def test_repo_is_the_checkout_root() -> None:
    assert REPO == HERE_REPO
    assert (REPO / "common" / "code_version.py").is_file()


def test_recordings_and_datasets_name_this_checkouts_commit() -> None:
    head = _head()
    assert code_version().removesuffix("-dirty") == head
    assert provenance()["git_commit"] == code_version()


def test_a_folder_that_is_not_a_checkout_root_gives_nothing(tmp_path: Path) -> None:
    _head()
    assert git_commit(tmp_path) == ""  # not a repository
    assert git_commit(REPO / "common") == ""  # inside one, but not its root
