"""Dataset steps -> the policy's training samples, through the same representation code the server runs.

``observation_at(ds, obs_idx, cfg)`` builds the ``OdomObservation`` the bridge would have sent for those steps
(images at the model's sizes, the head pointmap nearest-downsampled to one point per patch with
``common.pointmap.downsample_nearest``, exactly as the bridge does); ``make_training_sample`` of
``hommi.representation.model_inputs`` then gives the model inputs. ``TrainingSet`` combines datasets, splits
episodes into train / validation and fits the normaliser on the training samples (numpy; no torch).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from common.pointmap import downsample_nearest
from hommi.config import ModelConfig
from hommi.data.conventions import head_from_camera
from hommi.data.episode import DatasetError
from hommi.data.sampler import (
    FrozenSampleTable,
    SampleIndex,
    SamplerConfig,
    SampleTable,
    episode_samples,
    split_episodes,
    stride_for,
)
from hommi.data.store import Dataset
from hommi.representation.frames import odom_to_ref, reference_frame
from hommi.representation.model_inputs import (
    OdomActions,
    OdomObservation,
    actions_to_model,
    make_training_sample,
    proprio_vector,
)


def fit_image(img: np.ndarray, size: int) -> np.ndarray:
    """A stored frame at the model's square size (INTER_AREA when shrinking, linear when enlarging)."""
    if img.shape[0] == size and img.shape[1] == size:
        return img
    interp = cv2.INTER_AREA if img.shape[0] > size else cv2.INTER_LINEAR
    return cv2.resize(img, (size, size), interpolation=interp)


def check_dataset_for(ds: Dataset, cfg: ModelConfig) -> None:
    """Raise ``DatasetError`` unless the dataset has what the model reads."""
    missing = [c for c in cfg.cameras if c not in ds.cameras]
    if missing:
        raise DatasetError(f"dataset {str(ds.path)!r} lacks the cameras {missing} the model reads (has {ds.cameras})")
    if cfg.head.mode == "points3d" and cfg.head.camera not in ds.pointmap_cameras:
        raise DatasetError(f"dataset {str(ds.path)!r} has no pointmap for camera {cfg.head.camera!r}")
    if cfg.action_space == "look_at" and ds.low_dim.look_at is None:
        raise DatasetError(f"dataset {str(ds.path)!r} has no look_at labels; the model predicts look-at points")


def _head_link(ds: Dataset, idx: np.ndarray) -> np.ndarray:
    ld = ds.low_dim
    return ld.T_head[idx] if ld.T_head is not None else head_from_camera(ld.T_head_camera[idx])


def observation_at(ds: Dataset, obs_idx: np.ndarray, cfg: ModelConfig) -> OdomObservation:
    """The observation window of the given stored steps (oldest first)."""
    ld = ds.low_dim
    idx = np.asarray(obs_idx, dtype=np.int64)
    rgb = {
        cam: np.stack([fit_image(ds.frame("rgb", cam, int(i)), cfg.image_size(cam)) for i in idx])
        for cam in cfg.cameras
    }
    pointmaps: dict[str, np.ndarray] = {}
    cams: dict[str, np.ndarray] = {}
    head = cfg.head.camera
    if cfg.head.mode != "none":
        cams[head] = ld.T_head_camera[idx]
    if cfg.head.mode == "points3d":
        g = cfg.head.grid
        pointmaps[head] = np.stack(
            [downsample_nearest(ds.frame("pointmap", head, int(i)), (g, g)) for i in idx]
        ).astype(np.float32)
    return OdomObservation(
        rgb=rgb,
        T_odom_left=ld.T_left[idx],
        T_odom_right=ld.T_right[idx],
        T_odom_head=_head_link(ds, idx),
        widths=ld.widths[idx],
        pointmaps=pointmaps,
        T_odom_camera=cams,
    )


