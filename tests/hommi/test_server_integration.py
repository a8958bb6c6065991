"""The policy_server serving the tiny hommi checkpoint over zenoh: metadata, and actions for a window."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest
import zenoh

from common import codec
from common.action_layout import unpack
from common.keys import Keys
from common.schemas import ActionChunk, ObservationWindow, PolicyMeta
from hommi.config import get_config
from hommi.synthetic import synthetic_window
from services.policy_server.backend import BackendConfig
from services.policy_server.config import PolicyServerConfig
from services.policy_server.server import run
from tests.conftest import free_port
from tests.harness import client_config, router, running, wait_for

pytestmark = pytest.mark.integration


async def test_policy_server_answers_with_the_hommi_backend(tiny_checkpoint: Path) -> None:
    port = free_port()
    keys = Keys("rby1")
    cfg = PolicyServerConfig(
        zenoh=client_config(port),
        backend=BackendConfig(name="hommi", options={"checkpoint": str(tiny_checkpoint), "seed": 0}),
    )
    replies: list[ActionChunk] = []
    with router(port) as rs:
        async with running("policy_server", cfg, run, live=False):

            def metas() -> list[PolicyMeta]:
                return [
                    codec.decode(r.ok.payload.to_bytes(), PolicyMeta)
                    for r in rs.get(keys.policy_meta, timeout=1.0)
                    if r.ok
                ]

            await wait_for(lambda: any(m.ready for m in metas()), timeout=60)
            meta = (await asyncio.to_thread(metas))[0]
            assert meta.backend == "hommi" and meta.obs_spec["pointmap/head"] == [32, 32, 3]
            assert meta.obs_spec["obs_dt_ns"] == [50_000_000]

            def on_reply(sample: zenoh.Sample) -> None:
                replies.append(codec.decode(sample.payload.to_bytes(), ActionChunk))

            sub = rs.declare_subscriber(keys.policy_actions("bridge"), on_reply)
            obs: ObservationWindow = synthetic_window(get_config("tiny").model, seed=2).model_copy(
                update={"client_id": "bridge", "request_id": 1, "deadline_ns": 10**15}
            )
            rs.declare_publisher(keys.policy_obs("bridge")).put(codec.encode(obs))
            await wait_for(lambda: len(replies) == 1, timeout=30)
            sub.undeclare()
    r = replies[0]
    assert r.request_id == 1 and r.anchor_ns == obs.anchor_ns and r.model_id.startswith("hommi:tiny")
    assert r.actions.shape == (32, 23) and np.isfinite(r.actions).all()
    T_left = unpack(r.actions)[0]
    assert np.linalg.norm(T_left[0, :3, 3] - obs.ee_left[-1, :3]) < 1.5
