"""The control-step sequence: state every step, cameras at their rates, delivery latency and jitter, status."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from concurrent.futures import Future

import numpy as np
import pytest

from common import codec
from common.schemas import CameraFrame
from services.sim.config import CameraConfig, CamerasConfig
from services.sim.loop import SimLoop
from services.sim.plant import SimPlant
from tests.sim.conftest import command, sim_config

STEP_NS = 10_000_000


def _cameras(jitter_ms: float = 5.0) -> CamerasConfig:
    return CamerasConfig(
        head=CameraConfig(
            width=32, height=24, rate_hz=20, latency_ms=30, jitter_ms=jitter_ms, streams=["rgb", "depth", "pointmap"]
        ),
        wrist_left=CameraConfig(width=16, height=16, rate_hz=10, latency_ms=0, jitter_ms=0),
        wrist_right=CameraConfig(enabled=False),
    )


def _run(plant: SimPlant, steps: int) -> tuple[list[int], dict[tuple[str, str], list[CameraFrame]], list[int]]:
    loop = SimLoop(plant)
    state_t, frames, status_t = [], defaultdict(list), []
    for _ in range(steps):
        out = loop.tick()
        assert out.state is not None and out.state.capture_ns == out.t_ns
        state_t.append(out.state.seq)
        for kind, f in out.frames:
            assert f.receive_ns == out.t_ns
            assert codec.decode(codec.encode(f), CameraFrame).shape == f.shape  # valid on the wire
            frames[(f.camera_id, kind)].append(f)
        if out.status is not None:
            status_t.append(out.t_ns)
        loop.advance(None)
    return state_t, frames, status_t


@pytest.fixture(scope="module")
def timed_plant() -> Iterator[SimPlant]:
    p = SimPlant(sim_config(cameras=_cameras()))
    yield p
    p.close()


def test_state_every_step_and_status_at_2_hz(timed_plant: SimPlant) -> None:
    timed_plant.reset()
    seqs, _, status_t = _run(timed_plant, 101)
    assert seqs == list(range(101))
    t0 = round(timed_plant.cfg.start_time_s * 1e9)
    assert status_t == [t0, t0 + 500_000_000, t0 + 1_000_000_000]


def test_cameras_capture_at_their_rates_and_arrive_late_by_latency_and_jitter(timed_plant: SimPlant) -> None:
    timed_plant.reset()
    _, frames, _ = _run(timed_plant, 101)
    t0 = round(timed_plant.cfg.start_time_s * 1e9)
    head = frames[("head", "rgb")]
    # Frames captured up to t0 + 0.95 s and delivered by t0 + 1.0 s (latency <= 35 ms).
    assert [f.capture_ns for f in head] == [t0 + i * 50_000_000 for i in range(20)]
    assert [f.seq for f in head] == list(range(20))
    delay = np.array([f.receive_ns - f.capture_ns for f in head])
    # 30 +- 5 ms, published at the first 10 ms step at or after the delivery time.
    assert delay.min() >= 30_000_000 and delay.max() <= 40_000_000
    assert len(set(delay.tolist())) > 1  # the jitter shows up
    recv = [f.receive_ns for f in head]
    assert recv == sorted(recv)
    # Depth and pointmap of a capture share its seq and times.
    for kind in ("depth", "pointmap"):
        same = [(f.seq, f.capture_ns, f.receive_ns) for f in frames[("head", kind)]]
        assert same == [(f.seq, f.capture_ns, f.receive_ns) for f in head]
    wrist = frames[("wrist_left", "rgb")]
    assert [f.capture_ns for f in wrist] == [t0 + i * 100_000_000 for i in range(11)]
    assert all(f.receive_ns == f.capture_ns for f in wrist)
    assert ("wrist_right", "rgb") not in frames and ("wrist_left", "depth") not in frames
    assert head[0].encoding == "rgb8" and frames[("head", "pointmap")][0].encoding == "xyz32f"


def test_jitter_is_seeded(timed_plant: SimPlant) -> None:
    def delays(seed: int) -> list[int]:
        timed_plant.reset(seed)
        _, frames, _ = _run(timed_plant, 60)
        return [f.receive_ns - f.capture_ns for f in frames[("head", "rgb")]]

    assert delays(3) == delays(3)
    assert delays(3) != delays(4)


def test_camera_pose_is_the_pose_at_capture(timed_plant: SimPlant) -> None:
    """T_base_camera travels with the frame as it was at capture, not at delivery (the neck moves meanwhile)."""
    timed_plant.reset()
    loop = SimLoop(timed_plant)
    captured = {}
    checked = 0
    for k in range(12):
        out = loop.tick()
        now = timed_plant.capture("head")[0].T_base_camera
        if "head" in out.captured:
            captured[out.t_ns] = now
        for kind, f in out.frames:
            if f.camera_id == "head" and kind == "rgb":
                np.testing.assert_allclose(f.T_base_camera, captured[f.capture_ns], atol=1e-12)
                assert np.abs(f.T_base_camera - now).max() > 1e-3
                checked += 1
        q = timed_plant.initial_q
        q[-2] = 0.05 * k  # pan the neck
        loop.advance(command(timed_plant, q=q))
    assert checked == 2


def test_streams_nobody_wants_are_neither_computed_nor_sent(timed_plant: SimPlant) -> None:
    """With ``wanted`` (the service: does anyone subscribe?) a pointmap nobody listens to is not computed, a
    depth nobody needs is not rendered; what is sent is what an unrestricted loop sends."""

    def frames(wanted):  # type: ignore[no-untyped-def]
        timed_plant.reset(5)
        loop = SimLoop(timed_plant, wanted=wanted)
        got = defaultdict(list)
        for _ in range(30):
            for kind, f in loop.tick().frames:
                got[(f.camera_id, kind)].append(f.data.tobytes())
            loop.advance(None)
        return got

    full = frames(None)
    rgb_depth = frames(lambda cam, kind: kind != "pointmap")
    rgb_only = frames(lambda cam, kind: kind == "rgb")
    assert set(full) == {("head", "rgb"), ("head", "depth"), ("head", "pointmap"), ("wrist_left", "rgb")}
    assert set(rgb_depth) == set(full) - {("head", "pointmap")}
    assert set(rgb_only) == {("head", "rgb"), ("wrist_left", "rgb")}
    for key, data in rgb_only.items():
        assert data == full[key]  # the same images
    assert rgb_depth[("head", "depth")] == full[("head", "depth")]


def test_depth_noise_does_not_depend_on_what_else_was_rendered() -> None:
    """Each capture's noise is seeded by (seed, camera, capture number): skipping a depth changes no other."""
    cams = _cameras(jitter_ms=0.0).model_copy(
        update={
            "head": CameraConfig(
                width=32, height=24, latency_ms=0, jitter_ms=0, streams=["depth"], depth_noise_std_m=0.01
            )
        }
    )
    p = SimPlant(sim_config(cameras=cams))
    try:

        def depths(skip_first: bool) -> list[bytes]:  # type: ignore[no-untyped-def]
            p.reset(2)
            out = []
            for k in range(4):
                streams = {"head": set() if (skip_first and k == 0) else {"depth"}}
                imgs = p.capture_async(["head"], streams).result()["head"]
                out.append(b"" if imgs[0].depth is None else imgs[0].depth.tobytes())
            return out

        a, b = depths(False), depths(True)
        assert b[0] == b"" and a[1:] == b[1:] and a[1] != a[2]
    finally:
        p.close()


