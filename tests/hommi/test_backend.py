"""The hommi policy_server backend on a random-init tiny checkpoint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.action_layout import LOOK_AT, unpack
from common.errors import ConfigError, PolicyError
from common.geometry import T_to_pose7, make_T, pose7_to_T, rot_z
from common.schemas import ObservationWindow
from hommi.config import get_config
from hommi.make_checkpoint import make_random_checkpoint
from hommi.representation.frames import change_frame, points_to_frame
from hommi.representation.gaze import look_at_from_head_poses
from hommi.synthetic import synthetic_window
from services.policy_server.backend import BackendConfig, PolicyBackend, make_backend
from services.policy_server.backends.hommi import HommiBackend


def backend(ckpt: Path, **options: object) -> HommiBackend:
    be = make_backend(BackendConfig(name="hommi", options={"checkpoint": str(ckpt), "seed": 0, **options}))
    assert isinstance(be, HommiBackend)
    return be


def window(name: str = "tiny", seed: int = 3) -> ObservationWindow:
    return synthetic_window(get_config(name).model, seed=seed)


def replace(obs: ObservationWindow, **fields: object) -> ObservationWindow:
    data = {k: getattr(obs, k) for k in type(obs).model_fields}
    data.update(fields)
    return ObservationWindow(**data)


def moved(obs: ObservationWindow, G: np.ndarray) -> ObservationWindow:
    """The same scene with the odometry origin moved by G."""

    def mv(p: np.ndarray) -> np.ndarray:
        return T_to_pose7(change_frame(G, pose7_to_T(p)))

    return replace(
        obs,
        ee_left=mv(obs.ee_left),
        ee_right=mv(obs.ee_right),
        head_pose=mv(obs.head_pose),
        base_pose=mv(obs.base_pose),
        T_odom_camera={k: mv(v) for k, v in obs.T_odom_camera.items()},
    )


@pytest.fixture(scope="module")
def tiny_backend(tiny_checkpoint: Path) -> HommiBackend:
    be = backend(tiny_checkpoint)
    be.warmup()
    return be


def test_registry_builds_a_warm_backend_with_meta(tiny_backend: HommiBackend) -> None:
    assert isinstance(tiny_backend, PolicyBackend)
    meta = tiny_backend.meta
    assert (meta.obs_steps, meta.action_horizon, meta.dt_ns, meta.obs_dt_ns) == (
        2,
        32,
        50_000_000,
        50_000_000,
    )
    assert meta.obs_spec == {
        "rgb/wrist_left": (224, 224, 3),
        "rgb/wrist_right": (224, 224, 3),
        "rgb/head": (512, 512, 3),
        "pointmap/head": (32, 32, 3),
    }
    assert meta.model_id.startswith("hommi:tiny:")
    assert tiny_backend.ready and tiny_backend.device.type == "cpu"


def test_infer_returns_valid_odometry_frame_actions(tiny_backend: HommiBackend) -> None:
    obs = window()
    a = tiny_backend.infer(obs)
    assert a.shape == (32, 23) and a.dtype == np.float64 and np.isfinite(a).all()
    T_left, T_right, look_at, widths = unpack(a)
    for T in (T_left, T_right):
        R = T[:, :3, :3]
        np.testing.assert_allclose(R @ np.swapaxes(R, 1, 2), np.broadcast_to(np.eye(3), R.shape), atol=1e-9)
        np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-9)
    # in odometry, near the robot: a random model's normalised outputs stay inside the fitted ranges, which
    # are expressed in the left-gripper frame around the current TCP
    assert np.all((widths > -0.05) & (widths < 0.15))
    assert np.all(np.linalg.norm(look_at - obs.ee_left[-1, :3], axis=1) < 2.0)
    assert np.all(np.linalg.norm(T_left[:, :3, 3] - obs.ee_left[-1, :3], axis=1) < 1.5)
    assert tiny_backend.last_look_at_source == "policy"
    assert set(tiny_backend.last_timings_ms) == {"prepare", "model", "decode", "total"}


def test_actions_follow_the_robot_when_odometry_moves(tiny_checkpoint: Path) -> None:
    """Gripper-centric: the same scene seen from a moved odometry frame gives the same actions, moved."""
    G = make_T(rot_z(1.1), np.array([3.0, -2.0, 0.1]))
    obs = window()
    a = backend(tiny_checkpoint).infer(obs)
    b = backend(tiny_checkpoint).infer(moved(obs, G))
    Ta_l, Ta_r, la, wa = unpack(a)
    Tb_l, Tb_r, lb, wb = unpack(b)
    np.testing.assert_allclose(Tb_l, change_frame(G, Ta_l), atol=1e-5)
    np.testing.assert_allclose(Tb_r, change_frame(G, Ta_r), atol=1e-5)
    np.testing.assert_allclose(lb, points_to_frame(G, la), atol=1e-5)
    np.testing.assert_allclose(wb, wa, atol=1e-6)


def test_seeded_sampling_is_deterministic_and_reset_replays(tiny_checkpoint: Path) -> None:
    obs = window()
    be1, be2 = backend(tiny_checkpoint), backend(tiny_checkpoint)
    first = be1.infer(obs)
    np.testing.assert_array_equal(first, be2.infer(obs))
    second = be1.infer(obs)  # the generator advanced
    be1.reset()
    np.testing.assert_array_equal(be1.infer(obs), first)
    assert not np.array_equal(first, second)
    assert not np.array_equal(first, backend(tiny_checkpoint, seed=1).infer(obs))


def test_read_only_wire_arrays_are_accepted(tiny_backend: HommiBackend) -> None:
    obs = window()
    for a in (*obs.rgb.values(), *obs.pointmaps.values()):
        a.setflags(write=False)
    assert np.isfinite(tiny_backend.infer(obs)).all()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda o: {"rgb": {k: v for k, v in o.rgb.items() if k != "wrist_right"}},
            "rgb/wrist_right: missing",
        ),
        (
            lambda o: {"rgb": {**o.rgb, "head": o.rgb["head"][:, :256, :256]}},
            r"rgb/head: expected per-step \(512",
        ),
        (
            lambda o: {"pointmaps": {"head": o.pointmaps["head"][:, :16]}},
            r"pointmap/head: expected per-step \(32",
        ),
        (lambda o: {"pointmaps": {}, "T_odom_camera": {}}, "pointmap/head: missing"),
    ],
)
def test_bad_windows_raise_policy_errors_naming_the_input(tiny_backend: HommiBackend, change, message) -> None:  # type: ignore[no-untyped-def]
    obs = window()
    with pytest.raises(PolicyError, match=message):
        tiny_backend.infer(replace(obs, **change(obs)))


def test_all_problems_are_reported_together(tiny_backend: HommiBackend) -> None:
    obs = window()
    bad = replace(obs, rgb={"wrist_left": obs.rgb["wrist_left"]}, pointmaps={}, T_odom_camera={})
    with pytest.raises(PolicyError, match=r"rgb/wrist_right: missing.*rgb/head: missing.*pointmap/head: missing"):
        tiny_backend.infer(bad)


def test_wrong_step_count_and_spacing(tiny_backend: HommiBackend) -> None:
    obs = window()
    one = replace(
        obs,
        timestamps_ns=obs.timestamps_ns[1:],
        rgb={k: v[1:] for k, v in obs.rgb.items()},
        pointmaps={k: v[1:] for k, v in obs.pointmaps.items()},
        T_odom_camera={k: v[1:] for k, v in obs.T_odom_camera.items()},
        capture_ns={},
        ee_left=obs.ee_left[1:],
        ee_right=obs.ee_right[1:],
        gripper_widths=obs.gripper_widths[1:],
        base_pose=obs.base_pose[1:],
        head_pose=obs.head_pose[1:],
    )
    with pytest.raises(PolicyError, match="expected 2 observation steps, got 1"):
        tiny_backend.infer(one)
    ts = obs.timestamps_ns.copy()
    ts[0] = ts[1] - 5_000_000
    with pytest.raises(PolicyError, match="step spacing"):
        tiny_backend.infer(replace(obs, timestamps_ns=ts, capture_ns={}))


def test_no_active_neck_holds_the_current_gaze(tiny_checkpoint: Path) -> None:
    be = backend(tiny_checkpoint, config="tiny_no_active_neck")
    obs = window()
    a = be.infer(obs)
    T_head = pose7_to_T(obs.head_pose[-1])
    expected = T_head[:3, 3] + 1.0 * T_head[:3, 0]  # 1 m along the neck-tilt link's forward (+x) axis
    np.testing.assert_allclose(a[:, LOOK_AT], np.broadcast_to(expected, (32, 3)), atol=1e-9)
    assert be.last_look_at_source == "held:head_pose"
    policy_look = backend(tiny_checkpoint).infer(obs)[:, LOOK_AT]
    assert not np.allclose(policy_look, a[:, LOOK_AT])
    # the option overrides the preset the other way round, too
    assert backend(tiny_checkpoint, config="tiny_no_active_neck", neck="policy").infer(obs)[:, LOOK_AT].std(0).sum() > 0


def test_baselines_serve_23d_actions(tmp_path: Path) -> None:
    for name, source in (("tiny_wrist_only", "held:head_pose"), ("tiny_rgb_only", "head_pose_action")):
        ckpt = make_random_checkpoint(name, tmp_path / name)
        be = backend(ckpt)
        obs = window(name)
        if name == "tiny_wrist_only":
            assert obs.T_odom_camera == {} and "rgb/head" not in be.meta.obs_spec
        a = be.infer(obs)
        assert be.last_look_at_source == source
        if name == "tiny_wrist_only":  # head_pose frame: x forward on the RB-Y1M neck link
            assert a.shape == (32, 23) and np.isfinite(a).all() and not be.meta.head_pose
            T_head = pose7_to_T(obs.head_pose[-1])
            np.testing.assert_allclose(a[:, LOOK_AT], np.broadcast_to(T_head[:3, 3] + T_head[:3, 0], (32, 3)))
        else:  # rgb_only: the 23 wire columns, then the predicted head pose for the WBC's head task
            assert be.meta.head_pose and a.shape == (32, 30) and np.isfinite(a).all()
            head = a[:, 23:]
            np.testing.assert_allclose(np.linalg.norm(head[:, 3:], axis=1), 1.0, atol=1e-9)
            looks = look_at_from_head_poses(pose7_to_T(head), be.cfg.inference.gaze)
            np.testing.assert_allclose(a[:, LOOK_AT], looks, atol=1e-6)
            # the head moves with the predicted actions, not with the measured head
            assert np.ptp(head[:, :3], axis=0).sum() > 0


def test_options_are_validated(tiny_checkpoint: Path) -> None:
    with pytest.raises(ConfigError, match="bogus"):
        backend(tiny_checkpoint, bogus=1)
    with pytest.raises(ConfigError, match="checkpoint"):
        make_backend(BackendConfig(name="hommi", options={}))
    with pytest.raises(PolicyError, match=r"CUDA is not available|cuda_graphs"):
        backend(tiny_checkpoint, device="cpu", cuda_graphs=True)
    with pytest.raises(ConfigError, match="unknown HoMMI policy config"):
        backend(tiny_checkpoint, config="nope")


def test_served_actions_depend_on_every_input(tiny_backend: HommiBackend) -> None:
    """Same noise (reset), one input changed at a time: the actions change (the random checkpoint's DiT
    output layers are jittered, so every branch reaches the output)."""
    obs = window()
    tiny_backend.reset()
    base = tiny_backend.infer(obs)
    changes = {
        "wrist image": {"rgb": {**obs.rgb, "wrist_right": 255 - obs.rgb["wrist_right"]}},
        "head image": {"rgb": {**obs.rgb, "head": 255 - obs.rgb["head"]}},
        "head pointmap": {"pointmaps": {"head": obs.pointmaps["head"] * np.float32(1.3)}},
        "gripper width": {"gripper_widths": obs.gripper_widths + 0.01},
    }
    for name, change in changes.items():
        tiny_backend.reset()
        assert np.abs(tiny_backend.infer(replace(obs, **change)) - base).max() > 1e-9, name


def test_bf16_autocast_path_runs_and_stays_close_to_fp32(tiny_checkpoint: Path) -> None:
    """The GPU default (bf16 autocast, fp32 scheduler and normalizer), exercised on the CPU."""
    obs = window()
    fp32 = backend(tiny_checkpoint, precision="fp32").infer(obs)
    be = backend(tiny_checkpoint, precision="bf16")
    assert be.runner.opts.autocast_dtype is not None
    bf16 = be.infer(obs)
    assert bf16.dtype == np.float64 and np.isfinite(bf16).all()
    # bf16 has an 8-bit mantissa and 16 DDIM steps amplify early errors (x0 = x / sqrt(alpha_bar) at t = 90)
    assert np.abs(bf16 - fp32).mean() < 0.01 and np.abs(bf16 - fp32).max() < 0.2
