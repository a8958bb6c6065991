"""``python -m services.sim --config FILE``: the MuJoCo simulation service (clock master)."""

from __future__ import annotations

from common.service import main
from services.sim.config import SimConfig
from services.sim.service import run

if __name__ == "__main__":
    main("sim", SimConfig, run, clock_master=True)
