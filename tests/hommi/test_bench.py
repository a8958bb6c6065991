"""The latency benchmark prints one JSON line per measurement in the agreed format."""

from __future__ import annotations

import json

import pytest
import torch

from services.policy_server.bench import main


def test_bench_prints_the_output_contract(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--iters", "3", "--warmup", "1", "--threads", "1"]) == 0
    lines = [json.loads(s) for s in capsys.readouterr().out.splitlines()]
    tiny = [x for x in lines if x["config"] == "tiny"]
    assert len(tiny) == 1
    line = tiny[0]
    assert line["bench"] == "policy" and line["device"] == "cpu" and line["mode"] == "eager"
    assert 0 < line["p50_ms"] <= line["p99_ms"]
    assert line["iters"] == 3 and line["ddim_steps"] == 16
    if not torch.cuda.is_available():
        assert len(lines) == 1  # hommi runs only where CUDA is available


def test_unknown_modes_fail_loudly(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--configs", "tiny", "--modes", "warp", "--iters", "1"]) == 1
    assert json.loads(capsys.readouterr().out)["error"] == "unknown mode"