@pytest.mark.parametrize("drop", [True, False])
def test_real_time_drops_the_captures_that_come_due_while_the_render_thread_is_busy(
    timed_plant: SimPlant, drop: bool
) -> None:
    """``drop_busy_captures`` (the service's wall mode): a capture due while the previous one is still being
    rendered is not taken, is counted, and its seq is skipped (a camera's frame counter runs on); without it (the
    default, lockstep) every due capture is taken, however busy the render thread."""
    timed_plant.reset()
    loop = SimLoop(timed_plant, drop_busy_captures=drop)
    busy: Future[dict] = Future()  # a capture still being rendered
    got = defaultdict(list)
    for k in range(30):
        if k == 5:
            loop._rendering = busy  # the render thread is behind from tick 5 (head due at 5 and 10, wrist at 10)
        if k == 12:
            busy.set_result({})  # ... to tick 12
        for kind, f in loop.tick().frames:
            if kind == "rgb":
                got[f.camera_id].append((f.seq, (f.capture_ns - timed_plant.cfg.start_time_s * 1e9) / STEP_NS))
        loop.advance(None)
    if drop:
        assert got["head"] == [(0, 0), (3, 15), (4, 20), (5, 25)]  # the captures at ticks 5 and 10 dropped
        assert got["wrist_left"] == [(0, 0), (2, 20)]  # the one at tick 10 dropped
        assert loop.dropped == {"head": 2, "wrist_left": 1}
    else:
        assert got["head"] == [(0, 0), (1, 5), (2, 10), (3, 15), (4, 20), (5, 25)]
        assert got["wrist_left"] == [(0, 0), (1, 10), (2, 20)]
        assert loop.dropped == {}
