"""The WBC service: RobotState (latest) + WbcTarget (fifo) in, RobotCommand out, every tick at ``rate_hz``.

In lockstep the runtime hands out tick ``t`` only once the sim's state for ``t`` has arrived, and the tick is
acknowledged when the loop asks for the next one, so the command for ``t`` is published before looping. The WBC
applies exactly the targets the tick's Clock names (by seq), and when the Clock's episode changes (a sim reset)
it starts over: controller reset, every target of the old episode dropped.
Health: counters of the controller (holds, infeasible, violations, watchdog, ...) plus ``overruns`` (ticks
that started more than a period late), ``no_state`` and ``bad_state``; metrics with windowed solve/step times,
tracking errors and (wall clock) tick lateness, refreshed every ``health_every_ticks``.
"""

from __future__ import annotations

import gc
import logging

from common.keys import Stream
from common.schemas import RobotCommand, RobotState, WbcTarget
from common.service import Runtime
from common.stats import Window
from services.wbc.config import WbcConfig
from services.wbc.controller import COUNTERS, StateError, WholeBodyController

log = logging.getLogger("hommi.wbc")
SERVICE_COUNTERS = ("overruns", "no_state", "bad_state", "published", "episodes")
#: Rejected solutions are logged with what was wrong, the first this many times (the counter counts all).
MAX_VIOLATION_LOGS = 20


async def run(rt: Runtime, cfg: WbcConfig) -> None:
    ctrl = WholeBodyController(cfg)
    states = rt.subscribe("state", rt.keys.robot_state, RobotState, Stream.STATE)
    targets = rt.subscribe("target", rt.keys.wbc_target, WbcTarget, Stream.TARGET)
    out = rt.publisher("command", rt.keys.robot_command, RobotCommand, Stream.COMMAND)
    for name in (*COUNTERS, *SERVICE_COUNTERS):
        rt.count(name, 0)  # every key exists up front: the health thread never sees the dict grow
    pushed = dict.fromkeys(COUNTERS, 0)
    gc.collect()
    gc.freeze()  # model, solver and task objects live forever: keep them out of the GC's scans
    rt.state = "ready"
    log.info(
        "wbc ready",
        extra={
            "rate_hz": cfg.rate_hz,
            "preset": cfg.preset,
            "solver": cfg.solver,
            "collision_pairs": len(ctrl.collision.geom_id_pairs) if ctrl.collision else 0,
        },
    )
    last_error = ""
    logged_violations = 0
    lateness = Window(cfg.stats_window)
    ticker = rt.clock.ticker(cfg.period_ns)
    pending: list[WbcTarget] = []
    episode = 0
    async for tick in ticker:
        if tick.overrun:
            rt.count("overruns")
        if not rt.clock.lockstep:
            lateness.add(tick.late_ns / 1e6)
        if tick.index % cfg.health_every_ticks == 0:
            rt.metrics = {**rt.metrics, **ctrl.metrics(), **lateness.summary("tick_late_ms")}
        pending.extend(targets.drain())
        if rt.clock.lockstep:
            # Use exactly the targets published before this tick (the Clock names their last seq); one the bridge
            # published during this tick may or may not be here yet (zenoh orders samples per key only), so it
            # waits for the next tick, where the Clock's seqs guarantee it. Deterministic however threads race.
            limit = tick.seqs.get(targets.key, -1)
            due = [t for t in pending if t.seq <= limit]
            pending = [t for t in pending if t.seq > limit]
            if tick.episode != episode:
                # A new episode: the targets named here were published during the old one.
                episode = tick.episode
                due = []
                ctrl.reset()
                pushed = dict.fromkeys(COUNTERS, 0)
                rt.count("episodes")
        else:
            due, pending = pending, []
        for tgt in due:
            ctrl.set_target(tgt, received_ns=tick.t_ns)
        state = states.latest
        if state is None:
            rt.count("no_state")
            continue
        try:
            cmd = ctrl.step(state, tick.t_ns)
        except StateError as e:
            rt.count("bad_state")
            if str(e) != last_error:
                last_error = str(e)
                rt.error(f"unusable robot state: {e}")
            continue
        out.put(cmd)
        rt.count("published")
        info = ctrl.last_info
        if info is not None and info.violations and logged_violations < MAX_VIOLATION_LOGS:
            logged_violations += 1
            log.warning(
                "output check rejected the solution: holding",
                extra={"t_ns": tick.t_ns, "violations": list(info.violations)},
            )
        for k, n in ctrl.counters.items():
            if n != pushed[k]:
                rt.count(k, n - pushed[k])
                pushed[k] = n
        rt.state = "holding" if cmd.mode == "hold" else "ready"
