"""Closed-loop rollouts of the controller around any ``Plant`` (tests, bench; the physics sim later).

``rollout(controller, plant, targets, steps)`` runs ``steps`` ticks of ``controller.dt``: each tick it hands
the controller every target whose ``start_ns`` has come (the way a 10 Hz bridge stream arrives), steps it on
the plant's state, applies the command to the plant and logs what happened.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from common.robot_interface import Plant
from common.schemas import RobotCommand, WbcTarget
from services.wbc.controller import WholeBodyController

F64 = NDArray[np.float64]
TickHook = Callable[[int, WholeBodyController, Plant, RobotCommand], None]


@dataclass
class RolloutLog:
    """Per-tick record (arrays have one row per tick)."""

    t_ns: NDArray[np.int64]
    mode: list[str]
    reason: list[str]
    q_cmd: F64  # (N, 22) COMMAND_JOINTS
    dq_cmd: F64  # (N, 22)
    base_velocity: F64  # (N, 3) base frame
    seed_q: F64  # (N, nq) IK configuration the controller solved from
    pos_err_mm: F64  # (N,) nan while holding
    rot_err_deg: F64
    solve_ms: F64
    step_ms: F64
    commands: list[RobotCommand] = field(default_factory=list)

    @property
    def track_fraction(self) -> float:
        return float(np.mean([m == "track" for m in self.mode])) if self.mode else 0.0


def rollout(
    controller: WholeBodyController,
    plant: Plant,
    targets: Iterable[WbcTarget],
    steps: int,
    *,
    t0_ns: int = 0,
    on_tick: TickHook | None = None,
    keep_commands: bool = False,
) -> RolloutLog:
    """Run ``steps`` closed-loop ticks starting at ``t0_ns``; ``targets`` sorted by ``start_ns``."""
    pending = sorted(targets, key=lambda tg: (tg.start_ns, tg.seq))
    period_ns = controller.cfg.period_ns
    dt = period_ns / 1e9
    nq = controller.ik.nq
    n_cmd = None
    t_log = np.zeros(steps, dtype=np.int64)
    q_cmd: list[F64] = []
    dq_cmd: list[F64] = []
    bv = np.zeros((steps, 3))
    seed = np.zeros((steps, nq))
    pos_err = np.full(steps, np.nan)
    rot_err = np.full(steps, np.nan)
    solve_ms = np.zeros(steps)
    step_ms = np.zeros(steps)
    modes: list[str] = []
    reasons: list[str] = []
    commands: list[RobotCommand] = []
    k = 0
    for i in range(steps):
        t = t0_ns + i * period_ns
        while k < len(pending) and pending[k].start_ns <= t:
            controller.set_target(pending[k], received_ns=t)
            k += 1
        cmd = controller.step(plant.state(t), t)
        info = controller.last_info
        assert info is not None
        t_log[i] = t
        q_cmd.append(np.asarray(cmd.q))
        dq_cmd.append(np.asarray(cmd.dq))
        n_cmd = len(cmd.q)
        bv[i] = cmd.base_velocity
        seed[i] = controller.configuration.data.qpos
        pos_err[i] = info.pos_err_mm
        rot_err[i] = info.rot_err_deg
        solve_ms[i] = info.solve_ms
        step_ms[i] = info.step_ms
        modes.append(cmd.mode)
        reasons.append(info.reason)
        if keep_commands:
            commands.append(cmd)
        if on_tick is not None:
            on_tick(i, controller, plant, cmd)
        plant.apply(cmd, dt)
    shape = (0, n_cmd or 0)
    return RolloutLog(
        t_ns=t_log,
        mode=modes,
        reason=reasons,
        q_cmd=np.array(q_cmd) if q_cmd else np.zeros(shape),
        dq_cmd=np.array(dq_cmd) if dq_cmd else np.zeros(shape),
        base_velocity=bv,
        seed_q=seed,
        pos_err_mm=pos_err,
        rot_err_deg=rot_err,
        solve_ms=solve_ms,
        step_ms=step_ms,
        commands=commands,
    )
