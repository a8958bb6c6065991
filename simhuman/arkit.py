"""What a phone adds to the truth: ARKit tracking error on its poses, its own wall clock, and its own frame times.

- **Tracking error** (paper, appendix "iPhone-ARKit tracking error": within 5.0 mm / 0.8 deg of motion capture on
  average). ARKit's visual-inertial odometry is smooth from frame to frame and drifts slowly, and the shared
  world frame of a collaborative session is aligned per phone with its own small error, so the error is modelled
  per device as a slowly varying world-frame offset (an Ornstein-Uhlenbeck process, ``drift_time_constant_s``,
  low-passed once more, ``smoothing_s``) in position and in orientation, scaled so that its **mean magnitude**
  is the paper's 5 mm and 0.8 deg, plus a small white jitter. (White 5 mm noise per frame would instead add
  0.4 m/s of fake velocity at 60 Hz.)
- **Clocks**: each phone stamps with its own wall clock (notes-data.md section 1), ``offset_s`` from the truth
  (the ingest estimates and corrects the offsets between phones from their shared motion); each phone starts
  recording ``start_delay_s`` after the initiating one (the record message travels over MultipeerConnectivity).
- **Frame times**: ARFrames arrive at a nominal 60 Hz with a small jitter (``frame_jitter_s``); the simulation
  captures at its physics steps, so a frame's true time is the step nearest to it (1-2 ms granularity).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

#: Mean norm of a 3D isotropic Gaussian vector with unit per-axis standard deviation: 2 sqrt(2 / pi).
MEAN_NORM_3D = 2.0 * np.sqrt(2.0 / np.pi)


class TrackingError(BaseModel):
    """ARKit pose error of one phone (the same model for all three)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    mean_position_error_m: float = Field(default=0.005, ge=0, le=0.1, description="mean |position error| (m)")
    mean_rotation_error_deg: float = Field(default=0.8, ge=0, le=10, description="mean rotation error (deg)")
    drift_time_constant_s: float = Field(default=2.0, gt=0, le=60, description="how slowly the error changes")
    smoothing_s: float = Field(
        default=0.3, gt=0, le=10, description="the drift is low-passed with this time constant (VIO is smooth)"
    )
    jitter_position_m: float = Field(default=0.00005, ge=0, le=0.01, description="white noise per frame, per axis")
    jitter_rotation_deg: float = Field(default=0.01, ge=0, le=1, description="white noise per frame, per axis")


class ClockModel(BaseModel):
    """How the phones' clocks and recording starts differ."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    offset_std_s: float = Field(default=0.02, ge=0, le=0.5, description="wall-clock offset spread per phone")
    max_offset_s: float = Field(default=0.06, ge=0, le=1.0, description="offsets clipped to +-this")
    max_start_delay_s: float = Field(default=0.15, ge=0, le=2.0, description="recording start after the first")
    frame_rate_hz: float = Field(default=60.0, gt=1, le=240, description="ARFrame rate")
    frame_jitter_s: float = Field(default=0.0005, ge=0, le=0.005, description="ARFrame time jitter (std)")


class DeviceClock(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    offset_s: float
    start_delay_s: float


def draw_clocks(rng: np.random.Generator, sides: tuple[str, ...], model: ClockModel) -> dict[str, DeviceClock]:
    """Per phone: a clock offset and a start delay (the earliest phone starts at 0)."""
    delays = rng.uniform(0.0, model.max_start_delay_s, len(sides))
    delays -= delays.min()
    offs = np.clip(rng.normal(0.0, model.offset_std_s, len(sides)), -model.max_offset_s, model.max_offset_s)
    return {
        s: DeviceClock(offset_s=float(o), start_delay_s=float(d)) for s, o, d in zip(sides, offs, delays, strict=True)
    }


def frame_times(rng: np.random.Generator, start_s: float, end_s: float, model: ClockModel, step_s: float) -> np.ndarray:
    """True capture times of a phone's ARFrames in [start_s, end_s): nominal rate plus jitter, snapped to the
    simulation's step grid, strictly increasing."""
    n = int(np.floor((end_s - start_s) * model.frame_rate_hz))
    t = start_s + np.arange(n) / model.frame_rate_hz + rng.normal(0.0, model.frame_jitter_s, n)
    k = np.round(t / step_s).astype(np.int64)
    k = np.maximum.accumulate(k)
    keep = np.concatenate([[True], np.diff(k) > 0])
    return k[keep] * step_s


