"""WBC benchmark: full-tick latency, tracking error and constraint violations over the reference trajectories.

``python -m services.wbc.bench`` prints one JSON line::

    {"bench": "wbc", "tick_p50_ms", "tick_p99_ms", "tick_max_ms", "violations", "sustains_500hz",
     "pos_rms_mm", "rot_rms_deg", ...}

A *full tick* is what the service's loop does per period: hand over the due targets (interpolation), ``step``
(seed, interpolate, the full QP with every task, limit and collision pair, neck, output check, command
build) and encode the RobotCommand. Decoding the RobotState happens on zenoh's callback thread in the
service (``common.service.Inbox``), so it is timed separately (``state_decode_p50_ms``). The robot side is
``KinematicPlant`` and the invariant monitor counts violations; both are outside the timed region.

Tracking error: per tick the worse hand's TCP error against the target the previous tick commanded.
Another plant closes the timed loop when ``main`` is given a ``PlantSource``: ``python -m tools.bench_wbc_on_sim``
runs this bench around the MuJoCo physics sim (a service the WBC may not import, so that half lives in
``tools/``) and prints the same JSON line with ``"plant": "sim"``; the 500 Hz check always runs on the kinematic
plant (it times the loop).
500 Hz: the same loop (``rate_hz=500``) paced on an absolute 2 ms schedule (sleep, then spin) over part of the
set; it sustains 500 Hz if the paced p99 is under 2 ms and at most 1 % of the ticks end after their deadline
(on a shared, non-real-time machine some misses are preemptions by other processes; ``missed_500hz`` counts
them).
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from common import codec
from common.robot_interface import Plant
from common.schemas import RobotState
from services.wbc.config import PRESETS, WbcConfig
from services.wbc.controller import WholeBodyController
from services.wbc.ik_model import IkModel, build_ik_model
from services.wbc.invariants import InvariantMonitor
from services.wbc.plant import KinematicPlant
from services.wbc.trajectories import REFERENCE_TRAJECTORIES, Start, Trajectory, targets_for


class PlantSource(Protocol):
    """A plant other than ``KinematicPlant`` for the timed set (``tools/bench_wbc_on_sim.py``: the physics sim)."""

    #: the JSON's ``plant`` value, and ``<name>_counters`` holds what ``counters`` reports
    name: str
    #: InvariantMonitor tolerances for what the monitor measures on this plant
    tolerances: dict[str, Any]

    def fresh(self) -> tuple[Plant, Start, int]:
        """The plant reset for one trajectory, its start TCP poses and its clock (ns)."""
        ...

    def counters(self) -> dict[str, int]:
        """What the plant clamped or rejected since the last ``fresh`` (nothing expected)."""
        ...


@dataclass
class RunResult:
    tick_ms: list[float]
    decode_ms: list[float]
    pos_err_mm: list[float]
    rot_err_deg: list[float]
    solve_ms: list[float]
    violations: dict[str, int]
    min_proxy_distance: float
    counters: dict[str, int]
    missed: int = 0
    plant_counters: dict[str, int] | None = None


def run_trajectory(
    cfg: WbcConfig,
    ik: IkModel,
    traj: Trajectory,
    *,
    paced: bool = False,
    monitor: bool = True,
    plants: PlantSource | None = None,
) -> RunResult:
    ctrl = WholeBodyController(cfg, ik)
    plant: Plant
    if plants is None:
        plant = KinematicPlant(ik)
        s0 = plant.state(0)
        start, t0 = Start(np.array(s0.ee_left), np.array(s0.ee_right)), 0
    else:
        plant, start, t0 = plants.fresh()
    targets = targets_for(traj, start, t0_ns=t0)
    tol: dict[str, Any] = plants.tolerances if plants is not None else {}
    mon = InvariantMonitor(ctrl, **tol) if monitor else None
    period_ns = cfg.period_ns
    steps = int(traj.duration_s * cfg.rate_hz) + int(0.2 * cfg.rate_hz)
    res = RunResult([], [], [], [], [], {}, math.inf, {})
    k = 0
    dt = period_ns / 1e9
    t_wall0 = time.perf_counter()
    for i in range(steps):
        t = t0 + i * period_ns
        state_bytes = codec.encode(plant.state(t))  # robot side, not timed
        t_dec = time.perf_counter()
        state = codec.decode(state_bytes, RobotState)
        res.decode_ms.append((time.perf_counter() - t_dec) * 1e3)
        if paced:
            _wait_until(t_wall0 + i * dt)
        t_start = time.perf_counter()
        while k < len(targets) and targets[k].start_ns <= t:
            ctrl.set_target(targets[k], received_ns=t)
            k += 1
        cmd = ctrl.step(state, t)
        payload = codec.encode(cmd)
        t_end = time.perf_counter()
        assert payload
        res.tick_ms.append((t_end - t_start) * 1e3)
        if paced and t_end > t_wall0 + (i + 1) * dt:
            res.missed += 1
            t_wall0 = t_end - (i + 1) * dt  # skip ahead instead of bursting (like the WallTicker)
        info = ctrl.last_info
        assert info is not None
        if not math.isnan(info.pos_err_mm):
            res.pos_err_mm.append(info.pos_err_mm)
            res.rot_err_deg.append(info.rot_err_deg)
        if info.mode == "track":
            res.solve_ms.append(info.solve_ms)
        if mon is not None:
            mon(i, ctrl, plant, cmd)
        plant.apply(cmd, dt)
    if mon is not None:
        res.violations = dict(mon.report.violations)
        res.min_proxy_distance = mon.report.min_proxy_distance
    res.counters = dict(ctrl.counters)
    if plants is not None:
        res.plant_counters = plants.counters()
    return res


def _wait_until(t: float) -> None:
    left = t - time.perf_counter()
    if left > 3e-4:
        time.sleep(left - 2e-4)
    while time.perf_counter() < t:
        pass


def _pct(a: list[float], q: float) -> float:
    return float(np.percentile(np.array(a), q)) if a else math.nan


def main(
    argv: list[str] | None = None,
    plant_source: Callable[[WbcConfig], PlantSource] | None = None,
    prog: str = "python -m services.wbc.bench",
) -> None:
    """The bench CLI; ``plant_source`` builds the plant the timed set runs on (default: the kinematic plant)."""
    p = argparse.ArgumentParser(prog=prog, description=(__doc__ or "").split("\n")[0])
    p.add_argument("--preset", default="laundry", choices=PRESETS)
    p.add_argument("--solver", default="daqp", choices=("daqp", "proxqp"))
    p.add_argument("--mjcf", default=None, help="RB-Y1M MJCF (default $HOMMI_RBY1_MJCF)")
    p.add_argument("--trajectories", type=int, default=len(REFERENCE_TRAJECTORIES), help="use the first N")
    p.add_argument("--paced-trajectories", type=int, default=4, help="how many run paced at 500 Hz")
    p.add_argument("--repeat", type=int, default=1, help="run the timed set this many times")
    args = p.parse_args(argv)

    cfg = WbcConfig(preset=args.preset, solver=args.solver, mjcf=args.mjcf)
    ik = build_ik_model(cfg.mjcf)
    trajs = REFERENCE_TRAJECTORIES[: args.trajectories]
    if len(trajs) < 1:
        p.error("--trajectories must be >= 1")
    run_trajectory(cfg, ik, trajs[0], monitor=False)  # warm-up (imports, first solves)
    gc.collect()
    gc.freeze()  # as the service does after start-up: long-lived objects leave the GC's scans

    plants = plant_source(cfg) if plant_source is not None else None
    results = [run_trajectory(cfg, ik, tr, plants=plants) for _ in range(args.repeat) for tr in trajs]
    cfg500 = cfg.model_copy(update={"rate_hz": 500.0})
    paced = [run_trajectory(cfg500, ik, tr, paced=True, monitor=False) for tr in trajs[: args.paced_trajectories]]

    tick = [x for r in results for x in r.tick_ms]
    pos = np.array([x for r in results for x in r.pos_err_mm])
    rot = np.array([x for r in results for x in r.rot_err_deg])
    solve = [x for r in results for x in r.solve_ms]
    kinds: dict[str, int] = {}
    for r in results:
        for k, n in r.violations.items():
            kinds[k] = kinds.get(k, 0) + n
    counters: dict[str, int] = {}
    for r in results:
        for k, n in r.counters.items():
            counters[k] = counters.get(k, 0) + n
    tick500 = [x for r in paced for x in r.tick_ms]
    missed = sum(r.missed for r in paced)
    missed_frac = missed / max(1, len(tick500))
    p99_500 = _pct(tick500, 99)
    out = {
        "bench": "wbc",
        "tick_p50_ms": round(_pct(tick, 50), 4),
        "tick_p99_ms": round(_pct(tick, 99), 4),
        "tick_max_ms": round(max(tick), 4),
        "rate_capacity_hz": round(1000.0 / _pct(tick, 99), 1),  # the rate the p99 tick leaves no slack at
        "violations": int(sum(kinds.values())) + counters.get("violations", 0),
        "sustains_500hz": bool(missed_frac <= 0.01 and p99_500 < 2.0),
        "pos_rms_mm": round(float(np.sqrt(np.mean(pos**2))), 4),
        "rot_rms_deg": round(float(np.sqrt(np.mean(rot**2))), 5),
        "pos_max_mm": round(float(pos.max()), 4),
        "rot_max_deg": round(float(rot.max()), 4),
        "solve_p50_ms": round(_pct(solve, 50), 4),
        "solve_p99_ms": round(_pct(solve, 99), 4),
        "state_decode_p50_ms": round(_pct([x for r in results for x in r.decode_ms], 50), 4),
        "ticks": len(tick),
        "trajectories": len(trajs),
        "preset": args.preset,
        "solver": args.solver,
        "plant": plants.name if plants is not None else "kinematic",
        "violation_kinds": kinds,
        "output_check_rejections": counters.get("violations", 0),
        "infeasible": counters.get("infeasible", 0),
        "hold_ticks": counters.get("hold_ticks", 0),
        "min_proxy_distance_m": round(min(r.min_proxy_distance for r in results), 5),
        "ticks_500hz": len(tick500),
        "tick_500hz_p99_ms": round(p99_500, 4),
        "missed_500hz": missed,
        "missed_500hz_fraction": round(missed_frac, 5),
    }
    if plants is not None:
        clamped: dict[str, int] = {}
        for r in results:
            for k, n in (r.plant_counters or {}).items():
                clamped[k] = clamped.get(k, 0) + n
        out[f"{plants.name}_counters"] = clamped  # anything the plant clamped or rejected (nothing expected)
    print(json.dumps(out))
    sys.stdout.flush()


if __name__ == "__main__":
    main()
