"""The library layers: the numpy-only representation imports without torch; libraries import no service."""

from __future__ import annotations

import subprocess
import sys

NUMPY_ONLY = (
    "hommi.config",
    "hommi.representation.frames",
    "hommi.representation.fps",
    "hommi.representation.head_points",
    "hommi.representation.gaze",
    "hommi.representation.model_layout",
    "hommi.representation.validation",
    "hommi.representation.model_inputs",
)


def _loaded_after_import(modules: tuple[str, ...]) -> set[str]:
    code = "import sys\n" + "".join(f"import {m}\n" for m in modules) + "print('\\n'.join(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    return set(out.split())


def test_representation_imports_without_torch() -> None:
    loaded = _loaded_after_import(NUMPY_ONLY)
    assert "numpy" in loaded  # the check itself works
    assert not {m for m in loaded if m == "torch" or m.startswith("torch.")}, "torch imported by the representation"


def test_libraries_import_no_service_and_no_zenoh() -> None:
    loaded = _loaded_after_import((*NUMPY_ONLY, "recording.reader", "recording.writer", "recording.timeline"))
    assert not {m for m in loaded if m.startswith("services")}
    assert "zenoh" not in loaded
