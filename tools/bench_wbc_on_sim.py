"""The WBC bench (``services.wbc.bench``) with its timed loop closed around the MuJoCo physics sim.

    python -m tools.bench_wbc_on_sim [--preset laundry|delivery|tablescape] [--solver daqp|proxqp] ...

The same JSON line as ``python -m services.wbc.bench``, with ``"plant": "sim"`` and ``sim_counters`` (anything
the sim clamped or rejected: nothing expected). The plant is ``services.sim.SimPlant`` with an empty scene and
nothing rendered; the invariant monitor allows the stated physics tolerances (``SIM_TOLERANCES``) for what it
measures on it. It lives here, in the top layer, because services never import each other: the WBC's bench
knows only the ``PlantSource`` protocol, this module supplies the sim behind it.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from common.robot_interface import Plant
from services.sim.config import CameraConfig, CamerasConfig, SimConfig
from services.sim.plant import SimPlant
from services.wbc.bench import main as bench_main
from services.wbc.config import WbcConfig
from services.wbc.trajectories import Start

#: InvariantMonitor tolerances for quantities measured on the physics plant (see tests/wbc/test_sim_rollouts.py):
#: locked torso joints and the torso pitch sum (rad), CoM bound (m), proxy distances (m, servo overshoot).
SIM_TOLERANCES: dict[str, Any] = {"sum_tol": 2e-3, "frozen_tol": 2e-3, "com_tol": 2e-3, "collision_tol": 5e-3}


class SimPlants:
    """One reusable physics plant (building it takes seconds; ``reset`` between runs): a ``PlantSource``."""

    name = "sim"
    tolerances = SIM_TOLERANCES

    def __init__(self, mjcf: str | None, plant: SimPlant | None = None) -> None:
        if plant is None:
            off = CameraConfig(enabled=False)
            plant = SimPlant(SimConfig(mjcf=mjcf, cameras=CamerasConfig(head=off, wrist_left=off, wrist_right=off)))
        self.plant = plant

    def fresh(self) -> tuple[Plant, Start, int]:
        p = self.plant
        p.reset()
        s = p.state()
        bp = np.asarray(s.base_pose)
        return p, Start(np.array(s.ee_left), np.array(s.ee_right), np.array([bp[0], bp[1], 0.0])), p.t_ns

    def counters(self) -> dict[str, int]:
        return {k: n for k, n in self.plant.counters.items() if k != "commands_applied"}


def main(argv: list[str] | None = None) -> None:
    def source(cfg: WbcConfig) -> SimPlants:
        return SimPlants(cfg.mjcf)

    bench_main(argv, plant_source=source, prog="python -m tools.bench_wbc_on_sim")


if __name__ == "__main__":
    main()
