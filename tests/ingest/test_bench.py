"""``make bench-ingest`` prints its JSON line (small recording; the real one is 1920x1440, see the README)."""

from __future__ import annotations

import json

import pytest

from hommi.data.ingest import bench


@pytest.mark.integration
def test_bench_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--duration", "1.5", "--size", "320", "240", "--workers", "1", "--rounds", "2"]) == 0
    lines = [json.loads(x) for x in capsys.readouterr().out.strip().splitlines()]
    assert [x["encode_in"] for x in lines] == ["writer", "workers"]  # the same-run baseline first
    for line in lines:
        for k in ("realtime_factor", "decode_only_realtime_factor", "frames_per_s", "ratio", "workers"):
            assert k in line and line[k] > 0
        assert line["bench"] == "ingest" and {"decode", "encode", "write"} <= set(line["cpu_s"])
        # the ratio is the median of the rounds' own ratios (decode-only and ingest timed back to back)
        assert line["rounds"] == 2 and len(line["ratio_rounds"]) == 2 and len(line["loadavg_1m_rounds"]) == 2
        assert line["ratio_min"] <= line["ratio"] <= line["ratio_max"]
        assert line["ratio_min"] == min(line["ratio_rounds"]) and line["ratio_max"] == max(line["ratio_rounds"])
        for k in ("decode_only_gop_realtime_factor", "ratio_gop", "ingest_cpu_per_recording_s", "cpu_ratio"):
            assert line[k] > 0
    assert lines[0]["speedup_vs_writer_encoding"] == 1.0
