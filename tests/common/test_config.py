"""Config loading: file sections, environment and --set overrides, errors naming the field."""

from __future__ import annotations

from pathlib import Path

import pytest

from common.config import ServiceConfig, load_config
from common.errors import ConfigError


class DemoConfig(ServiceConfig):
    rate_hz: float = 100.0
    name: str = "x"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "c.yaml"
    p.write_text(text)
    return p


def test_common_section_merged_under_service_section(tmp_path: Path) -> None:
    p = _write(tmp_path, "common:\n  robot_id: r2\n  zenoh: {connect: ['tcp/10.0.0.1:7447']}\ndemo:\n  rate_hz: 50\n")
    cfg = load_config(DemoConfig, "demo", p, env={})
    assert cfg.robot_id == "r2" and cfg.rate_hz == 50 and cfg.zenoh.connect == ["tcp/10.0.0.1:7447"]


def test_env_overrides_global_then_service_specific(tmp_path: Path) -> None:
    p = _write(tmp_path, "demo:\n  rate_hz: 50\n")
    env = {"HOMMI__rate_hz": "10", "HOMMI_DEMO__rate_hz": "20", "HOMMI__zenoh__mode": "peer"}
    cfg = load_config(DemoConfig, "demo", p, env=env)
    assert cfg.rate_hz == 20 and cfg.zenoh.mode == "peer"


def test_set_overrides_win(tmp_path: Path) -> None:
    cfg = load_config(
        DemoConfig, "demo", None, ["rate_hz=5", "zenoh.multicast_scouting=true"], env={"HOMMI__rate_hz": "1"}
    )
    assert cfg.rate_hz == 5 and cfg.zenoh.multicast_scouting is True


def test_errors_name_the_field(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"rate_hz: Input should be a valid number"):
        load_config(DemoConfig, "demo", None, ["rate_hz=fast"], env={})
    with pytest.raises(ConfigError, match=r"bogus: Extra inputs are not permitted"):
        load_config(DemoConfig, "demo", None, ["bogus=1"], env={})
    with pytest.raises(ConfigError, match=r"robot_id 'Bad-Id' must match"):
        load_config(DemoConfig, "demo", None, ["robot_id=Bad-Id"], env={})
    with pytest.raises(ConfigError, match=r"does not exist"):
        load_config(DemoConfig, "demo", tmp_path / "missing.yaml", env={})
    with pytest.raises(ConfigError, match=r"must look like key.path=value"):
        load_config(DemoConfig, "demo", None, ["rate_hz"], env={})


def test_deploy_configs_are_valid_for_every_service() -> None:
    """Every section of every deployment file is known and valid (a section no service reads is an error, not
    ignored); every service a file launches is one the launcher knows, has a role in the router's ACL when the
    router enforces one, and loads from that file."""
    from common.config import read_yaml
    from deploy.acl import ROLES
    from deploy.launch import KNOWN, SERVICES
    from deploy.router import load as load_router
    from services.drivers.cameras.config import CamerasConfig
    from services.drivers.rby1.config import Rby1DriverConfig
    from services.exec_bridge.config import ExecBridgeConfig
    from services.policy_server.config import PolicyServerConfig
    from services.sim.config import SimConfig
    from services.viz.config import VizConfig
    from services.wbc.config import WbcConfig

    classes: dict[str, type[ServiceConfig]] = {
        "sim": SimConfig,
        "wbc": WbcConfig,
        "exec_bridge": ExecBridgeConfig,
        "policy_server": PolicyServerConfig,
        "rby1": Rby1DriverConfig,
        "cameras": CamerasConfig,
        "viz": VizConfig,
    }
    assert set(classes) == set(KNOWN), "a service deploy.launch can start has no config class here"
    repo = Path(__file__).resolve().parents[2]
    files = sorted((repo / "deploy").glob("*.yaml"))
    assert {f.name for f in files} >= {"sim.yaml", "lockstep.yaml", "robot.yaml", "gpu_box.yaml"}
    for f in files:
        data = read_yaml(f)
        assert "common" in data, f"{f.name} needs a common section"
        unknown = set(data) - {"common", "launch", "router", *classes}
        assert not unknown, f"{f.name}: sections {sorted(unknown)} are read by no service"
        for name, cls in classes.items():
            if name in data:
                load_config(cls, name, f, env={})  # every field name and value is valid
        router = load_router(str(f), []) if "router" in data else None
        launched = (data.get("launch") or {}).get("services", list(SERVICES))
        for name in launched:
            assert name in KNOWN, f"{f.name}: launch.services names {name!r}; deploy.launch knows {KNOWN}"
            load_config(classes[name], name, f, env={})
            if router is not None and router.acl is not None and router.acl.enabled:
                assert name in ROLES, f"{f.name}: {name} is launched behind the ACL but has no role in deploy.acl"


def test_the_robot_workstation_starts_the_camera_driver_and_trusts_its_capture_times() -> None:
    """deploy/robot.yaml: the camera driver runs (after the robot driver, whose state it needs for poses), and
    the bridge takes its capture times as they are (the driver has already subtracted each camera's latency)."""
    from common.config import read_yaml
    from services.drivers.cameras.config import CamerasConfig
    from services.exec_bridge.config import ExecBridgeConfig

    repo = Path(__file__).resolve().parents[2]
    path = repo / "deploy" / "robot.yaml"
    launched = read_yaml(path)["launch"]["services"]
    assert "cameras" in launched and launched.index("rby1") < launched.index("cameras")
    cams = load_config(CamerasConfig, "cameras", path, env={})
    bridge = load_config(ExecBridgeConfig, "exec_bridge", path, env={})
    assert set(bridge.cameras) == set(cams.streams)
    for cam, inp in bridge.cameras.items():
        assert inp.timestamp == "capture" and inp.latency_ms == 0.0, cam
