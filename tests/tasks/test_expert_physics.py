"""Each scene is physically solvable: the expert's plan, through the WBC and the MuJoCo sim in one process (no
zenoh, no cameras; the way the bridge makes targets), succeeds for a seed, with no robot-furniture collision and
TCP tracking within 10 mm (p95) outside contact (from 0.5 s after the last touch, ``CONTACT_HOLDOFF_S``). The
grasps really hold: the sim has no attachment shortcut."""

from __future__ import annotations

import numpy as np
import pytest

from tests.tasks.inproc import run_expert

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("scene", ["laundry", "delivery", "tablescape"])
def test_the_expert_solves_the_scene_in_physics(scene: str) -> None:
    run = run_expert(scene, seed=0)
    assert run.success, (run.detail, run.phases)
    assert run.collisions == 0 and run.collision_steps == 0
    # outside contact (evaluation.closed_loop.in_contact) = the approach before the first touch and any free-hand
    # phase: 33-54 targets at 10 Hz for seed 0 of the three scenes
    assert len(run.track_mm) >= 25 and float(np.percentile(run.track_mm, 95)) < 10.0


@pytest.mark.parametrize(
    ("scene", "seed"),
    [
        # turning while driving to the bin outran the WBC's 5 cm target step: the hands fell behind, pulled apart
        # and pried the pinches open (tasks.plan: Limits.hand_world_mps)
        ("laundry", 13),
        # the unfold's short base steps outran the base's acceleration: the base lagged, then lurched forward and
        # yawed, dragging the mat 5 mm off the table's edge (seed 11) / pulling the knobs out of the pinches (seed
        # 17) (tasks.plan: Limits.hand_world_mps and Limits.base_mps2)
        ("tablescape", 11),
        ("tablescape", 17),
        # the approach slid the base 10 cm sideways while driving 14 cm forward: the WBC's base followed the
        # forward part only, the hands reached 5.5 cm inward, the left upper arm met the chest proxy and the
        # collision guard slowed the arms through the grasp descent (28 mm p95); now it turns, drives, turns
        # (tasks.tablescape._approach_legs)
        ("tablescape", 7),
    ],
)
def test_seeds_that_failed_once_stay_solved(scene: str, seed: int) -> None:
    run = run_expert(scene, seed=seed)
    assert run.success, (run.detail, run.phases)
    assert run.collisions == 0 and run.collision_steps == 0
    assert float(np.percentile(run.track_mm, 95)) < 10.0
