"""``make bench-ingest`` prints its JSON line (small recording; the real one is 1920x1440, see the README)."""

from __future__ import annotations

import json

import pytest

from hommi.data.ingest import bench


@pytest.mark.integration
def test_bench_prints_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert bench.main(["--duration", "1.5", "--size", "320", "240", "--workers", "1"]) == 0
    line = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for k in ("realtime_factor", "decode_only_realtime_factor", "frames_per_s", "ratio", "workers"):
        assert k in line and line[k] > 0
    assert line["bench"] == "ingest"
