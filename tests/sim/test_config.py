"""SimConfig: defaults match the issue, bad values are refused with the field and the valid options."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from common.config import load_config
from common.errors import ConfigError
from services.sim.config import SimConfig

REPO = Path(__file__).resolve().parents[2]


def test_defaults_follow_the_issue() -> None:
    c = SimConfig()
    assert (c.physics_dt, c.control_dt, c.substeps, c.watchdog_s) == (0.002, 0.01, 5, 0.2)
    assert (c.cameras.head.width, c.cameras.head.height, c.cameras.wrist_left.width) == (512, 512, 224)
    assert all(cam.rate_hz == 20.0 for _, cam in c.cameras.items())
    assert c.cameras.head.streams == ["rgb", "depth"]  # consumers compute points from the depth
    assert c.lockstep_participants == ["wbc"] and c.render_profile == "light"


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("scene=kitchen", "unknown scene 'kitchen'; valid: 'delivery', 'empty', 'laundry', 'tablescape'"),
        ("control_dt=0.004", None),  # fine: 250 Hz control, 2 substeps
        ("physics_dt=0.003", "must be a whole multiple of physics_dt"),
        ("state_every=2", "below 100 Hz"),
        ("stereo.num_disparities=40", "multiple of 16"),
        ("stereo.depth_source=lidar", "stereo.depth_source"),
        ("cameras.head.streams=[rgb, rgb]", "duplicate stream"),
        ("joints.limits={tail: [0, 1]}", "unknown joints ['tail']"),
        ("gripper.width_min=0.1", "width_min 0.1 must be < width_max"),
        ("lockstep_participants=[WBC]", "must match [a-z0-9_]+"),
        ("bogus=1", "bogus"),
    ],
)
def test_bad_values_are_refused_by_name(override: str, message: str | None) -> None:
    if message is None:
        load_config(SimConfig, "sim", None, [override], env={})
        return
    with pytest.raises(ConfigError) as e:
        load_config(SimConfig, "sim", None, [override], env={})
    assert message in str(e.value)


def test_cli_help_and_config_file(tmp_path: Path) -> None:
    cfg = tmp_path / "sim.yaml"
    cfg.write_text("common: {clock: lockstep}\nsim: {scene: delivery, seed: 7, cameras: {head: {rate_hz: 10}}}\n")
    run = [sys.executable, "-m", "services.sim"]
    h = subprocess.run([*run, "--help"], check=False, cwd=REPO, capture_output=True, text=True, timeout=60)
    assert h.returncode == 0 and "--config" in h.stdout
    p = subprocess.run(
        [*run, "--config", str(cfg), "--print-config"],
        check=False,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 0, p.stderr
    c = SimConfig.model_validate_json(p.stdout)
    assert (c.scene, c.seed, c.clock, c.cameras.head.rate_hz) == ("delivery", 7, "lockstep", 10.0)
    bad = subprocess.run(
        [*run, "--set", "scene=kitchen"], check=False, cwd=REPO, capture_output=True, text=True, timeout=60
    )
    assert bad.returncode == 2 and "unknown scene" in bad.stderr


def test_plain_floor_needs_the_light_profile() -> None:
    assert SimConfig(floor="plain").floor == "plain"
    with pytest.raises(ValueError, match="light"):
        SimConfig(floor="plain", render_profile="full")
