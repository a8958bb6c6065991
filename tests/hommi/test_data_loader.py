"""Sampler index math, the action index convention, splits, and train/serve consistency of model inputs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common.geometry import T_to_pose7
from common.pointmap import downsample_nearest
from hommi.config import PolicyConfig, _update, get_config
from hommi.data.episode import DatasetError
from hommi.data.sampler import EpochOrder, SamplerConfig, episode_samples, split_episodes, stride_for
from hommi.data.samples import TrainingSet
from hommi.data.store import Dataset, DatasetWriter
from hommi.data.synthetic import synthetic_episode
from hommi.make_checkpoint import make_random_checkpoint
from hommi.representation.frames import reference_frame
from tests.hommi.held_frames import append_indexed, held_frames

NEXT = SamplerConfig(query_period_s=1 / 60)


def test_stride_comes_from_the_step_rate() -> None:
    assert stride_for(60.0, 50_000_000) == 3
    assert stride_for(20.0, 50_000_000) == 1
    with pytest.raises(DatasetError, match="whole multiple"):
        stride_for(50.0, 50_000_000)


def test_action_convention_next_is_a_t_plus_1() -> None:
    obs, act = episode_samples(100, 300, stride=3, obs_steps=2, action_horizon=32, query_step=1, cfg=NEXT)
    t = 110 - 100  # the sample whose latest observation is step 110
    np.testing.assert_array_equal(obs[t], [107, 110])
    np.testing.assert_array_equal(act[t], 110 + 3 * np.arange(1, 33))  # a_{t+1} .. a_{t+32} at 20 Hz


def test_action_convention_current_is_the_authors() -> None:
    cfg = NEXT.model_copy(update={"action_start": "current"})
    _, act = episode_samples(100, 300, stride=3, obs_steps=2, action_horizon=32, query_step=1, cfg=cfg)
    np.testing.assert_array_equal(act[10], 110 + 3 * np.arange(32))


def test_episode_start_pads_with_the_first_frame_and_the_end_drops_or_pads() -> None:
    obs, act = episode_samples(100, 200, stride=3, obs_steps=2, action_horizon=32, query_step=1, cfg=NEXT)
    np.testing.assert_array_equal(obs[0], [100, 100])
    np.testing.assert_array_equal(obs[2], [100, 102])
    assert act.max() == 199 and act[-1, -1] == 199 and len(act) == (200 - 1 - 96) - 100 + 1
    padded = NEXT.model_copy(update={"pad_end": True})
    _, act_p = episode_samples(100, 200, stride=3, obs_steps=2, action_horizon=32, query_step=1, cfg=padded)
    assert len(act_p) == 100 and act_p[-1].tolist() == [199] * 32


def test_sparse_query_stride() -> None:
    obs, _ = episode_samples(0, 400, stride=3, obs_steps=2, action_horizon=32, query_step=8, cfg=NEXT)
    np.testing.assert_array_equal(obs[:4, -1], [0, 8, 16, 24])
    assert round(SamplerConfig().query_period_s * 60) == 8  # the authors' default


def test_split_is_by_episode_seeded_and_never_empty() -> None:
    tr, va = split_episodes(40, 0.05, 42)
    assert len(va) == 2 and len(tr) == 38 and not set(tr) & set(va)
    assert np.array_equal(va, split_episodes(40, 0.05, 42)[1])
    assert not np.array_equal(va, split_episodes(40, 0.05, 7)[1])
    assert len(split_episodes(3, 0.05, 0)[1]) == 1 and len(split_episodes(1, 0.05, 0)[1]) == 0


def test_epoch_order_is_deterministic_and_sharded() -> None:
    o = EpochOrder(103, 8, seed=3)
    e2 = np.stack(o.batches(2))
    assert np.array_equal(e2, np.stack(o.batches(2))) and np.array_equal(e2[5:], np.stack(o.batches(2, start_batch=5)))
    assert not np.array_equal(e2, np.stack(o.batches(3))) and len(e2) == 12
    r0, r1 = EpochOrder(103, 8, seed=3, rank=0, world_size=2), EpochOrder(103, 8, seed=3, rank=1, world_size=2)
    a, b = np.concatenate(r0.batches(0)), np.concatenate(r1.batches(0))
    assert len(a) == len(b) == 48 and not set(a) & set(b)


# --------------------------------------------------------------------------------------------- representation


def small_cfg(name: str = "tiny") -> PolicyConfig:
    return _update(get_config(name), model={"wrist": {"image_size": 32}, "head": {"image_size": 64, "num_tokens": 8}})


def _episodes() -> list:
    return [synthetic_episode(120, seed=s, wrist_size=32, head_size=64, pointmap_size=128) for s in range(3)]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ds") / "d.zarr"
    with DatasetWriter(path, step_rate_hz=60.0) as w:
        for ep in _episodes():
            w.add_episode(ep)
    return path


@pytest.fixture(scope="module")
def held_datasets(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The same episodes with 20 Hz frames over 60 Hz steps (a robot run's cameras): (one frame stored per
    step, repeating; each frame stored once with the frame index)."""
    root = tmp_path_factory.mktemp("held")
    held = [held_frames(ep) for ep in _episodes()]
    with DatasetWriter(root / "repeated.zarr", step_rate_hz=60.0) as w:
        for ep, _ in held:
            w.add_episode(ep)
    with DatasetWriter(root / "indexed.zarr", step_rate_hz=60.0) as w:
        for ep, shown in held:
            with w.open_episode(ep.meta) as app:
                append_indexed(app, ep, shown, chunk=50)
    return root / "repeated.zarr", root / "indexed.zarr"


