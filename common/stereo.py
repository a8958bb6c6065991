"""Stereo depth on a rectified pair: one small matcher interface, a registry, and OpenCV SGBM (the CPU default).

A rectified pair has identical pinhole intrinsics and parallel optical axes, the right camera ``baseline_m``
along the left camera's +x; then ``Z = fx * baseline / disparity`` in the left camera's optical frame. Pixels
without a confident match (occlusions, the left border the search range cannot cover, texture-less areas) and
depths outside ``[min_depth_m, max_depth_m]`` are 0 ("no measurement", ``common.schemas``).

Matchers (``StereoMatcher``) are named in config: ``sgbm`` (here, CPU) or a plug-in, e.g. a learned model on a
GPU like the paper's FoundationStereo. A plug-in is either registered under a name (``register_matcher``) or
named as ``"package.module:factory"`` and imported on first use, so this module never imports torch.
The sim (``services.sim``) and the camera driver (``services.drivers.cameras``) both build their matcher here.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal, Protocol, runtime_checkable

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from common.errors import ConfigError, options


@dataclass(frozen=True)
class RectifiedPair:
    """Geometry of a rectified pair at the resolution the matcher sees (pixels, metres)."""

    width: int
    height: int
    fx: float
    baseline_m: float

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0 or self.fx <= 0 or self.baseline_m <= 0:
            raise ValueError(
                f"rectified pair needs positive size, fx and baseline, got {self.width}x{self.height}, "
                f"fx={self.fx}, baseline_m={self.baseline_m}"
            )


@runtime_checkable
class StereoMatcher(Protocol):
    """Rectified left/right images (H, W, 3) uint8 RGB in, disparity (H, W) float32 pixels out (<= 0: no match)."""

    name: str

    def disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray: ...


#: A factory builds a matcher for one pair geometry from its ``options`` mapping (validated by the factory).
MatcherFactory = Callable[[RectifiedPair, dict[str, Any]], StereoMatcher]


class SgbmOptions(BaseModel):
    """OpenCV semi-global block matching (``cv2.StereoSGBM``)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    num_disparities: int = Field(default=96, ge=16, le=512, description="disparity search range (multiple of 16)")
    block_size: int = Field(default=5, ge=1, le=21, description="matched block size (odd)")
    uniqueness_ratio: int = Field(default=10, ge=0, le=100, description="margin (%) the best match must win by")
    speckle_window: int = Field(default=100, ge=0, description="max speckle region size (px) to invalidate")
    speckle_range: int = Field(default=2, ge=0, description="max disparity variation inside a speckle region")
    disp12_max_diff: int = Field(default=1, ge=-1, description="left-right consistency (px); -1 = off")
    mode: Literal["sgbm", "sgbm_3way", "hh"] = Field(default="sgbm_3way", description="OpenCV SGBM mode")

    @field_validator("num_disparities")
    @classmethod
    def _mult16(cls, v: int) -> int:
        if v % 16:
            raise ValueError(f"num_disparities must be a multiple of 16, got {v}")
        return v

    @field_validator("block_size")
    @classmethod
    def _odd(cls, v: int) -> int:
        if v % 2 == 0:
            raise ValueError(f"block_size must be odd, got {v}")
        return v


_SGBM_MODES = {
    "sgbm": cv2.STEREO_SGBM_MODE_SGBM,
    "sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    "hh": cv2.STEREO_SGBM_MODE_HH,
}


class SgbmMatcher:
    """``cv2.StereoSGBM`` on the grey images; disparity in pixels with 1/16 px resolution."""

    name = "sgbm"

    def __init__(self, opts: SgbmOptions | None = None) -> None:
        self.opts = opts or SgbmOptions()
        o = self.opts
        bs = o.block_size
        self._sgbm = cv2.StereoSGBM_create(  # type: ignore[attr-defined]
            minDisparity=0,
            numDisparities=o.num_disparities,
            blockSize=bs,
            P1=8 * bs * bs,
            P2=32 * bs * bs,
            disp12MaxDiff=o.disp12_max_diff,
            uniquenessRatio=o.uniqueness_ratio,
            speckleWindowSize=o.speckle_window,
            speckleRange=o.speckle_range,
            mode=_SGBM_MODES[o.mode],
        )

    @property
    def max_disparity(self) -> int:
        return self.opts.num_disparities - 1

    def disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        if left.shape != right.shape or left.ndim != 3 or left.dtype != np.uint8:
            raise ValueError(f"stereo pair must be two equal (H, W, 3) uint8 images, got {left.shape}, {right.shape}")
        gl = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
        gr = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
        return self._sgbm.compute(gl, gr).astype(np.float32) / 16.0


