"""Policy tests: offline, single-threaded, tiny models; one random-init tiny checkpoint per session."""

from __future__ import annotations

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402
import torch  # noqa: E402

from services.policy_server.hommi.config import PolicyConfig, get_config  # noqa: E402
from services.policy_server.hommi.make_checkpoint import make_random_checkpoint  # noqa: E402

torch.set_num_threads(1)  # the test machine's cores are shared; more threads only add contention


@pytest.fixture(scope="session")
def tiny() -> PolicyConfig:
    return get_config("tiny")


@pytest.fixture(scope="session")
def tiny_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_random_checkpoint("tiny", tmp_path_factory.mktemp("ckpt") / "tiny", seed=0)
