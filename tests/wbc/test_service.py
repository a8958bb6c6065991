"""The WBC service over zenoh, in process: lockstep ticks driven by the test as the sim (clock master), a
target and robot states in, one checked command per tick out, health answering with counters and metrics."""

from __future__ import annotations

import asyncio
import threading

import numpy as np
import pytest
import zenoh

from common import codec
from common.keys import Keys
from common.schemas import Clock, ClockAck, RobotCommand
from common.service import query_health
from services.wbc.config import WbcConfig
from services.wbc.ik_model import IkModel
from services.wbc.plant import KinematicPlant
from services.wbc.service import run
from tests.conftest import free_port
from tests.harness import client_config, router, running, wait_for
from tests.wbc.helpers import MS, shifted, target

pytestmark = pytest.mark.integration
PERIOD_NS = 10 * MS


class SimSide:
    """The test's side of the lockstep protocol: publish state and clock, collect acks and commands."""

    def __init__(self, s: zenoh.Session, keys: Keys) -> None:
        self.keys = keys
        self.state_pub = s.declare_publisher(keys.robot_state)
        self.target_pub = s.declare_publisher(keys.wbc_target)
        self.clock_pub = s.declare_publisher(keys.clock)
        self.lock = threading.Lock()
        self.acks: list[int] = []
        self.commands: list[RobotCommand] = []
        self._subs = [
            s.declare_subscriber(keys.clock_ack("wbc"), self._on_ack),
            s.declare_subscriber(keys.robot_command, self._on_cmd),
        ]

    def _on_ack(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.acks.append(codec.decode(sample.payload.to_bytes(), ClockAck).step)

    def _on_cmd(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.commands.append(codec.decode(sample.payload.to_bytes(), RobotCommand))

    async def handshake(self) -> None:
        """The first Clock is a handshake (common.clock.LockstepTicker): acknowledged, no tick, no command."""
        await self._publish_until_acked(0, codec.encode(Clock(t_ns=0, step=0)))

    async def tick(self, step: int, t_ns: int, seqs: dict[str, int]) -> RobotCommand:
        """Publish tick ``step`` (time ``t_ns``) until it is acknowledged (the sim's re-publish rule), return its
        command."""
        await self._publish_until_acked(step, codec.encode(Clock(t_ns=t_ns, step=step, seqs=seqs)))
        await wait_for(lambda: any(c.stamp_ns == t_ns for c in self.commands), timeout=2.0)
        return next(c for c in self.commands if c.stamp_ns == t_ns)

    async def _publish_until_acked(self, step: int, msg: bytes) -> None:
        for _ in range(50):
            self.clock_pub.put(msg)
            try:
                await wait_for(lambda: step in self.acks, timeout=0.2)
                break
            except TimeoutError:
                continue
        else:
            raise TimeoutError(f"tick {step} was never acknowledged")


async def test_service_tracks_a_target_in_lockstep_and_reports_health(ik: IkModel) -> None:
    port = free_port()
    keys = Keys("rby1")
    cfg = WbcConfig(zenoh=client_config(port), clock="lockstep", lockstep_timeout_s=5.0, health_every_ticks=5)
    plant = KinematicPlant(ik)
    s0 = plant.state(0)
    goal_l, goal_r = shifted(s0.ee_left, dz=0.05), shifted(s0.ee_right, dz=0.05)
    with router(port) as rs:
        async with running("wbc", cfg, run) as rt:
            await wait_for(lambda: rt.state == "ready", timeout=30.0)
            sim = SimSide(rs, keys)
            await sim.handshake()
            sent_targets = 0
            for step in range(1, 41):
                t = (step - 1) * PERIOD_NS
                seqs: dict[str, int] = {}
                if (step - 1) % 10 == 0:  # a 10 Hz target stream
                    sent_targets += 1
                    tg = target(sent_targets, t, goal_l, goal_r, look_at=np.array([1.5, 0.3, 0.8]))
                    sim.target_pub.put(codec.encode(tg))
                    seqs[keys.wbc_target] = sent_targets
                st = plant.state(t)
                sim.state_pub.put(codec.encode(st))
                seqs[keys.robot_state] = st.seq
                cmd = await sim.tick(step, t, seqs)
                assert cmd.mode == "track", (step, rt.counters)
                plant.apply(cmd, PERIOD_NS / 1e9)
            final = plant.state(0)
            np.testing.assert_allclose(final.ee_left[:3], goal_l[:3], atol=1e-3)
            np.testing.assert_allclose(final.ee_right[:3], goal_r[:3], atol=1e-3)
            assert plant.neck_q[0] > 0.01  # the head turned toward the look-at point (to the left)
            health = await asyncio.to_thread(query_health, rs, keys, "wbc", 2.0)
            assert health is not None and health.state == "ready"
            assert health.counters["published"] == 40 and health.counters["track_ticks"] == 40
            assert health.counters["targets"] == 4 and health.counters["infeasible"] == 0
            assert health.counters["violations"] == 0 and health.counters["holds"] == 0
            assert health.streams["state"].received >= 40 and health.streams["state"].rejected == 0
            wanted = {"solve_ms_p50", "solve_ms_p99", "track_pos_err_mm_p50", "track_rot_err_deg_p99"}
            assert wanted <= set(health.metrics)
            assert health.metrics["track_pos_err_mm_p99"] < 5.0
            with sim.lock:
                seqs_out = [c.seq for c in sim.commands]
            assert seqs_out == sorted(seqs_out) and len(set(seqs_out)) == len(seqs_out)
