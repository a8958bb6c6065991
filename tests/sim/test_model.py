"""The sim model: MJCF resolution through config, the name map, clear errors, and what the sim edits."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from common import robot_model as rm
from common.errors import ModelError
from services.sim import render_profile
from services.sim.model import ALL_CAMERAS, FLOOR_BITS, RobotIndex, build_robot_spec
from services.sim.plant import SimPlant
from tests.sim.conftest import command, sim_config

MINIMAL_MJCF = """
<mujoco model="not_rby1">
  <worldbody>
    <body name="base"><freejoint name="world_j"/><geom type="box" size=".1 .1 .1"/>
      <body name="link_torso_5"><joint name="torso_0"/><geom type="sphere" size=".05"/></body>
    </body>
  </worldbody>
</mujoco>
"""


def test_configured_path_wins_over_the_environment(monkeypatch: pytest.MonkeyPatch, mjcf_path: Path) -> None:
    monkeypatch.setenv(rm.ENV_MJCF, "/nonexistent/rby1.xml")
    spec, nm = build_robot_spec(sim_config(mjcf=str(mjcf_path)))
    assert nm == rm.SDK_NAMES
    assert spec.joint("base_x") is not None


def test_missing_model_file_names_the_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(rm.ENV_MJCF, "/nonexistent/rby1.xml")
    with pytest.raises(ModelError, match=r"/nonexistent/rby1.xml.*does not exist.*HOMMI_RBY1_MJCF"):
        build_robot_spec(sim_config())


def test_model_missing_names_lists_them(tmp_path: Path) -> None:
    p = tmp_path / "not_rby1.xml"
    p.write_text(MINIMAL_MJCF)
    with pytest.raises(ModelError) as e:
        build_robot_spec(sim_config(mjcf=str(p)))
    msg = str(e.value)
    assert "matches no known RB-Y1M name map" in msg
    for missing in ("joint torso_1", "joint head_1", "body link_head_2", "joint gripper_finger_l1"):
        assert missing in msg


def test_compiled_model_without_a_sim_camera_is_refused(plant: SimPlant) -> None:
    spec = plant.spec.copy()
    spec.delete(spec.camera("wrist_right"))
    with pytest.raises(ModelError, match="camera 'wrist_right' missing from the compiled sim model"):
        RobotIndex.build(spec.compile(), plant.names)


def test_every_name_the_plant_uses_maps_into_the_model(plant: SimPlant) -> None:
    m, idx, nm = plant.model, plant.idx, plant.names
    for ours, i in zip(rm.COMMAND_JOINTS, idx.qpos, strict=True):
        assert m.jnt_qposadr[m.joint(nm.joint(ours)).id] == i
    assert {m.camera(i).name for i in range(m.ncam)} == set(ALL_CAMERAS)
    assert m.site(idx.tcp_sites[0]).name == rm.TCP_LEFT_SITE and m.site(idx.head_site).name == rm.HEAD_SITE
    assert plant.state().joint_names == rm.COMMAND_JOINTS
    # Wheels are frozen (no joints), the base is planar, fingers stay (coupled by the model's equality).
    joints = {m.joint(j).name for j in range(m.njnt)}
    assert not joints & set(nm.wheels)
    assert set(rm.PLANAR_BASE) <= joints and set(nm.left_fingers) <= joints
    assert m.neq == 2


def test_robot_does_not_touch_the_floor(plant: SimPlant) -> None:
    """The floor only collides with scene objects (bit 2): a planar base dragging on it would be friction noise."""
    m = plant.model
    floor = m.geom("floor").id
    assert m.geom_contype[floor] == FLOOR_BITS and m.geom_conaffinity[floor] == FLOOR_BITS
    for _ in range(20):
        plant.step(command(plant, v=(0.5, 0.0, 0.0)))
    assert all(floor not in (c.geom1, c.geom2) for c in plant.data.contact[: plant.data.ncon])


def test_light_profile_changes_rendering_only(plant: SimPlant) -> None:
    """Decimated visuals, same physics: light and full plants give bit-identical trajectories."""
    full = SimPlant(sim_config(render_profile="full"))
    d = plant.decimation
    # the repository's model is decimated already (models/rby1m/README.md), so the profile finds little left
    assert d.meshes > 40 and d.faces_after <= d.faces_before
    assert full.decimation.meshes == 0
    for k in range(50):
        c = command(plant, v=(0.3, 0.1, 0.2), widths=(0.05, 0.02), seq=k)
        plant.step(c)
        full.step(c)
    np.testing.assert_array_equal(plant.data.qpos, full.data.qpos)
    vis = [g for g in range(plant.model.ngeom) if plant.model.geom_group[g] == 2]
    assert len(vis) == len([g for g in range(full.model.ngeom) if full.model.geom_group[g] == 2])
    full.close()


def test_decimated_meshes_are_cached_on_disk(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setattr(render_profile, "_MEMO", {})
    spec, _ = build_robot_spec(sim_config())
    first = render_profile.apply_render_profile(spec, "light", str(tmp_path))
    assert first.cache_hits == 0 and len(list(tmp_path.glob("*.npz"))) == first.meshes
    monkeypatch.setattr(render_profile, "_MEMO", {})
    spec, _ = build_robot_spec(sim_config())
    again = render_profile.apply_render_profile(spec, "light", str(tmp_path))
    assert again.cache_hits == first.meshes and again.faces_after == first.faces_after
    m = spec.compile()
    assert any(m.mesh(i).name.startswith("lite/") for i in range(m.nmesh))


def test_cache_inside_shared_is_refused() -> None:
    spec, _ = build_robot_spec(sim_config())
    shared = Path(render_profile.__file__).resolve().parents[3] / "shared"
    with pytest.raises(ValueError, match="read-only"):
        render_profile.apply_render_profile(spec, "light", str(shared / "models" / "cache"))


def test_free_floor_plane_is_hidden_but_still_collides(plant: SimPlant) -> None:
    m = plant.model
    floor = m.geom("floor").id
    assert m.geom_group[floor] == 3 and m.geom_type[floor] == mujoco.mjtGeom.mjGEOM_PLANE
    vis = m.geom("floor_visual").id
    assert m.geom_contype[vis] == 0 and m.geom_conaffinity[vis] == 0 and m.geom_group[vis] == 0
