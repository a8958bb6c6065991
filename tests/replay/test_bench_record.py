"""The recorder bench's deployment rows on a small synthetic recording (shape and byte identity; no timings)."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.recorder import bench
from tests.replay.synth import KEYS, lockstep_items, write

pytestmark = pytest.mark.replay


def test_deployment_rows_leave_out_the_clock_and_read_back_the_recorded_bytes(tmp_path: Path) -> None:
    src = write(tmp_path / "src.mcap", lockstep_items(100))
    pairs, span_s = bench.deployment_messages(src)
    assert pairs and all(not m.key.startswith(KEYS.clock) for m, _ in pairs)
    assert span_s == pytest.approx(0.99)  # 100 states 10 ms apart, robot time
    row = bench.bench_from_file(src, tmp_path, repeats=1)
    assert row["byte_identical"] is True and row["messages"] == len(pairs)
    assert "clock" not in row["topic_hz"] and row["topic_hz"]["state/robot"] == pytest.approx(101, abs=1)
    z = bench.bench_zstd(tmp_path / "dep-True-zstd.mcap", row["robot_s"], repeats=1)
    assert z["chunks"] >= 1 and set(z["file_mb_per_s"]) == set(z["compress_cores"])


def test_the_live_schedule_keeps_a_message_without_a_stamp_in_file_order() -> None:
    from recording.writer import Received

    def r(key: str) -> Received:
        return Received(key, b"", 0)

    pairs = [(r(KEYS.robot_state), 1_000), (r(KEYS.policy_meta), 9_000_000_000_000), (r(KEYS.robot_state), 2_000)]
    sched = bench._schedule(pairs)
    assert [t for _, t in sched] == [1_000, 1_000, 2_000]
    assert [m.key for m, _ in sched] == [KEYS.robot_state, KEYS.policy_meta, KEYS.robot_state]
