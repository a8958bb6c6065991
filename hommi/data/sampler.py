"""Sequence sampling: which stored steps make one training sample (numpy; no torch).

For a query step t of an episode [start, end) and the stride k = dataset step rate / policy rate (60 Hz data
for a 20 Hz policy: k = 3; robot runs at 20 Hz: k = 1):

- observations: steps ``t - (T_o - 1 - j) k`` for j = 0..T_o-1 (oldest first), each clamped to ``start``
  (padding with the first frame at an episode start, as UMI / the authors do);
- actions: ``action_start = "next"`` (default): ``t + (i + 1) k`` for i = 0..T_p-1, i.e. a_{t+1} .. a_{t+T_p}
  as in the paper (``A_t = {a_{t+1}, ..., a_{t+T_p}}``) and on the wire (``ActionChunk``: actions[i] is due at
  ``anchor + (i + 1) dt``); ``"current"``: ``t + i k``, the authors' sampler (their chunk starts at a_t, so
  their first action repeats the current pose);
- queries: t = start, start + q, ... with q = ``round(query_period_s * step rate)`` steps (the authors' sparse
  query stride: 8 steps at 60 Hz = 0.133 s); ``pad_end = False`` (the authors' ``action_padding: false``) drops
  queries whose last action lies past the episode; ``True`` clamps those actions to the last step.

The train / validation split is by episode: ``val_ratio`` of the episodes (at least one when there are two
or more, never all), chosen by a seeded RNG (the authors: 5 %, seed 42).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from hommi.data.episode import DatasetError


class SamplerConfig(BaseModel):
    """How samples are cut from episodes (see the module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    action_start: Literal["next", "current"] = Field(
        default="next", description="'next': actions a_{t+1}..a_{t+T_p} (paper, wire); 'current': a_t.. (authors)"
    )
    query_period_s: float = Field(
        default=8 / 60,
        gt=0,
        description="spacing of query steps (s); the authors' sparse_query_frequency_down_sample_steps 8 at 60 Hz. "
        "Use 1 / step rate for every step.",
    )
    pad_end: bool = Field(default=False, description="keep queries near the end, repeating the last action")
    val_ratio: float = Field(default=0.05, ge=0, lt=1, description="fraction of episodes held out")
    seed: int = Field(default=42, description="seed of the episode split")


@dataclass(frozen=True)
class SampleIndex:
    """One sample: which dataset, episode, and the stored step indices of its observations and actions."""

    dataset: int
    episode: int
    obs: np.ndarray  # (T_o,) int64 global step indices
    actions: np.ndarray  # (T_p,) int64


def stride_for(step_rate_hz: float, policy_dt_ns: int) -> int:
    """Dataset steps per policy step; the ratio must be a whole number."""
    ratio = step_rate_hz * policy_dt_ns * 1e-9
    k = round(ratio)
    if k < 1 or abs(ratio - k) > 1e-6:
        raise DatasetError(
            f"the dataset's step rate {step_rate_hz} Hz is not a whole multiple of the policy rate "
            f"{1e9 / policy_dt_ns:.3f} Hz"
        )
    return k


def split_episodes(n_episodes: int, val_ratio: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train episode indices, val episode indices), sorted."""
    n_val = 0
    if n_episodes >= 2 and val_ratio > 0:
        n_val = min(max(1, round(n_episodes * val_ratio)), n_episodes - 1)
    rng = np.random.default_rng(seed)
    val = np.sort(rng.choice(n_episodes, size=n_val, replace=False)) if n_val else np.zeros(0, dtype=np.int64)
    train = np.setdiff1d(np.arange(n_episodes), val)
    return train.astype(np.int64), val.astype(np.int64)


def episode_samples(
    start: int,
    end: int,
    *,
    stride: int,
    obs_steps: int,
    action_horizon: int,
    query_step: int,
    cfg: SamplerConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """(obs indices (S, T_o), action indices (S, T_p)) of one episode [start, end)."""
    first = 1 if cfg.action_start == "next" else 0
    offsets_a = (np.arange(action_horizon) + first) * stride
    offsets_o = (np.arange(obs_steps) - (obs_steps - 1)) * stride
    t = np.arange(start, end, query_step, dtype=np.int64)
    if not cfg.pad_end:
        t = t[t + offsets_a[-1] <= end - 1]
    obs = np.maximum(t[:, None] + offsets_o[None, :], start)
    act = np.minimum(t[:, None] + offsets_a[None, :], end - 1)
    return obs, act


class SampleTable:
    """Every sample of a set of datasets and episodes, as flat index arrays (cheap to pickle to workers)."""

    def __init__(self) -> None:
        self.dataset: list[np.ndarray] = []
        self.episode: list[np.ndarray] = []
        self.obs: list[np.ndarray] = []
        self.actions: list[np.ndarray] = []

    def add(self, dataset: int, episode: int, obs: np.ndarray, actions: np.ndarray) -> None:
        n = obs.shape[0]
        self.dataset.append(np.full(n, dataset, dtype=np.int64))
        self.episode.append(np.full(n, episode, dtype=np.int64))
        self.obs.append(obs)
        self.actions.append(actions)

    def freeze(self, obs_steps: int, action_horizon: int) -> FrozenSampleTable:
        def cat(parts: Sequence[np.ndarray], shape: tuple[int, ...]) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(shape, dtype=np.int64)

        return FrozenSampleTable(
            dataset=cat(self.dataset, (0,)),
            episode=cat(self.episode, (0,)),
            obs=cat(self.obs, (0, obs_steps)),
            actions=cat(self.actions, (0, action_horizon)),
        )


@dataclass(frozen=True)
class FrozenSampleTable:
    dataset: np.ndarray
    episode: np.ndarray
    obs: np.ndarray
    actions: np.ndarray

    def __len__(self) -> int:
        return int(self.dataset.shape[0])

    def __getitem__(self, i: int) -> SampleIndex:
        return SampleIndex(int(self.dataset[i]), int(self.episode[i]), self.obs[i], self.actions[i])


class EpochOrder:
    """The sample order of every epoch: a permutation seeded by (seed, epoch), cut into this rank's share.

    Deterministic and stateless, so a resumed run continues at (epoch, batch) exactly. With ``world_size``
    ranks each gets every ``world_size``-th item of the permutation (``DistributedSampler``'s scheme) and the
    tail that does not fill a whole global batch is dropped, so every rank runs the same number of steps.
    """

    def __init__(self, n: int, batch_size: int, *, seed: int, rank: int = 0, world_size: int = 1) -> None:
        if n < batch_size * world_size:
            raise DatasetError(
                f"{n} training samples are fewer than one global batch ({batch_size} x {world_size} ranks)"
            )
        self.n, self.batch_size, self.seed, self.rank, self.world_size = n, batch_size, seed, rank, world_size

    @property
    def batches_per_epoch(self) -> int:
        return self.n // (self.batch_size * self.world_size)

    def batches(self, epoch: int, start_batch: int = 0) -> list[np.ndarray]:
        perm = np.random.default_rng([self.seed, epoch]).permutation(self.n)
        used = self.batches_per_epoch * self.batch_size * self.world_size
        mine = perm[:used][self.rank :: self.world_size]
        return [
            mine[b * self.batch_size : (b + 1) * self.batch_size] for b in range(start_batch, self.batches_per_epoch)
        ]


__all__ = [
    "EpochOrder",
    "FrozenSampleTable",
    "SampleIndex",
    "SampleTable",
    "SamplerConfig",
    "episode_samples",
    "split_episodes",
    "stride_for",
]
