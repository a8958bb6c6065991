"""The action / proprioception normalizer: fitted on training data, stored as JSON with the checkpoint.

Per column (``model_layout``): ``range`` columns map the fitted [min, max] to [-1, 1] (positions, look-at
points, widths), ``identity`` columns are left alone (6D rotations). A column whose fitted range is below
``RANGE_EPS`` is only centred (scale 1), as in Diffusion Policy's ``LinearNormalizer``. Stats are over every
sample and every time step (not per time step). Look-at points must be normalised: DDIM clips the predicted x0
to [-1, 1].
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from hommi.config import ModelConfig
from hommi.representation.model_layout import VectorLayout, action_layout, proprio_layout

RANGE_EPS = 1e-4
FORMAT_VERSION = 1
KEYS = ("action", "proprio")


@dataclass(frozen=True)
class ColumnStats:
    """Fitted statistics of one vector (D columns)."""

    min: np.ndarray
    max: np.ndarray
    kinds: tuple[str, ...]

    def __post_init__(self) -> None:
        d = len(self.kinds)
        if self.min.shape != (d,) or self.max.shape != (d,):
            raise ValueError(f"stats shapes {self.min.shape}/{self.max.shape} do not match {d} columns")
        if not (np.isfinite(self.min).all() and np.isfinite(self.max).all()):
            raise ValueError("normalizer stats must be finite")
        if np.any(self.max < self.min):
            raise ValueError("normalizer stats have max < min")

    def scale_offset(self) -> tuple[np.ndarray, np.ndarray]:
        """``x_norm = x * scale + offset``."""
        rng = self.max - self.min
        is_range = np.array([k == "range" for k in self.kinds])
        wide = rng >= RANGE_EPS
        scale = np.where(is_range & wide, 2.0 / np.where(wide, rng, 1.0), 1.0)
        offset = np.where(is_range & wide, -1.0 - self.min * scale, 0.0)
        offset = np.where(is_range & ~wide, -(self.min + self.max) / 2.0, offset)
        return scale, offset

    @classmethod
    def fit(cls, x: np.ndarray, layout: VectorLayout) -> ColumnStats:
        x = np.asarray(x, dtype=np.float64).reshape(-1, layout.dim)
        if x.shape[0] == 0:
            raise ValueError("cannot fit a normalizer on zero samples")
        kinds = tuple(str(k) for k in layout.kinds())
        lo, hi = x.min(axis=0), x.max(axis=0)
        ident = np.array([k == "identity" for k in kinds])
        return cls(min=np.where(ident, -1.0, lo), max=np.where(ident, 1.0, hi), kinds=kinds)

    def to_json(self) -> dict[str, Any]:
        return {"min": self.min.tolist(), "max": self.max.tolist(), "kinds": list(self.kinds)}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> ColumnStats:
        return cls(
            min=np.asarray(d["min"], dtype=np.float64),
            max=np.asarray(d["max"], dtype=np.float64),
            kinds=tuple(d["kinds"]),
        )


@dataclass(frozen=True)
class NormalizerStats:
    action: ColumnStats
    proprio: ColumnStats

    @classmethod
    def fit(cls, actions: np.ndarray, proprio: np.ndarray, cfg: ModelConfig) -> NormalizerStats:
        """From model-frame training targets (N, T_p, D) and proprioception (N, T_o, P)."""
        return cls(
            action=ColumnStats.fit(actions, action_layout(cfg.action_space)),
            proprio=ColumnStats.fit(proprio, proprio_layout(cfg.proprio_has_head_pose)),
        )

    @classmethod
    def unit(cls, cfg: ModelConfig) -> NormalizerStats:
        """Stats that map [-1, 1] to itself in every column (shape checks, tests; not for training)."""

        def one(lay: VectorLayout) -> ColumnStats:
            return ColumnStats(min=-np.ones(lay.dim), max=np.ones(lay.dim), kinds=tuple(str(k) for k in lay.kinds()))

        return cls(
            action=one(action_layout(cfg.action_space)),
            proprio=one(proprio_layout(cfg.proprio_has_head_pose)),
        )

    @classmethod
    def fit_samples(cls, samples: Mapping[str, np.ndarray], cfg: ModelConfig) -> NormalizerStats:
        """From a collated batch of training samples (``representation.collate``)."""
        return cls.fit(samples["action"], samples["proprio"], cfg)

    def check(self, cfg: ModelConfig) -> None:
        """Raise ``ValueError`` unless the stats fit the config's layouts."""
        for name, stats, lay in (
            ("action", self.action, action_layout(cfg.action_space)),
            ("proprio", self.proprio, proprio_layout(cfg.proprio_has_head_pose)),
        ):
            want = tuple(str(k) for k in lay.kinds())
            if stats.kinds != want:
                raise ValueError(f"normalizer {name}: columns {stats.kinds} do not match the layout {want}")

    def to_json(self) -> dict[str, Any]:
        return {
            "format_version": FORMAT_VERSION,
            "action": self.action.to_json(),
            "proprio": self.proprio.to_json(),
        }

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> NormalizerStats:
        if d.get("format_version") != FORMAT_VERSION:
            raise ValueError(f"normalizer format_version {d.get('format_version')!r}, expected {FORMAT_VERSION}")
        return cls(action=ColumnStats.from_json(d["action"]), proprio=ColumnStats.from_json(d["proprio"]))


class Normalizer(nn.Module):
    """``x * scale + offset`` per column, in float32 whatever the autocast state. The buffers are not part of
    the state dict (the stats travel as JSON)."""

    def __init__(self, stats: NormalizerStats) -> None:
        super().__init__()
        self.stats = stats
        for key in KEYS:
            scale, offset = getattr(stats, key).scale_offset()
            self.register_buffer(f"{key}_scale", torch.tensor(scale, dtype=torch.float32), persistent=False)
            self.register_buffer(f"{key}_offset", torch.tensor(offset, dtype=torch.float32), persistent=False)

    def _so(self, key: str) -> tuple[torch.Tensor, torch.Tensor]:
        if key not in KEYS:
            raise KeyError(f"unknown normalizer key {key!r}; valid: {KEYS}")
        return getattr(self, f"{key}_scale"), getattr(self, f"{key}_offset")

    def normalize(self, x: torch.Tensor, key: str) -> torch.Tensor:
        scale, offset = self._so(key)
        return x.float() * scale + offset

    def unnormalize(self, x: torch.Tensor, key: str) -> torch.Tensor:
        scale, offset = self._so(key)
        return (x.float() - offset) / scale


__all__ = ["RANGE_EPS", "ColumnStats", "Normalizer", "NormalizerStats"]
