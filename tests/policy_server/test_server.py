"""The detached policy server in-process: anchoring, supersede, off-loop inference, warm-up, expiry, errors."""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any, ClassVar

import numpy as np
import pytest
import zenoh

from common import action_layout as al
from common.keys import Keys
from common.schemas import ActionChunk, ObservationWindow, PolicyMeta
from common.service import query_health
from services.policy_server import backend as backend_mod
from services.policy_server.backend import BackendConfig, BackendMeta
from services.policy_server.config import PolicyServerConfig
from services.policy_server.server import run
from tests.conftest import free_port
from tests.harness import client_config, router, running, wait_for
from tests.messages import examples

pytestmark = pytest.mark.integration


class GatedBackend:
    """A test backend whose inference blocks until released (named fake; no model)."""

    instances: ClassVar[list[GatedBackend]] = []

    def __init__(self, options: dict[str, Any]) -> None:
        self._meta = BackendMeta(model_id="gated", obs_spec={"rgb/head": (6, 8, 3)})
        self.gate = threading.Event()
        self.warmed = threading.Event()
        self.calls: list[int] = []
        self.fail = bool(options.get("fail", False))
        self.warmup_gate = threading.Event()
        if not options.get("hold_warmup", False):
            self.warmup_gate.set()
        GatedBackend.instances.append(self)

    @property
    def meta(self) -> BackendMeta:
        return self._meta

    def warmup(self) -> None:
        self.warmup_gate.wait(10)
        self.warmed.set()

    def reset(self) -> None:
        pass

    def infer(self, obs: ObservationWindow) -> np.ndarray:
        self.calls.append(obs.request_id)
        self.gate.wait(10)
        if self.fail:
            raise RuntimeError("backend exploded")
        a = np.zeros((32, 23))
        a[:, al.LEFT_ROT6D] = a[:, al.RIGHT_ROT6D] = [1, 0, 0, 0, 1, 0]
        return a


