"""Who may reset the robot after a fault, with real zenoh sessions over mTLS against the router process (ACL on):
a FakeRobot-backed RB-Y1 driver faults on an e-stop; after the release, queries on ``reset/rby1`` from the wbc's,
the monitor's and a stranger's certificate get no answer, are counted by the router (denials by who and key; the
stranger's certificate as an unknown subject: zenoh logs no per-message line for it), and leave the
driver in fault with no reset done; the operator's CLI (``python -m services.drivers.rby1.reset``) resets it."""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
import zenoh

from common.keys import Keys
from common.schemas import Health
from common.service import Runtime, query_health
from services.drivers.rby1.config import Rby1DriverConfig
from services.drivers.rby1.reset import main as reset_main
from services.drivers.rby1.reset import send_reset
from services.drivers.rby1.service import run
from tests.conftest import free_port
from tests.drivers import fake_rby1_sdk as fake
from tests.drivers.state_thread import FakeStateThread
from tests.harness import running, wait_for
from tests.net.secure import STRANGER, client_cfg, make_pki, secure_router, secure_session, tls

pytestmark = pytest.mark.integration
KEYS = Keys("rby1")


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_pki(tmp_path_factory.mktemp("pki"))


@contextlib.contextmanager
def _sessions(port: int, pki: Path, names: tuple[str, ...]) -> Iterator[dict[str, zenoh.Session]]:
    out: dict[str, zenoh.Session] = {}
    try:
        for n in names:
            out[n] = secure_session(port, pki, n)
        yield out
    finally:
        for s in out.values():
            s.close()


def _deploy_file(tmp: Path, port: int, pki: Path) -> Path:
    """A deployment file's common section as on the workstation: every identity from certs/{service}.pem."""
    p = tmp / "deploy.yaml"
    t = tls(pki)
    common = {
        "robot_id": "rby1",
        "zenoh": {"mode": "client", "connect": [f"tls/127.0.0.1:{port}"], "tls": t.model_dump()},
    }
    p.write_text(yaml.safe_dump({"common": common}))
    return p


async def test_only_the_operator_can_reset_the_driver(
    tmp_path: Path, pki: Path, mjcf_path: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    port = free_port()
    fake.ROBOTS.clear()
    cfg = Rby1DriverConfig(
        zenoh=client_cfg(port, pki, "rby1"),
        mjcf=str(mjcf_path),
        state_timeout_s=1.0,  # a loaded machine may stall the fake's state thread; the logic is tested elsewhere
        watchdog_s=1.0,
        ramp={"max_step_deg": 5.0},
        grippers={"enabled": False},
    )

    async def main(rt: Runtime, c: Rby1DriverConfig) -> None:
        await run(rt, c, rby=fake)

    def health(s: zenoh.Session, service: str = "rby1") -> Health | None:
        return query_health(s, KEYS, service, 3.0)

    states = FakeStateThread()
    try:
        with secure_router(tmp_path, port, pki), _sessions(port, pki, ("monitor", "wbc", STRANGER)) as ss:
            async with running("rby1", cfg, main):
                mon = ss["monitor"]

                async def state_is(*want: str) -> bool:
                    h = await asyncio.to_thread(health, mon)
                    return h is not None and h.state in want

                async def wait_state(*want: str) -> None:
                    for _ in range(100):
                        if await state_is(*want):
                            return
                        await asyncio.sleep(0.1)
                    raise AssertionError(f"driver never reached {want}")

                await wait_state("ready", "holding")
                robot = fake.ROBOTS[-1]
                robot.emo = fake.EMOState.State.Pressed
                await wait_state("fault")
                robot.emo = fake.EMOState.State.Released
                t_release = robot.t
                await wait_for(lambda: robot.t > t_release + 0.05, timeout=10.0)  # the driver saw the release

                for who in ("wbc", "monitor", STRANGER):
                    got = await asyncio.to_thread(send_reset, ss[who], KEYS, "rby1", 2.0)
                    assert got.health is None and got.error == "" and got.exit_code == 3, who
                h = await asyncio.to_thread(health, mon)
                assert h is not None and h.state == "fault" and h.counters["resets"] == 0
                router_after = await asyncio.to_thread(health, mon, "router")
                assert router_after is not None
                c = router_after.counters
                for who in ("wbc", "monitor"):  # each denial counted by who, what and where
                    assert c.get(f"denied {who} query ingress reset/rby1", 0) >= 1, c
                assert c["acl_unknown_subjects"] >= 1  # the stranger: denied by default, only its link is logged

                deploy = _deploy_file(tmp_path, port, pki)
                rc = await asyncio.to_thread(reset_main, ["--config", str(deploy), "--timeout", "10"])
                line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
                assert rc == 0, line
                assert line["reset"] is True and line["state"] in ("ready", "holding") and line["resets"] == 1
                await wait_state("ready", "holding")
                # ... and with the wbc's certificate the same CLI is refused (no reply: exit 3)
                as_wbc = ["--set", f"zenoh.tls.cert={pki}/wbc.pem", "--set", f"zenoh.tls.key={pki}/wbc.key"]
                rc = await asyncio.to_thread(reset_main, ["--config", str(deploy), "--timeout", "2", *as_wbc])
                line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
                assert rc == 3 and line["reset"] is False and "operator" in line["error"]
    finally:
        states.close()
