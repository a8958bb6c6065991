"""A scripted backend that needs no model: smooth, reachable bimanual motions with a moving look-at point.

The motion is a pure function of robot time, anchored at the first observation (``ScriptedTrajectory``), so
overlapping chunks agree exactly and the integration test can compare the robot against the same function:

- both TCPs circle in their local y-z plane (radius ``radius_m``, ``freq_hz``) around their starting poses,
  their orientation fixed;
- the whole motion drifts forward at ``base_speed_mps`` (in the start base frame), which needs base motion;
- the look-at point sweeps side to side ``gaze_distance_m`` ahead of the start head position;
- gripper widths open and close slowly between ``width_min_m`` and ``width_max_m``.
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from common import action_layout as al
from common.errors import PolicyError
from common.geometry import pose7_to_T, yaw_of
from common.schemas import ObservationWindow
from services.policy_server.backend import BackendMeta


class ScriptedOptions(BaseModel):
    model_config = ConfigDict(extra="forbid")

    model_id: str = "scripted-v1"
    radius_m: float = Field(default=0.05, ge=0, le=0.2)
    freq_hz: float = Field(default=0.2, gt=0, le=2.0)
    base_speed_mps: float = Field(default=0.05, ge=0, le=0.5)
    gaze_distance_m: float = Field(default=2.0, gt=0.2)
    gaze_sweep_m: float = Field(default=0.5, ge=0)
    gaze_freq_hz: float = Field(default=0.1, gt=0)
    width_min_m: float = Field(default=0.02, ge=0)
    width_max_m: float = Field(default=0.08, ge=0)
    width_freq_hz: float = Field(default=0.1, gt=0)
    infer_delay_s: float = Field(default=0.0, ge=0, description="simulated inference time (fault tests)")
    horizon: int = Field(default=32, gt=0)
    dt_ms: float = Field(default=50.0, gt=0)
    obs_spec: dict[str, tuple[int, ...]] = Field(
        default_factory=lambda: {
            "rgb/wrist_left": (224, 224, 3),
            "rgb/wrist_right": (224, 224, 3),
            "rgb/head": (512, 512, 3),
            "pointmap/head": (32, 32, 3),
        },
        description="inputs the bridge must send (the scripted motion ignores them, but the path is exercised)",
    )


class ScriptedTrajectory:
    """The scripted hand-eye motion as a function of robot time (ns)."""

    def __init__(
        self,
        opts: ScriptedOptions,
        t0_ns: int,
        T_left0: np.ndarray,
        T_right0: np.ndarray,
        head0: np.ndarray,
        base_yaw0: float,
    ) -> None:
        self.opts = opts
        self.t0_ns = t0_ns
        self.T_left0 = T_left0
        self.T_right0 = T_right0
        self.head0 = np.asarray(head0, dtype=np.float64)
        c, s = np.cos(base_yaw0), np.sin(base_yaw0)
        self.forward = np.array([c, s, 0.0])
        self.left = np.array([-s, c, 0.0])

    def at(self, t_ns: np.ndarray) -> np.ndarray:
        """Actions (N, 23) at robot times ``t_ns`` (N,)."""
        o = self.opts
        t = (np.asarray(t_ns, dtype=np.int64) - self.t0_ns) / 1e9
        t = np.maximum(t, 0.0)
        ph = 2 * np.pi * o.freq_hz * t
        drift = (o.base_speed_mps * t)[:, None] * self.forward
        n = t.shape[0]
        T_l = np.repeat(self.T_left0[None], n, axis=0)
        T_r = np.repeat(self.T_right0[None], n, axis=0)
        # circle in the start base frame's (left, up) plane, starting at the start pose (sin, 1 - cos)
        circ = o.radius_m * (np.sin(ph)[:, None] * self.left + (1 - np.cos(ph))[:, None] * np.array([0, 0, 1.0]))
        T_l[:, :3, 3] += drift + circ
        T_r[:, :3, 3] += drift - circ * np.array([1, 1, -1.0])
        gaze = (
            self.head0
            + drift
            + o.gaze_distance_m * self.forward
            + (o.gaze_sweep_m * np.sin(2 * np.pi * o.gaze_freq_hz * t))[:, None] * self.left
            - np.array([0, 0, 0.6])
        )
        w = o.width_min_m + (o.width_max_m - o.width_min_m) * 0.5 * (1 - np.cos(2 * np.pi * o.width_freq_hz * t))
        return al.pack(T_l, T_r, gaze, np.stack([w, w], axis=-1))


class ScriptedBackend:
    def __init__(self, opts: ScriptedOptions) -> None:
        self.opts = opts
        self._meta = BackendMeta(
            model_id=opts.model_id,
            dt_ns=int(opts.dt_ms * 1e6),
            action_horizon=opts.horizon,
            obs_spec=dict(opts.obs_spec),
        )
        self.trajectory: ScriptedTrajectory | None = None

    @property
    def meta(self) -> BackendMeta:
        return self._meta

    def warmup(self) -> None:
        np.sin(np.arange(self.opts.horizon))  # nothing to compile; keeps the interface honest

    def reset(self) -> None:
        self.trajectory = None

    def infer(self, obs: ObservationWindow) -> np.ndarray:
        if self.opts.infer_delay_s:
            import time

            time.sleep(self.opts.infer_delay_s)  # simulated inference time, off the event loop
        for name, shape in self.opts.obs_spec.items():
            kind, _, cam = name.partition("/")
            group = obs.rgb if kind == "rgb" else obs.pointmaps
            if cam not in group:
                raise PolicyError(
                    f"observation lacks {name}; it has rgb {sorted(obs.rgb)} pointmaps {sorted(obs.pointmaps)}"
                )
            if tuple(group[cam].shape[1:]) != tuple(shape):
                raise PolicyError(f"{name}: expected per-step shape {tuple(shape)}, got {group[cam].shape[1:]}")
        if self.trajectory is None:
            base = pose7_to_T(obs.base_pose[-1])
            self.trajectory = ScriptedTrajectory(
                self.opts,
                obs.anchor_ns,
                pose7_to_T(obs.ee_left[-1]),
                pose7_to_T(obs.ee_right[-1]),
                obs.head_pose[-1, :3],
                yaw_of(base[:3, :3]),
            )
        times = obs.anchor_ns + np.arange(1, self.opts.horizon + 1, dtype=np.int64) * self._meta.dt_ns
        return self.trajectory.at(times)


def make_backend(options: dict[str, object]) -> ScriptedBackend:
    return ScriptedBackend(ScriptedOptions.model_validate(options))
