"""Where the RB-Y1M MJCF comes from: explicit path -> $HOMMI_RBY1_MJCF -> the copy in the repository."""

from __future__ import annotations

from pathlib import Path

import mujoco
import pytest

from common import robot_model as rm
from common.errors import ModelError

MODEL_DIR = rm.BUNDLED_MJCF.parent


def test_the_repository_copy_is_used_when_nothing_is_configured(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(rm.ENV_MJCF, raising=False)
    assert rm.resolve_mjcf() == rm.BUNDLED_MJCF.resolve()
    spec, nm = rm.load_spec()
    assert nm == rm.SDK_NAMES and spec.body(nm.head_body) is not None


def test_environment_overrides_the_repository_copy(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    other = tmp_path / "other.xml"
    other.write_text("<mujoco/>")
    monkeypatch.setenv(rm.ENV_MJCF, str(other))
    assert rm.resolve_mjcf() == other.resolve()
    assert rm.resolve_mjcf(str(rm.BUNDLED_MJCF)) == rm.BUNDLED_MJCF.resolve()  # an explicit path wins


def test_a_named_but_missing_file_is_an_error_not_a_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(rm.ENV_MJCF, "/nonexistent/rby1.xml")
    with pytest.raises(ModelError, match=r"/nonexistent/rby1.xml.*does not exist.*HOMMI_RBY1_MJCF"):
        rm.resolve_mjcf()
    with pytest.raises(ModelError, match=r"/nope.xml.*does not exist.*config"):
        rm.resolve_mjcf("/nope.xml")


def test_the_copy_carries_its_licence_and_stays_small() -> None:
    assert "Apache License" in (MODEL_DIR / "LICENSE").read_text()
    assert "Rainbow Robotics" in (MODEL_DIR / "NOTICE").read_text()
    assert "Changes from upstream" in (MODEL_DIR / "README.md").read_text()
    size = sum(p.stat().st_size for p in MODEL_DIR.rglob("*") if p.is_file())
    assert size < 4_000_000, f"models/rby1m is {size / 1e6:.1f} MB"


def test_every_collision_geom_has_a_mesh_of_its_own_or_a_primitive() -> None:
    """Collision geoms collide with hull meshes; visual meshes (decimated) are never used for contacts."""
    spec = mujoco.MjSpec.from_file(str(rm.BUNDLED_MJCF))
    visual = {g.meshname for g in spec.geoms if g.contype == 0 and g.conaffinity == 0 and g.meshname}
    collision = [g for g in spec.geoms if (g.contype or g.conaffinity) and g.type == mujoco.mjtGeom.mjGEOM_MESH]
    assert len(collision) > 400
    assert not visual & {g.meshname for g in collision}
