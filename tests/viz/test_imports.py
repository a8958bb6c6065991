"""The viewer costs nothing when it is not used: importing any project module outside the viewer's own drawing
code never imports rerun (it is an optional extra of ~500 MB)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.integration.procs import REPO, env

#: Modules that draw and therefore import rerun; everything else must not.
DRAWING = ("viz.", "services.viz.live")
PACKAGES = ("common", "deploy", "services", "tools", "viz")


def project_modules() -> list[str]:
    out = []
    for pkg in PACKAGES:
        for f in sorted((REPO / pkg).rglob("*.py")):
            rel = f.relative_to(REPO).with_suffix("")
            parts = list(rel.parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            name = ".".join(parts)
            drawing = name.startswith(DRAWING) and name != "viz.config"
            if parts[-1] == "__main__" or drawing:
                continue
            out.append(name)
    return out


def test_importing_the_project_never_imports_rerun() -> None:
    mods = project_modules()
    assert "services.viz.service" in mods and "tools.viz" in mods and "viz.config" in mods
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}:\n"
        "    importlib.import_module(m)\n"
        "bad = sorted(m for m in sys.modules if m == 'rerun' or m.startswith(('rerun.', 'rerun_bindings')))\n"
        "print(len(bad)); print(bad[:5])\n"
        "sys.exit(1 if bad else 0)\n"
    )
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env(), capture_output=True, text=True, timeout=300, check=False
    )
    assert p.returncode == 0, f"rerun was imported: {p.stdout} {p.stderr[-2000:]}"


def test_the_drawing_modules_do_import_rerun() -> None:
    """The check above can fail: the drawing code really pulls rerun in."""
    code = "import sys, viz.draw; sys.exit(0 if 'rerun' in sys.modules else 1)"
    p = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, env=env(), capture_output=True, text=True, timeout=120, check=False
    )
    assert p.returncode == 0, p.stderr[-2000:]


def test_no_module_of_the_tree_is_forgotten() -> None:
    assert Path(REPO / "viz" / "draw.py").is_file()
    assert len(project_modules()) > 50
