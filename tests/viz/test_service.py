"""The live viewer service: config rules, latest-only slots, and the real process against a fake robot."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest

from common.config import load_config, read_yaml
from common.errors import ConfigError
from common.keys import Keys
from common.service import query_health
from services.viz.config import VizConfig
from services.viz.live import stream_table
from services.viz.slots import Slot
from tests.conftest import free_port
from tests.integration.procs import REPO, FakeRobot, proc, router_proc, service_args, session

KEYS = Keys("rby1")


def test_the_viewer_refuses_to_join_the_lockstep_clock() -> None:
    with pytest.raises(ConfigError, match=r"viz\.clock: wall"):
        load_config(VizConfig, "viz", overrides=["clock=lockstep"], env={})


def test_every_deployment_file_configures_the_viewer() -> None:
    for f in sorted((REPO / "deploy").glob("*.yaml")):
        cfg = load_config(VizConfig, "viz", f, env={})
        assert cfg.clock == "wall", f.name
    assert read_yaml(REPO / "deploy" / "lockstep.yaml")["common"]["clock"] == "lockstep"


def test_streams_are_latest_only_except_targets_and_chunks() -> None:
    table = {name: (key, depth) for name, key, _, depth in stream_table(KEYS, VizConfig())}
    assert table["state"] == (KEYS.robot_state, 1)
    assert table["depth_head"] == (KEYS.camera("head", "depth"), 1)
    assert table["rgb_wrist_left"][1] == 1
    assert table["target"][1] == 16 and table["chunk"] == (f"{KEYS.prefix}/policy/actions/*", 16)


def test_a_slot_keeps_the_newest_and_counts_what_it_dropped() -> None:
    s = Slot("x", depth=2)
    for i in range(5):
        s.put("k", bytes([i]))
    assert [x.payload for x in s.take()] == [b"\x03", b"\x04"]
    assert (s.received, s.dropped, s.taken) == (5, 3, 2)
    assert s.take() == []
    with pytest.raises(ValueError, match="depth"):
        Slot("y", depth=0)


@pytest.mark.integration
def test_the_service_draws_a_live_robot_counts_rejects_and_prints_its_address(tmp_path: Path) -> None:
    port, grpc, web = free_port(), free_port(), free_port()
    sets = [
        "bind=127.0.0.1",
        f"grpc_port={grpc}",
        f"web_port={web}",
        "advertise_host=robot-ws",
        "draw.robot=false",
        "health_period_s=0.3",
        f"save={tmp_path / 'live.rrd'}",
    ]
    robot = ("head", "wrist_left")
    with (
        router_proc(port),
        session(port) as s,
        FakeRobot(s, KEYS, cams=robot),
        proc(service_args("services.viz", port, *sets)) as p,
    ):
        deadline = time.monotonic() + 60
        h = None
        while time.monotonic() < deadline:
            h = query_health(s, KEYS, "viz", timeout=1.0)
            if h is not None and h.counters.get("drawn_state", 0) > 5 and h.counters.get("drawn_rgb_head", 0) > 2:
                break
            assert p.poll() is None, p.stderr.read().decode()[-3000:] if p.stderr else ""
            time.sleep(0.3)
        assert h is not None and h.state == "ready", h
        pub = s.declare_publisher(KEYS.scene_status)  # a quiet key: on a busy one a newer sample replaces it
        for _ in range(3):
            pub.put(b"\x93not a message")
        deadline = time.monotonic() + 20
        while h.counters.get("rejected", 0) < 1 and time.monotonic() < deadline:
            time.sleep(0.3)
            h = query_health(s, KEYS, "viz", timeout=1.0) or h
        assert h.counters["rejected"] >= 1
        assert h.metrics["state_received"] > h.counters["drawn_state"]  # 100 Hz in, at most 20 Hz drawn
        pub.undeclare()
        p.terminate()
        p.wait(10)
        err = p.stderr.read().decode() if p.stderr else ""
    url = re.search(r"^viz: open (\S+)$", err, re.M)
    assert url and url.group(1).startswith(f"http://robot-ws:{web}/?url=rerun%2Bhttp%3A%2F%2Frobot-ws%3A{grpc}")
    assert (tmp_path / "live.rrd").stat().st_size > 1000