def actions_at(ds: Dataset, act_idx: np.ndarray, cfg: ModelConfig) -> OdomActions:
    ld = ds.low_dim
    idx = np.asarray(act_idx, dtype=np.int64)
    return OdomActions(
        T_left=ld.T_left[idx],
        T_right=ld.T_right[idx],
        widths=ld.widths[idx],
        look_at=None if ld.look_at is None else ld.look_at[idx],
        T_head=_head_link(ds, idx) if cfg.action_space == "head_pose" else None,
    )


def low_dim_vectors(ds: Dataset, s: SampleIndex, cfg: ModelConfig) -> tuple[np.ndarray, np.ndarray]:
    """(action (T_p, D), proprio (T_o, P)) of a sample without reading any frame (normaliser fitting)."""
    ld = ds.low_dim
    o = np.asarray(s.obs)
    obs = OdomObservation(
        rgb={}, T_odom_left=ld.T_left[o], T_odom_right=ld.T_right[o], T_odom_head=_head_link(ds, o), widths=ld.widths[o]
    )
    T_ref = reference_frame(obs.T_odom_left)
    return actions_to_model(actions_at(ds, s.actions, cfg), T_ref, cfg), proprio_vector(obs, odom_to_ref(T_ref), cfg)


@dataclass(frozen=True)
class Split:
    train: FrozenSampleTable
    val: FrozenSampleTable
    val_episodes: list[list[str]]  # per dataset, names of the held-out episodes


class TrainingSet:
    """Datasets + the model config + the sampler config -> sample tables and samples."""

    def __init__(self, paths: Sequence[str], cfg: ModelConfig, sampler: SamplerConfig) -> None:
        if not paths:
            raise DatasetError("no dataset given")
        self.cfg = cfg
        self.sampler = sampler
        self.datasets = [Dataset(p) for p in paths]
        for ds in self.datasets:
            check_dataset_for(ds, cfg)
        self.split = self._split()

    def _split(self) -> Split:
        train, val = SampleTable(), SampleTable()
        val_names: list[list[str]] = []
        for d, ds in enumerate(self.datasets):
            stride = stride_for(ds.step_rate_hz, self.cfg.dt_ns)
            if stride_for(ds.step_rate_hz, self.cfg.obs_dt_ns) != stride:
                raise DatasetError("obs_dt_ns and dt_ns differ; the sampler needs one stride")
            q = max(1, round(self.sampler.query_period_s * ds.step_rate_hz))
            tr, va = split_episodes(ds.n_episodes, self.sampler.val_ratio, self.sampler.seed + d)
            val_names.append([ds.episodes[e].meta.name for e in va])
            for table, eps in ((train, tr), (val, va)):
                for e in eps:
                    info = ds.episodes[int(e)]
                    obs, act = episode_samples(
                        info.start,
                        info.end,
                        stride=stride,
                        obs_steps=self.cfg.obs_steps,
                        action_horizon=self.cfg.action_horizon,
                        query_step=q,
                        cfg=self.sampler,
                    )
                    table.add(d, int(e), obs, act)
        t_o, t_p = self.cfg.obs_steps, self.cfg.action_horizon
        return Split(train.freeze(t_o, t_p), val.freeze(t_o, t_p), val_names)

    def sample(self, table: FrozenSampleTable, i: int) -> dict[str, np.ndarray]:
        s = table[i]
        ds = self.datasets[s.dataset]
        return make_training_sample(observation_at(ds, s.obs, self.cfg), actions_at(ds, s.actions, self.cfg), self.cfg)

    def low_dim_arrays(self, table: FrozenSampleTable) -> tuple[np.ndarray, np.ndarray]:
        """(actions (S, T_p, D), proprio (S, T_o, P)) of every sample in the table."""
        if len(table) == 0:
            raise DatasetError("no training samples: the episodes are shorter than the action horizon")
        pairs = [low_dim_vectors(self.datasets[table[i].dataset], table[i], self.cfg) for i in range(len(table))]
        return np.stack([a for a, _ in pairs]), np.stack([p for _, p in pairs])


__all__ = [
    "Split",
    "TrainingSet",
    "actions_at",
    "check_dataset_for",
    "fit_image",
    "low_dim_vectors",
    "observation_at",
]
