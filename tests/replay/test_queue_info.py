"""The bounded queue (drops counted, never blocks, memory bounded) and ``info`` on synthetic recordings."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from common.schemas import RobotState
from recording import info
from recording.writer import Received
from services.recorder.bounded_queue import BoundedQueue
from tests.exec_bridge.synth import state_at
from tests.replay.synth import KEYS, MS, lockstep_items, write

pytestmark = pytest.mark.replay


def _r(key: str, n: int) -> Received:
    return Received(key, b"x" * n, 0)


def test_queue_drops_past_its_message_bound_and_counts_per_key() -> None:
    q = BoundedQueue(max_messages=3, max_bytes=1 << 20)
    assert all(q.put(_r("a", 10)) for _ in range(3))
    assert not q.put(_r("a", 10)) and not q.put(_r("b", 10))
    assert (q.dropped, q.dropped_by_key, q.received, len(q)) == (2, {"a": 1, "b": 1}, 5, 3)
    assert q.get(0) is not None and q.put(_r("b", 10))  # room again


def test_queue_bytes_bound_holds_memory() -> None:
    q = BoundedQueue(max_messages=1000, max_bytes=100)
    accepted = sum(q.put(_r("img", 40)) for _ in range(10))
    assert accepted == 2 and q.bytes == 80 and q.peak_bytes <= 100 and q.dropped == 8
    big = BoundedQueue(max_messages=10, max_bytes=100)
    assert big.put(_r("huge", 500))  # an empty queue takes one oversized item (else it could never be recorded)
    assert not big.put(_r("x", 1))


def test_queue_get_times_out_without_items() -> None:
    q = BoundedQueue(2, 100)
    assert q.get(0.01) is None


def test_info_counts_rates_gaps_and_span(tmp_path: Path) -> None:
    items: list = []  # type: ignore[type-arg]
    for k in range(50):  # 100 Hz state, with one 300 ms hole after message 20
        t = k * 10 * MS + (300 * MS if k > 20 else 0)
        items.append((KEYS.robot_state, state_at(1_000_000_000 + t, k), 5_000_000_000 + t))
    path = write(tmp_path / "i.mcap", items)
    s = info.summarize(path)
    t = s["topics"][KEYS.robot_state]
    assert t["count"] == 50 and t["schema"] == RobotState.SCHEMA
    assert t["max_gap_ms"] == pytest.approx(310.0) and t["max_gap_at_s"] == pytest.approx(0.2)
    assert t["rate_hz"] == pytest.approx(49 / 0.79, abs=1e-3)
    assert s["duration_s"] == pytest.approx(0.79) and s["robot_time"]["duration_s"] == pytest.approx(0.79)
    assert s["complete"] and not s["truncated"]
    assert "max gap" in info.format_table(s)


def test_info_cli_json_on_a_truncated_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    full = write(tmp_path / "full.mcap", lockstep_items(200), chunk_bytes=64 * 1024)
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size * 2 // 3])
    info.main([str(cut), "--json"])
    s = json.loads(capsys.readouterr().out)
    n_full = info.summarize(full)["messages"]
    assert s["truncated"] and not s["complete"] and 0 < s["messages"] < n_full
    with pytest.raises(SystemExit) as e:
        info.main([str(tmp_path / "missing.mcap")])
    assert e.value.code == 2