def _make_sgbm(pair: RectifiedPair, opts: dict[str, Any]) -> StereoMatcher:
    return SgbmMatcher(SgbmOptions.model_validate(opts))


#: name -> factory, or "module:factory" imported on first use (keeps torch out of this module)
_REGISTRY: dict[str, MatcherFactory | str] = {
    "sgbm": _make_sgbm,
    "torchscript": "common.stereo_torch:make_torchscript_matcher",
}


def register_matcher(name: str, factory: MatcherFactory) -> None:
    """Make a matcher selectable by ``name`` in config (plug-ins call this on import)."""
    if name in _REGISTRY and _REGISTRY[name] is not factory:
        raise ConfigError(f"stereo matcher {name!r} is already registered")
    _REGISTRY[name] = factory


def matcher_names() -> list[str]:
    return sorted(_REGISTRY)


def make_matcher(name: str, pair: RectifiedPair, opts: dict[str, Any] | None = None) -> StereoMatcher:
    """The matcher ``name`` (registered, or ``"module:factory"``) for ``pair``; errors list the valid names."""
    factory = _REGISTRY.get(name)
    if factory is None and ":" not in name:
        raise ConfigError(f"unknown stereo matcher {name!r}; valid: {options(_REGISTRY)} or a plug-in 'module:factory'")
    if factory is None or isinstance(factory, str):
        target = factory or name
        module, _, attr = target.partition(":")
        try:
            factory = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as e:
            raise ConfigError(f"stereo matcher plug-in {target!r} cannot be loaded: {e}") from e
    assert not isinstance(factory, str)
    try:
        m = factory(pair, dict(opts or {}))
    except ValidationError as e:
        raise ConfigError(f"stereo matcher {name!r}: invalid options: {e}") from e
    if not isinstance(m, StereoMatcher):
        raise ConfigError(f"stereo matcher {name!r} does not implement StereoMatcher (name, disparity)")
    return m


def disparity_to_depth(
    disp: np.ndarray, fx: float, baseline_m: float, min_depth_m: float = 0.0, max_depth_m: float = np.inf
) -> np.ndarray:
    """Metric z-depth (float32, 0 = none) from disparity in pixels; non-positive or non-finite disparity is 0."""
    out = np.zeros(disp.shape, dtype=np.float32)
    ok = np.isfinite(disp) & (disp > 0.5)
    out[ok] = (fx * baseline_m / disp[ok]).astype(np.float32)
    out[(out < min_depth_m) | (out > max_depth_m)] = 0.0
    return out


class StereoDepth:
    """A matcher plus the pair geometry and valid depth range: ``depth(left, right)`` in metres."""

    def __init__(
        self,
        fx: float,
        baseline_m: float,
        *,
        matcher: StereoMatcher | None = None,
        num_disparities: int = 96,
        block_size: int = 5,
        min_depth_m: float = 0.0,
        max_depth_m: float = np.inf,
    ) -> None:
        if fx <= 0 or baseline_m <= 0:
            raise ValueError(f"fx ({fx}) and baseline_m ({baseline_m}) must be > 0")
        if not 0 <= min_depth_m < max_depth_m:
            raise ValueError(f"need 0 <= min_depth_m < max_depth_m, got {min_depth_m}, {max_depth_m}")
        self.fx = float(fx)
        self.baseline_m = float(baseline_m)
        self.min_depth_m = float(min_depth_m)
        self.max_depth_m = float(max_depth_m)
        self.matcher: StereoMatcher = matcher or SgbmMatcher(
            SgbmOptions(num_disparities=num_disparities, block_size=block_size)
        )

    @property
    def closest_measurable_m(self) -> float | None:
        """Closest depth an SGBM search range can reach (largest disparity searched); None for other matchers."""
        if isinstance(self.matcher, SgbmMatcher):
            return self.fx * self.baseline_m / self.matcher.max_disparity
        return None

    def disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        return self.matcher.disparity(left, right)

    def depth(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        d = self.matcher.disparity(left, right)
        if d.shape != left.shape[:2]:
            raise ValueError(f"matcher {self.matcher.name!r} returned disparity {d.shape} for images {left.shape}")
        return disparity_to_depth(d, self.fx, self.baseline_m, self.min_depth_m, self.max_depth_m)
