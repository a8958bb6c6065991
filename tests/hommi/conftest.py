"""Policy tests: offline, single-threaded, tiny models; one random-init tiny checkpoint per session.

Without the ``policy`` extra (torch, timm, safetensors, diffusers) the whole folder is skipped at collection.
"""

from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")

_POLICY_DEPS = ("torch", "timm", "safetensors")
if any(importlib.util.find_spec(m) is None for m in _POLICY_DEPS):
    collect_ignore_glob = ["test_*.py"]
else:
    import torch

    from hommi.config import PolicyConfig, get_config
    from hommi.make_checkpoint import make_random_checkpoint

    torch.set_num_threads(1)  # the test machine's cores are shared; more threads only add contention

    @pytest.fixture(scope="session")
    def tiny() -> PolicyConfig:
        return get_config("tiny")

    @pytest.fixture(scope="session")
    def tiny_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
        return make_random_checkpoint("tiny", tmp_path_factory.mktemp("ckpt") / "tiny", seed=0)
