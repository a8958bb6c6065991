"""Episodes of a running sim: the privileged SceneObjects every step, a reset between two steps (new layout from
the seed, time continuing at a whole second, the same episode as a fresh sim with that seed), and the
robot-furniture contact count."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import numpy as np
import pytest

from services.sim.config import CameraConfig, CamerasConfig
from services.sim.loop import SimLoop
from services.sim.plant import SimPlant
from tasks.scene_state import ROBOT_FRAMES
from tests.sim.conftest import command, sim_config

OFF = CameraConfig(enabled=False)


_open: list[SimPlant] = []


@pytest.fixture(autouse=True)
def _close_plants() -> Iterator[None]:
    """Close every plant a test made: a renderer left to garbage collection is closed from the wrong thread."""
    yield
    while _open:
        _open.pop().close()


def _loop(scene: str = "laundry", seed: int = 0, cameras: bool = False) -> SimLoop:
    cams = None if cameras else CamerasConfig(head=OFF, wrist_left=OFF, wrist_right=OFF)
    cfg = sim_config(scene=scene, seed=seed, **({} if cams is None else {"cameras": cams}))
    plant = SimPlant(cfg)
    _open.append(plant)
    return SimLoop(plant)


def test_every_state_comes_with_the_privileged_scene_objects() -> None:
    loop = _loop()
    out = loop.tick()
    o = out.objects
    assert o is not None and out.state is not None
    assert o.capture_ns == out.state.capture_ns and o.seq == out.state.seq
    assert {"table", "bin", "cloth", *ROBOT_FRAMES} <= set(o.state.poses)
    assert o.initial.poses["cloth"].tolist() == o.state.poses["cloth"].tolist()
    np.testing.assert_allclose(o.state.poses["robot_base"], out.state.base_pose)
    assert o.scene == "laundry" and o.episode == 0 and not o.success and o.collisions == 0


def test_reset_starts_the_next_episode_at_a_whole_second_like_a_fresh_sim() -> None:
    loop = _loop(cameras=True)
    for _ in range(37):
        loop.advance(None)
    loop.new_episode(1, seed=5)
    assert loop.t_ns == 2_000_000_000 and loop.episode == 1
    fresh = _loop(seed=5, cameras=True)
    a, b = loop.tick(), fresh.tick()
    assert a.objects is not None and b.objects is not None
    assert a.objects.episode == 1 and a.objects.episode_start_ns == 2_000_000_000
    for k, v in b.objects.state.poses.items():
        np.testing.assert_array_equal(a.objects.state.poses[k], v)
    # same camera schedule and noise relative to the episode start: frames at the same offsets, same pixels
    for _ in range(10):
        cmd = command(loop.plant, v=(0.1, 0.0, 0.0))
        loop.advance(cmd)
        fresh.advance(cmd)
        a, b = loop.tick(), fresh.tick()
        assert [(k, f.capture_ns - 2_000_000_000 + 1_000_000_000) for k, f in a.frames] == [
            (k, f.capture_ns) for k, f in b.frames
        ]
        for (_, fa), (_, fb) in zip(a.frames, b.frames, strict=True):
            np.testing.assert_array_equal(fa.data, fb.data)
    np.testing.assert_array_equal(loop.plant.data.qpos, fresh.plant.data.qpos)
    with pytest.raises(ValueError, match="does not follow"):
        loop.new_episode(1, seed=3)


def test_camera_seqs_never_go_back_across_a_reset() -> None:
    """Timing and noise restart with the episode, seqs do not: a lockstep participant's catch-up waits for the seq
    the Clock names (``Inbox.last_seq`` is the highest ever seen), so a restarted seq would not be waited for and
    the frame would reach the bridge at a wall-clock-dependent tick (episode 2+ of ``make eval`` differed between
    identical runs)."""
    loop = _loop(cameras=True)
    seqs: dict[tuple[str, str], list[int]] = {}

    def collect(steps: int) -> None:
        for _ in range(steps):
            for kind, f in loop.tick().frames:
                seqs.setdefault((f.camera_id, kind), []).append(f.seq)
            loop.advance(None)

    collect(60)
    before = {k: v[-1] for k, v in seqs.items()}
    loop.new_episode(1, seed=5)
    collect(30)
    assert before
    for k, v in seqs.items():
        assert all(b > a for a, b in itertools.pairwise(v)), (k, v)
        assert v[-1] > before[k], k


def test_driving_into_the_table_counts_one_collision_per_contact() -> None:
    loop = _loop()
    p = loop.plant
    for _ in range(400):  # 0.5 m/s straight ahead: the base meets the table (about 0.5 m away)
        loop.advance(command(p, v=(0.5, 0.0, 0.0)))
    c = p.contacts
    assert c.collisions == 1 and c.collision_steps > 10 and c.furniture_now
    o = loop.tick().objects
    assert o is not None and o.collisions == 1 and o.furniture_contact
    loop.new_episode(1, seed=0)
    assert p.contacts.collisions == 0
