"""Lockstep determinism: the same seed and command sequence give bit-identical state trajectories."""

from __future__ import annotations

import numpy as np

from common.robot_model import COMMAND_JOINTS
from common.schemas import RobotCommand, RobotState
from services.sim.loop import SimLoop
from services.sim.plant import SimPlant
from tests.sim.conftest import sim_config

STEPS = 120


def _commands(plant: SimPlant, seed: int) -> list[RobotCommand]:
    """A scripted, seeded command sequence that moves everything (base, joints, grippers)."""
    rng = np.random.default_rng(seed)
    q0 = plant.initial_q
    out = []
    for k in range(STEPS):
        q = np.clip(q0 + 0.2 * np.sin(0.05 * k + rng.uniform(0, 0.1, len(q0))), plant.limits.q_lo, plant.limits.q_hi)
        out.append(
            RobotCommand(
                seq=k,
                stamp_ns=plant.t_ns + k * plant.control_dt_ns,
                joint_names=COMMAND_JOINTS,
                q=q,
                dq=np.zeros(len(q0)),
                base_velocity=np.array([0.4, -0.2, 0.5]) * min(1.0, k / 50),
                gripper_widths=np.full(2, 0.05 + 0.04 * np.sin(0.1 * k)),
            )
        )
    return out


def _trajectory(plant: SimPlant, cmds: list[RobotCommand], drop: frozenset[int] = frozenset()) -> list[RobotState]:
    loop = SimLoop(plant)
    states = []
    for k, c in enumerate(cmds):
        tick = loop.tick()
        assert tick.state is not None
        states.append(tick.state)
        loop.advance(None if k in drop else c)
    return states


def _same(a: list[RobotState], b: list[RobotState]) -> bool:
    fields = ("q", "dq", "base_pose", "base_velocity", "ee_left", "ee_right", "head_pose", "gripper_widths")
    return all(
        x.capture_ns == y.capture_ns and all(np.array_equal(getattr(x, f), getattr(y, f)) for f in fields)
        for x, y in zip(a, b, strict=True)
    )


def test_same_seed_and_commands_give_bit_identical_states() -> None:
    """Two independently built plants (laundry: contacts, free bodies), same seed and commands."""
    a = SimPlant(sim_config(scene="laundry", seed=5))
    b = SimPlant(sim_config(scene="laundry", seed=5))
    cmds = _commands(a, 1)
    ta = _trajectory(a, cmds)
    tb = _trajectory(b, cmds)
    assert _same(ta, tb)
    np.testing.assert_array_equal(a.data.qpos, b.data.qpos)  # the scene's objects too
    # The trajectory really moved (a test of a frozen robot would pass trivially).
    assert np.linalg.norm(ta[-1].base_pose[:2] - ta[0].base_pose[:2]) > 0.1
    # Same plant after reset: identical again.
    a.reset()
    assert _same(_trajectory(a, cmds), ta)
    # And the comparison can fail: one dropped command changes the trajectory.
    a.reset()
    assert not _same(_trajectory(a, cmds, drop=frozenset({60})), ta)
    a.close()
    b.close()


def test_another_seed_gives_another_trajectory() -> None:
    p = SimPlant(sim_config(scene="delivery", seed=1))
    cmds = _commands(p, 1)
    t1 = _trajectory(p, cmds)
    p.reset(2)
    t2 = _trajectory(p, cmds)
    assert not _same(t1, t2)
    p.close()
