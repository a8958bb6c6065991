"""Hand-made plans for the test scene (no task library): one gripper pinches the block's fold and lifts it."""

from __future__ import annotations

import numpy as np

from simhuman.motion import PlanSamples
from tests.demos.scene import BlockScene


def tcp_down(p: np.ndarray, pitch_deg: float = 20.0) -> np.ndarray:
    """Our TCP pointing down (tilted forward), fingers closing along the world y axis (the fold's thin side)."""
    a = np.deg2rad(pitch_deg)
    z = -np.array([np.sin(a), 0.0, -np.cos(a)])  # approach = -z
    x = np.array([0.0, -1.0, 0.0])
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = p
    return T


def smoothstep(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def pinch_and_lift(scene: BlockScene, duration_s: float = 6.0, hz: float = 100.0) -> PlanSamples:
    """0-1.5 s hold (the start sway), 1.5-2.5 descend onto the fold, 2.5-3.2 close, 3.4-4.4 lift 15 cm,
    4.8-5.3 open; the right hand stays put; the gaze stays on the block."""
    t = np.arange(0.0, duration_s, 1.0 / hz)
    pinch = scene.fold_top - np.array([0.0, 0.0, 0.025])
    above = pinch + np.array([0.0, 0.0, 0.12])
    lift = pinch + np.array([0.0, 0.0, 0.15])
    down = smoothstep((t - 1.5) / 1.0)
    up = smoothstep((t - 3.4) / 1.0)
    p = above + down[:, None] * (pinch - above) + up[:, None] * (lift - pinch)
    TL = np.stack([tcp_down(q) for q in p])
    TR = np.repeat(tcp_down(np.array([0.45, -0.25, 0.9]))[None], t.size, axis=0)
    close = smoothstep((t - 2.5) / 0.7)
    reopen = smoothstep((t - 4.8) / 0.5)
    wl = 0.075 * (1 - close) + 0.075 * reopen
    widths = np.stack([wl, np.full(t.size, 0.075)], axis=1)
    base = np.zeros((t.size, 3))
    look = np.repeat(scene.fold_top[None], t.size, axis=0)
    return PlanSamples(t, base, TL, TR, look, widths, ["pinch"] * t.size)