def test_samples_are_in_the_latest_left_gripper_frame(dataset: Path) -> None:
    cfg = small_cfg()
    ts = TrainingSet([str(dataset)], cfg.model, NEXT.model_copy(update={"val_ratio": 0.0}))
    i = 40
    s = ts.split.train[i]
    sample = ts.sample(ts.split.train, i)
    ds = Dataset(dataset)
    T_ref = reference_frame(ds.low_dim.T_left[s.obs])
    assert np.array_equal(T_ref, ds.low_dim.T_left[s.obs[-1]])
    # action 0 is the left TCP 3 steps (50 ms) after the latest observation, in that reference frame
    p = np.linalg.inv(T_ref) @ np.r_[ds.low_dim.T_left[s.obs[-1] + 3][:3, 3], 1.0]
    np.testing.assert_allclose(sample["action"][0, 0:3], p[:3], atol=1e-6)
    assert sample["proprio"].shape == (2, 20) and np.allclose(sample["proprio"][-1, :3], 0, atol=1e-6)
    assert sample["rgb/wrist_left"].shape == (2, 32, 32, 3) and sample["rgb/head"].shape == (2, 64, 64, 3)


def test_frame_index_gives_the_training_set_the_same_samples(held_datasets: tuple[Path, Path]) -> None:
    repeated, indexed = held_datasets
    cfg = small_cfg()
    a, b = (TrainingSet([str(p)], cfg.model, NEXT.model_copy(update={"val_ratio": 0.0})) for p in (repeated, indexed))
    assert Dataset(indexed).n_frames("rgb", "head") == 3 * 40 and Dataset(repeated).n_frames("rgb", "head") == 360
    assert len(a.split.train) == len(b.split.train) > 0
    for i in range(0, len(a.split.train), 7):
        sa, sb = a.sample(a.split.train, i), b.sample(b.split.train, i)
        assert sa.keys() == sb.keys()
        for k in sa:
            np.testing.assert_array_equal(sa[k], sb[k], err_msg=f"sample {i}, {k}")