@pytest.fixture(autouse=True)
def _register(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(backend_mod.BACKENDS, "gated", f"{__name__}:GatedBackend")
    GatedBackend.instances.clear()


def _obs(request_id: int, anchor: int = 150) -> ObservationWindow:
    o = examples()["ObservationWindow"]
    return o.model_copy(
        update={
            "request_id": request_id,
            "anchor_ns": anchor,
            "timestamps_ns": np.array([anchor - 50, anchor]),
            "deadline_ns": anchor + 10**9,
        }
    )


class Client:
    def __init__(self, s: zenoh.Session, keys: Keys, client: str = "bridge") -> None:
        from common import codec

        self.codec = codec
        self.pub = s.declare_publisher(keys.policy_obs(client))
        self.replies: list[ActionChunk] = []
        self.sub = s.declare_subscriber(keys.policy_actions(client), self._on)

    def _on(self, sample: zenoh.Sample) -> None:
        self.replies.append(self.codec.decode(sample.payload.to_bytes(), ActionChunk))

    def send(self, obs: ObservationWindow) -> None:
        self.pub.put(self.codec.encode(obs))


def _cfg(port: int, **opts: Any) -> PolicyServerConfig:
    return PolicyServerConfig(zenoh=client_config(port), backend=BackendConfig(name="gated", options=opts))


async def _live(s: zenoh.Session, keys: Keys) -> bool:
    replies = await asyncio.to_thread(lambda: list(s.liveliness().get(keys.live("policy_server"), timeout=1.0)))
    return any(r.ok is not None for r in replies)


async def test_actions_anchored_to_observation_time_not_server_clock() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router(port) as rs:
        async with running("policy_server", _cfg(port), run, live=False):
            await wait_for(lambda: GatedBackend.instances and GatedBackend.instances[0].warmed.is_set())
            c = Client(rs, keys)
            b = GatedBackend.instances[0]
            b.gate.set()
            anchor = 10**12  # an anchor far from any host clock: only the anchor matters
            c.send(_obs(1, anchor))
            await wait_for(lambda: len(c.replies) == 1)
            r = c.replies[0]
            assert r.request_id == 1 and r.anchor_ns == anchor and r.model_id == "gated"
            assert r.dt_ns == 50_000_000
            assert list(r.times_ns()[:3]) == [anchor + 50_000_000, anchor + 100_000_000, anchor + 150_000_000]
            assert {"queue_ms", "infer_ms", "total_ms"} <= r.timings_ms.keys()


async def test_newer_request_supersedes_queued_one_and_health_answers_during_inference() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router(port) as rs:
        async with running("policy_server", _cfg(port), run, live=False):
            await wait_for(lambda: GatedBackend.instances and GatedBackend.instances[0].warmed.is_set())
            b = GatedBackend.instances[0]
            c = Client(rs, keys)
            c.send(_obs(1))
            await wait_for(lambda: b.calls == [1])  # request 1 in flight, inference blocked
            for rid in (2, 3, 4):
                c.send(_obs(rid))
            # health and metadata are answered while inference runs (it is off the event loop)
            t0 = time.monotonic()
            await wait_for(
                lambda: (
                    (h := query_health(rs, keys, "policy_server", 1.0)) is not None
                    and h.counters.get("requests", 0) == 4
                )
            )
            h = await asyncio.to_thread(query_health, rs, keys, "policy_server", 1.0)
            assert h is not None and h.counters["requests_superseded"] == 2
            assert time.monotonic() - t0 < 5
            from common import codec

            metas = await asyncio.to_thread(
                lambda: [
                    codec.decode(r.ok.payload.to_bytes(), PolicyMeta)
                    for r in rs.get(keys.policy_meta, timeout=1.0)
                    if r.ok
                ]
            )
            assert metas and metas[0].ready and metas[0].obs_spec["rgb/head"] == [6, 8, 3]
            b.gate.set()
            await wait_for(lambda: len(c.replies) == 2)
            assert [r.request_id for r in c.replies] == [1, 4]  # 2 and 3 were superseded by 4
            assert b.calls == [1, 4]


async def test_liveliness_only_after_warmup() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router(port) as rs:
        async with running("policy_server", _cfg(port, hold_warmup=True), run, live=False):
            await wait_for(lambda: bool(GatedBackend.instances))
            await asyncio.sleep(0.3)
            assert not await _live(rs, keys)
            GatedBackend.instances[0].warmup_gate.set()
            deadline = time.monotonic() + 5
            while not await _live(rs, keys):
                assert time.monotonic() < deadline
                await asyncio.sleep(0.05)


async def test_backend_failure_is_answered_with_error_and_server_survives() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router(port) as rs:
        async with running("policy_server", _cfg(port, fail=True), run, live=False) as rt:
            await wait_for(lambda: GatedBackend.instances and GatedBackend.instances[0].warmed.is_set())
            b = GatedBackend.instances[0]
            b.gate.set()
            c = Client(rs, keys)
            c.send(_obs(1))
            c.send(_obs(2))
            await wait_for(lambda: len(c.replies) >= 1)
            assert c.replies[0].status == "error" and "backend exploded" in c.replies[0].error
            assert rt.counters["infer_errors"] >= 1


async def test_request_past_its_budget_is_expired_not_inferred() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router(port) as rs:
        async with running("policy_server", _cfg(port), run, live=False):
            await wait_for(lambda: GatedBackend.instances and GatedBackend.instances[0].warmed.is_set())
            b = GatedBackend.instances[0]
            c = Client(rs, keys)
            c.send(_obs(1))
            await wait_for(lambda: b.calls == [1])
            tight = _obs(2).model_copy(update={"deadline_ns": 150 + 50_000_000})  # 50 ms budget
            c.send(tight)
            await asyncio.sleep(0.3)  # request 2 waits behind the blocked inference past its budget
            b.gate.set()
            await wait_for(lambda: len(c.replies) == 2)
            assert c.replies[1].request_id == 2 and c.replies[1].status == "expired"
            assert b.calls == [1]


def test_unknown_backend_lists_valid_ones() -> None:
    from common.errors import ConfigError

    with pytest.raises(ConfigError, match=r"unknown policy backend 'nope'; valid: .*'scripted'"):
        backend_mod.make_backend(BackendConfig(name="nope"))


def test_scripted_backend_is_smooth_and_time_consistent() -> None:
    sb = backend_mod.make_backend(BackendConfig(name="scripted", options={"obs_spec": {"rgb/head": (6, 8, 3)}}))
    o1 = _obs(1, anchor=10**9)
    a1 = sb.infer(o1)
    o2 = _obs(2, anchor=10**9 + 100_000_000)
    a2 = sb.infer(o2)
    assert a1.shape == (32, 23) and np.isfinite(a1).all()
    # overlapping chunks agree exactly: the motion is a function of robot time
    np.testing.assert_allclose(a1[2:], a2[:-2], atol=1e-12)
    T_l, _, _look, _w = al.unpack(a1)
    assert np.all(np.linalg.norm(np.diff(T_l[:, :3, 3], axis=0), axis=1) < 0.05)  # < 1 m/s at 20 Hz
    with pytest.raises(Exception, match="observation lacks rgb/wrist_left"):
        backend_mod.make_backend(BackendConfig(name="scripted")).infer(o1)
