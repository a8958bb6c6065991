"""The soak tool's short version (60 s, small cameras): every kind of fault injected, each recovered from, no
stale action executed, no crash, malformed traffic rejected, and a JSON summary with RSS per process."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.integration.procs import REPO, env

pytestmark = pytest.mark.integration


def test_soak_60s_with_periodic_faults() -> None:
    p = subprocess.run(
        [sys.executable, "-m", "deploy.soak", "--duration", "60", "--small", "--fault-every", "8"],
        cwd=REPO,
        env=env(),
        capture_output=True,
        text=True,
        timeout=420,
        check=False,
    )
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("{")]
    assert lines, p.stderr[-3000:]
    s = json.loads(lines[-1])
    assert p.returncode == 0, json.dumps(s)[:3000]
    assert s["stale_executed"] == 0 and s["crashes_total"] == 0 and s["unrecovered"] == [] and s["service_errors"] == 0
    assert all(n >= 1 for n in s["faults"].values()), s["faults"]
    assert s["recoveries"] == s["faults_total"]
    assert s["policy_lost"] >= 2  # the kill and the partition at least (a reset may reconnect first)
    assert s["malformed_rejected"]["exec_bridge"] >= 60 and s["malformed_rejected"]["wbc"] >= 20
    assert s["policy_server"]["requests_unknown_client"] >= 1
    assert s["bridge"]["replies"] >= 100
    for name in ("router", "sim", "wbc", "exec_bridge", "policy_server"):
        assert s["rss"][name]["start_mb"] > 0 and s["rss"][name]["end_mb"] > 0, name
    assert s["proxy"]["partitions"] >= 1 and s["proxy"]["resets_mid_read"] == 1
