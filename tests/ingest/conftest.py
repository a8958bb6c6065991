"""Fixtures: synthetic sessions in the exact iPhUMI export layout (``hommi.data.iphone.synthetic``), written once
per test session into a temporary folder, and their ingest."""

from __future__ import annotations

import shutil
from datetime import UTC, datetime
from pathlib import Path

import pytest

from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.run import SessionResult, ingest
from hommi.data.iphone import synthetic as syn

START = datetime(2026, 4, 30, 0, 41, 19, 500000, tzinfo=UTC)
DURATION_S = 2.5
MAIN_SIZE = (320, 240)  # not the iPhone's 1920x1440: the ingest must not assume one resolution


@pytest.fixture(scope="session")
def session_src(tmp_path_factory: pytest.TempPathFactory) -> syn.SessionTruth:
    root = tmp_path_factory.mktemp("iphumi") / "iPhUMI_export"
    return syn.write_session(
        root, duration_s=DURATION_S, main_size=MAIN_SIZE, start=START, hide_tag={"left": (0, list(range(30, 90)))}
    )


@pytest.fixture(scope="session")
def ingested(session_src: syn.SessionTruth, tmp_path_factory: pytest.TempPathFactory) -> tuple[SessionResult, Path]:
    out = tmp_path_factory.mktemp("ds") / "ds.zarr"
    res = ingest(session_src.root, out, IngestConfig(workers=2), progress=False)
    return res, out


@pytest.fixture
def copy_src(session_src: syn.SessionTruth, tmp_path: Path):
    """A private copy of the session (for tests that damage files)."""

    def make() -> Path:
        dst = tmp_path / "export"
        shutil.copytree(session_src.root, dst)
        return dst

    return make