@pytest.mark.parametrize("which", ["per_step", "indexed"])
def test_train_and_serve_build_identical_model_inputs(
    which: str, dataset: Path, held_datasets: tuple[Path, Path], tmp_path: Path
) -> None:
    """One episode through the dataset path and through the policy server backend's path (an
    ObservationWindow as the bridge would send it: model-size images, the 512-like pointmap
    nearest-downsampled to one point per patch) gives identical model inputs; also for a dataset whose
    frames go through the frame index (a robot run's 20 Hz cameras)."""
    from services.policy_server.backends.hommi import make_backend

    dataset = dataset if which == "per_step" else held_datasets[1]

    cfg = small_cfg()
    ts = TrainingSet([str(dataset)], cfg.model, NEXT.model_copy(update={"val_ratio": 0.0}))
    ckpt = tmp_path / "ckpt"
    make_random_checkpoint(cfg, ckpt, seed=0)
    backend = make_backend({"checkpoint": str(ckpt), "seed": 0})
    ds = Dataset(dataset)
    g = cfg.model.head.grid
    from hommi.representation.model_inputs import OdomObservation
    from hommi.synthetic import window_from_odom

    for i in (0, 1, 57, len(ts.split.train) - 1):
        s = ts.split.train[i]
        train_inputs = ts.sample(ts.split.train, i)
        obs = OdomObservation(
            rgb={c: ds.frames("rgb", c, s.obs) for c in cfg.model.cameras},
            T_odom_left=ds.low_dim.T_left[s.obs],
            T_odom_right=ds.low_dim.T_right[s.obs],
            T_odom_head=ds.low_dim.T_head_camera[s.obs],  # head link pose: unused by look_at models
            widths=ds.low_dim.widths[s.obs],
            pointmaps={"head": np.stack([downsample_nearest(ds.frame("pointmap", "head", j), (g, g)) for j in s.obs])},
            T_odom_camera={"head": ds.low_dim.T_head_camera[s.obs]},
        )
        window = window_from_odom(obs, dt_ns=cfg.model.obs_dt_ns)
        np.testing.assert_allclose(T_to_pose7(obs.T_odom_left), window.ee_left)
        _, serve_inputs = backend.model_inputs(window)
        assert set(serve_inputs) == set(train_inputs) - {"action"}
        for k, v in serve_inputs.items():
            if k in {"head_points", "proprio"}:  # pose7 on the wire: float64 quaternion round trip
                np.testing.assert_allclose(v, train_inputs[k], atol=1e-6, err_msg=k)
            else:
                np.testing.assert_array_equal(v, train_inputs[k], err_msg=k)
        assert train_inputs["head_keep"].any()


def test_normaliser_is_fitted_on_the_training_split_only(dataset: Path) -> None:
    cfg = small_cfg()
    ts = TrainingSet([str(dataset)], cfg.model, NEXT.model_copy(update={"val_ratio": 0.34}))
    assert len(ts.split.val_episodes[0]) == 1
    a_train, _ = ts.low_dim_arrays(ts.split.train)
    a_all, _ = TrainingSet([str(dataset)], cfg.model, NEXT.model_copy(update={"val_ratio": 0.0})).low_dim_arrays(
        TrainingSet([str(dataset)], cfg.model, NEXT.model_copy(update={"val_ratio": 0.0})).split.train
    )
    assert a_train.shape[0] < a_all.shape[0]


def test_missing_camera_or_labels_are_named(dataset: Path, tmp_path: Path) -> None:
    path = tmp_path / "nolook.zarr"
    ep = synthetic_episode(110, seed=0, wrist_size=32, head_size=64)
    ep.steps.look_at = None
    with DatasetWriter(path, step_rate_hz=60.0) as w:
        w.add_episode(ep)
    with pytest.raises(DatasetError, match="no look_at labels"):
        TrainingSet([str(path)], small_cfg().model, NEXT)
    grippers_only = small_cfg("tiny_wrist_only")
    assert len(TrainingSet([str(path)], grippers_only.model, NEXT).split.train) > 0


def test_the_data_path_imports_without_torch() -> None:
    """Ingest tools and loader workers use hommi.data without torch."""
    import subprocess
    import sys

    code = "import sys, hommi.data.store, hommi.data.samples, hommi.data.synthetic; sys.exit('torch' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0
