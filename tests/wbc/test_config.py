"""WbcConfig: the paper's presets, overrides, and errors that name the bad value and the valid options."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from pydantic import ValidationError

from common.config import load_config
from common.errors import ConfigError
from common.service import main
from services.wbc.config import PRESETS, RBY1_JOINT_VELOCITY_LIMITS, WbcConfig
from services.wbc.service import run

# Paper, appendix Table "Whole-body IK parameters": (w_p, w_o, w_nom_torso, w_nom_arm, w_curr, w_base_pos,
# w_base_ori, w_com, b).
PAPER_TABLE = {
    "laundry": (1e4, 1e4, 50, 50, 50, 50, 50, 1e5, 0.08),
    "delivery": (1e4, 1e4, 1000, 1000, 1000, 50, 50, 1e5, 0.08),
    "tablescape": (1e4, 1e4, 200, 10, 10, 5000, 5000, 1e5, 0.08),
}


@pytest.mark.parametrize("preset", PRESETS)
def test_presets_hold_the_paper_table(preset: str) -> None:
    w = WbcConfig(preset=preset).weights
    got = (w.w_p, w.w_o, w.w_nom_torso, w.w_nom_arm, w.w_curr, w.w_base_pos, w.w_base_ori, w.w_com, *w.b_xy)
    want = PAPER_TABLE[preset]
    assert got == (*want, want[-1])


def test_upright_mode_per_preset() -> None:
    assert WbcConfig(preset="laundry").upright == "sum"
    assert WbcConfig(preset="delivery").upright == "fixed"
    assert WbcConfig(preset="tablescape").upright == "sum"


def test_defaults_follow_the_paper() -> None:
    c = WbcConfig()
    assert (c.rate_hz, c.solver, c.damping, c.velocity_scale) == (100.0, "daqp", 1e-6, 0.9)
    assert (c.base_max_linear, c.base_max_angular, c.base_linear_shape) == (1.0, 1.0, "disc")
    # The base's acceleration limits (the robot's; the sim models the same), holds brake at them by default.
    assert (c.base_max_linear_acc, c.base_max_angular_acc) == (1.0, 2.0) and c.hold_decel == (1.0, 2.0)
    assert c.braking_nominal and c.resume_ramp_s == 0.5 and c.collision.recovery == 0.2
    assert c.qp_primal_tolerance == pytest.approx(0.1 * c.output_tolerance * c.dt)  # 1e-9 m or rad per tick
    assert (c.collision.d_safe, c.collision.d_inf) == (0.01, 0.02)
    assert (c.target_timeout_s, c.target_duration_s) == (0.3, 0.1)
    assert c.frozen_torso_joints == ("torso_0", "torso_4", "torso_5")
    assert RBY1_JOINT_VELOCITY_LIMITS["torso_0"] == pytest.approx(2.0943951)  # 120 deg/s
    assert RBY1_JOINT_VELOCITY_LIMITS["left_arm_4"] == pytest.approx(6.28318531)  # 360 deg/s


def test_single_weights_override_the_preset_and_keep_the_rest() -> None:
    c = load_config(WbcConfig, "wbc", None, ["preset=tablescape", "weights.w_p=5000", "upright=fixed"], env={})
    assert c.weights.w_p == 5000 and c.weights.w_nom_arm == 10 and c.upright == "fixed"


def test_preset_from_deployment_file_section(tmp_path: Path) -> None:
    p = tmp_path / "d.yaml"
    p.write_text("common:\n  robot_id: r1\nwbc:\n  preset: delivery\n  weights: {w_com: 1000}\n")
    c = load_config(WbcConfig, "wbc", p, env={})
    assert c.robot_id == "r1" and c.weights.w_com == 1000 and c.weights.w_curr == 1000


def test_unknown_preset_lists_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match=r"preset 'kitchen' is unknown; valid: 'delivery', 'laundry', 'tablescape'"):
        load_config(WbcConfig, "wbc", None, ["preset=kitchen"], env={})


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"joint_velocity_limits": {"torso_9": 1.0}}, "unknown joints"),
        ({"frozen_torso_joints": ["left_arm_0"]}, "unknown torso joints"),
        ({"nominal_posture": {"elbow": 0.0}}, "unknown joints"),
        ({"collision": {"d_safe": 0.03, "d_inf": 0.02}}, "must be larger than d_safe"),
        ({"weights": {"b_xy": [0.0, 0.1]}}, "b_xy must be > 0"),
        ({"solver": "osqp"}, "daqp"),
        ({"neck": {"head_0_range": [0.5, -0.5]}}, "low < high"),
        ({"hold_base_decel_angular": 3.0}, "exceeds the base's acceleration limit"),
        ({"collision": {"recovery": 1.0}}, "recovery"),
        ({"base_max_linear_acc": 0.0}, "base_max_linear_acc"),
    ],
)
def test_bad_values_are_named(overrides: dict, message: str) -> None:
    with pytest.raises(ValidationError, match=message):
        WbcConfig(**overrides)


def test_missing_velocity_limit_is_named() -> None:
    lim = dict(RBY1_JOINT_VELOCITY_LIMITS)
    del lim["right_arm_6"]
    with pytest.raises(ValidationError, match="right_arm_6"):
        WbcConfig(joint_velocity_limits=lim)


def test_cli_help_and_print_config(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main("wbc", WbcConfig, run, argv=["--help"])
    assert e.value.code == 0
    assert "Whole-body controller" in capsys.readouterr().out
    main("wbc", WbcConfig, run, argv=["--set", "preset=delivery", "--print-config"])
    printed = json.loads(capsys.readouterr().out)
    assert printed["preset"] == "delivery" and printed["weights"]["w_nom_torso"] == 1000


def test_cli_rejects_bad_config_with_exit_2(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("wbc:\n  rate_hz: -5\n")
    with pytest.raises(SystemExit) as e:
        main("wbc", WbcConfig, run, argv=["--config", str(p)])
    assert e.value.code == 2
    assert "rate_hz" in capsys.readouterr().err
