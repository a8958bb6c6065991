"""What the HoMMI backend needs from an ``ObservationWindow`` (``obs_spec``) and the checks against it.

Every problem becomes a ``PolicyError`` that names the offending input and what was expected; all problems of
a window are reported together.
"""

from __future__ import annotations

import numpy as np

from common.errors import PolicyError, options
from common.schemas import ObservationWindow
from hommi.config import ModelConfig


def obs_spec(cfg: ModelConfig) -> dict[str, tuple[int, ...]]:
    """Per-step shapes the bridge must send: ``rgb/<camera>`` (S, S, 3) uint8 for every camera the model
    reads, and for ``points3d`` the head pointmap ``pointmap/<head>`` (g, g, 3) float32 in the camera frame,
    nearest-downsampled to one point per 16x16 patch (``common.pointmap.downsample_nearest``; with its pose in
    ``T_odom_camera``)."""
    spec: dict[str, tuple[int, ...]] = {}
    for cam in cfg.cameras:
        s = cfg.image_size(cam)
        spec[f"rgb/{cam}"] = (s, s, 3)
    if cfg.head.mode == "points3d":
        g = cfg.head.grid
        spec[f"pointmap/{cfg.head.camera}"] = (g, g, 3)
    return spec


def validate_window(obs: ObservationWindow, cfg: ModelConfig, *, obs_dt_tolerance: float = 0.5) -> None:
    """Raise ``PolicyError`` listing every way ``obs`` does not fit ``cfg``.

    ``obs_dt_tolerance``: allowed relative deviation of the step spacing from ``cfg.obs_dt_ns``.
    """
    problems: list[str] = []
    t = obs.steps
    if t != cfg.obs_steps:
        problems.append(f"steps: expected {cfg.obs_steps} observation steps, got {t}")
    elif t > 1:
        dts = np.diff(obs.timestamps_ns).astype(np.float64)
        bad = np.abs(dts - cfg.obs_dt_ns) > obs_dt_tolerance * cfg.obs_dt_ns
        if np.any(bad):
            problems.append(
                f"timestamps_ns: step spacing {dts.tolist()} ns deviates from {cfg.obs_dt_ns} ns "
                f"by more than {obs_dt_tolerance:.0%}"
            )
    spec = obs_spec(cfg)
    for name, shape in spec.items():
        kind, cam = name.split("/", 1)
        group = obs.rgb if kind == "rgb" else obs.pointmaps
        dtype = np.uint8 if kind == "rgb" else np.float32
        if cam not in group:
            have = options(group) if group else "none"
            problems.append(f"{name}: missing (the window has {kind} for: {have})")
            continue
        a = group[cam]
        if a.shape[1:] != shape or a.dtype != dtype:
            problems.append(f"{name}: expected per-step {shape} {np.dtype(dtype)}, got {a.shape[1:]} {a.dtype}")
        if kind == "pointmap" and cam not in obs.T_odom_camera:
            problems.append(f"T_odom_camera.{cam}: missing (needed to place the pointmap)")
    if problems:
        raise PolicyError("observation window does not fit the HoMMI backend: " + "; ".join(problems))


__all__ = ["obs_spec", "validate_window"]