def ou_process(rng: np.random.Generator, t: np.ndarray, sigma: float, tau: float) -> np.ndarray:
    """(n, 3) stationary Ornstein-Uhlenbeck samples (per-axis std ``sigma``, time constant ``tau``) at times t."""
    out = np.empty((t.size, 3))
    if t.size == 0:
        return out
    out[0] = rng.normal(0.0, sigma, 3)
    for i in range(1, t.size):
        a = np.exp(-(t[i] - t[i - 1]) / tau)
        out[i] = a * out[i - 1] + np.sqrt(max(0.0, 1.0 - a * a)) * sigma * rng.normal(0.0, 1.0, 3)
    return out


def rotvec_to_mat(v: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from rotation vectors (..., 3) (Rodrigues)."""
    v = np.asarray(v, dtype=np.float64)
    th = np.linalg.norm(v, axis=-1, keepdims=True)
    k = np.divide(v, th, out=np.zeros_like(v), where=th > 1e-12)
    K = np.zeros((*v.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -k[..., 2], k[..., 1], -k[..., 0]
    K[..., 1, 0], K[..., 2, 0], K[..., 2, 1] = k[..., 2], -k[..., 1], k[..., 0]
    s, c = np.sin(th)[..., None], np.cos(th)[..., None]
    return np.eye(3) + s * K + (1.0 - c) * (K @ K)


def smooth_drift(rng: np.random.Generator, t: np.ndarray, sigma: float, tau: float, tau_smooth: float) -> np.ndarray:
    """(n, 3) a stationary OU process (time constant ``tau``) low-passed once more (``tau_smooth``), scaled so its
    stationary per-axis std is ``sigma`` (the low-pass keeps tau / (tau + tau_smooth) of the OU's variance)."""
    x = ou_process(rng, t, sigma * np.sqrt((tau + tau_smooth) / tau), tau)
    y = np.empty_like(x)
    if t.size:
        y[0] = x[0] * np.sqrt(tau / (tau + tau_smooth))  # about the filter's stationary spread
    for i in range(1, t.size):
        a = 1.0 - np.exp(-(t[i] - t[i - 1]) / tau_smooth)
        y[i] = y[i - 1] + a * (x[i] - y[i - 1])
    return y


def tracking_error(rng: np.random.Generator, t: np.ndarray, err: TrackingError) -> tuple[np.ndarray, np.ndarray]:
    """(position error (n, 3) m, rotation error (n, 3) rotation vectors, rad) of one phone at its frame times."""
    sp = err.mean_position_error_m / MEAN_NORM_3D
    sr = np.deg2rad(err.mean_rotation_error_deg) / MEAN_NORM_3D
    tau, ts = err.drift_time_constant_s, err.smoothing_s
    dp = smooth_drift(rng, t, sp, tau, ts) + rng.normal(0.0, err.jitter_position_m, (t.size, 3))
    dr = smooth_drift(rng, t, sr, tau, ts) + rng.normal(0.0, np.deg2rad(err.jitter_rotation_deg), (t.size, 3))
    return dp, dr


def apply_error(T_true: np.ndarray, dp: np.ndarray, dr: np.ndarray) -> np.ndarray:
    """Poses (n, 4, 4) as the phone reports them: world-frame position offset and rotation about the camera."""
    out = np.array(T_true, dtype=np.float64, copy=True)
    out[:, :3, :3] = rotvec_to_mat(dr) @ out[:, :3, :3]
    out[:, :3, 3] += dp
    return out


__all__ = [
    "ClockModel",
    "DeviceClock",
    "TrackingError",
    "apply_error",
    "draw_clocks",
    "frame_times",
    "ou_process",
    "rotvec_to_mat",
    "smooth_drift",
    "tracking_error",
]
