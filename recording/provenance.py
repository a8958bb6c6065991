"""What a recording says about where it came from: project version, git commit (``common.code_version``), host."""

from __future__ import annotations

import datetime as dt
import importlib.metadata
import platform

from common.code_version import code_version


def project_version() -> str:
    try:
        return importlib.metadata.version("hommi-runtime")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def provenance() -> dict[str, str]:
    return {
        "project": "hommi-runtime",
        "project_version": project_version(),
        "git_commit": code_version(),
        "host": platform.node(),
        "python": platform.python_version(),
        "started_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
    }
