"""A dataset episode drawn step by step, from a ``FakeDataset`` with the interface of ``hommi.data.store.Dataset``
(this project's conventions: world z up, robot TCP axes with approach -z, look-at in the world)."""

from __future__ import annotations

from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
import pytest
import rerun as rr

from common.errors import ConfigError
from common.geometry import make_T
from tests.viz import synth
from tests.viz.spy import RecordingSpy, array
from viz import paths
from viz.config import DrawConfig
from viz.dataset import draw_episode, episode_layout, fit_intrinsics

K = np.array([[40.0, 0.0, 32.0], [0.0, 40.0, 32.0], [0.0, 0.0, 1.0]])
N0, N = 10, 30  # steps of episodes 0 and 1


def pointmap() -> np.ndarray:
    """64x64, pixel-aligned with K: depth rises left to right from 0.3 to 1.5 m."""
    u, v = np.meshgrid(np.arange(64) + 0.5, np.arange(64) + 0.5)
    z = np.linspace(0.3, 1.5, 64)[None, :].repeat(64, axis=0)
    return np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=-1).astype(np.float32)


@dataclass
class FakeDataset:
    """Head camera 1.5 m up looking along +x (``synth.R_BASE_CAM``), grippers 0.8 m ahead with their approach
    axis along +x: head points nearer than 0.8 m are behind them (beyond the policy's 0.13 m margin: < 0.67 m)."""

    n: int = N0 + N
    pointmaps: bool = True
    episodes: list[SimpleNamespace] = field(init=False)
    low_dim: SimpleNamespace = field(init=False)

    def __post_init__(self) -> None:
        self.episodes = [
            SimpleNamespace(start=0, end=N0, meta=SimpleNamespace(name="ep0")),
            SimpleNamespace(start=N0, end=self.n, meta=SimpleNamespace(name="ep1")),
        ]
        drift = np.linspace(0.0, 0.1, self.n)

        def poses(R: np.ndarray, p: np.ndarray) -> np.ndarray:
            T = np.repeat(make_T(R, p)[None], self.n, axis=0)
            T[:, 1, 3] += drift
            return T

        self.low_dim = SimpleNamespace(
            timestamps_ns=np.arange(self.n, dtype=np.int64) * 16_666_667 + 5_000_000_000,
            T_head_camera=poses(synth.R_BASE_CAM, np.array([0.0, 0.0, 1.5])),
            T_left=poses(synth.R_BASE_TCP, np.array([0.8, 0.2, 1.2])),
            T_right=poses(synth.R_BASE_TCP, np.array([0.8, -0.2, 1.2])),
            widths=np.column_stack([np.linspace(0, 0.08, self.n)] * 2),
            look_at=np.column_stack([np.full(self.n, 1.2), drift, np.full(self.n, 1.5)]),
        )

    @property
    def cameras(self) -> tuple[str, ...]:
        return ("head", "wrist_left", "wrist_right")

    @property
    def pointmap_cameras(self) -> tuple[str, ...]:
        return ("head",) if self.pointmaps else ()

    def frame(self, kind: str, camera: str, index: int) -> np.ndarray:
        if kind == "pointmap":
            return pointmap()
        size = 64 if camera == "head" else 32
        return np.full((size, size, 3), index % 256, np.uint8)


def test_intrinsics_are_fitted_from_the_pointmap() -> None:
    np.testing.assert_allclose(fit_intrinsics(pointmap()), K, atol=0.05)
    assert fit_intrinsics(np.zeros((8, 8, 3), np.float32)) is None


def test_an_episode_draws_cameras_paths_look_at_and_the_arm_mask() -> None:
    ds = FakeDataset()
    spy = RecordingSpy()
    cfg = DrawConfig(robot=False, image_hz=1000, points_hz=1000, points_grid=32)
    s = draw_episode(spy, ds, 1, cfg)  # type: ignore[arg-type]
    assert s.steps == N and s.name == "ep1" and not s.missing
    assert s.drawn["image/head"] == N and s.drawn["image/wrist_left"] == N and s.drawn["points"] == N
    layout = episode_layout(ds)  # type: ignore[arg-type]
    assert layout["head"] == paths.cam("head") and layout["wrist_left"] == "cams/wrist_left"
    # the whole left path of episode 1 (not episode 0) is drawn once, statically
    left = spy.at(f"{paths.PATHS}/left", rr.LineStrips3D)
    assert len(left) == 1 and left[0].static
    np.testing.assert_allclose(array(left[0].entity.strips)[0][:, 1], 0.2 + np.linspace(0, 0.1, N0 + N)[N0:], atol=1e-6)
    # the look-at lies on the head camera's optical axis: over the image it is at the principal point
    uv = array(spy.last(f"{paths.cam('head')}/look_at", rr.Points2D).positions)[0]
    np.testing.assert_allclose(uv, K[:2, 2], atol=0.1)
    masked = array(spy.last(f"{paths.HEAD_POINTS}/arm_masked", rr.Points3D).positions)
    kept = array(spy.last(f"{paths.HEAD_POINTS}/scene", rr.Points3D).positions)
    assert len(masked) > 0 and np.all(masked[:, 0] < 0.8 - 0.13) and np.all(kept[:, 0] >= 0.8 - 0.13)
    # timelines: the step index, and time from the episode's first step
    last = spy.at(f"{paths.PLOTS}/gripper/left/measured", rr.Scalars)[-1]
    assert last.time[paths.STEP_TIMELINE] == N - 1
    assert last.time[paths.TIMELINE] == np.timedelta64((N - 1) * 16_666_667, "ns")


def test_without_a_pointmap_the_head_is_a_plain_image_and_that_is_reported() -> None:
    ds = FakeDataset(pointmaps=False)
    spy = RecordingSpy()
    s = draw_episode(spy, ds, 0, DrawConfig(robot=False))  # type: ignore[arg-type]
    assert s.missing == ["pointmap/head"]
    assert episode_layout(ds)["head"] == "cams/head"  # type: ignore[arg-type]
    assert any(lvl == "WARN" and "pointmap/head" in text for lvl, text in spy.texts())


def test_episode_index_is_checked() -> None:
    with pytest.raises(ConfigError, match="episode 2 out of range"):
        draw_episode(RecordingSpy(), FakeDataset(), 2)  # type: ignore[arg-type]
