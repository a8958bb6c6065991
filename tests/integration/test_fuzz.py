"""Fuzz: random bytes and mutated valid messages on every key a service subscribes to never crash it, and
whatever does not decode is counted as rejected."""

from __future__ import annotations

import random
import time

import pytest

from common import codec
from common.keys import Keys
from common.service import query_health
from tests.conftest import free_port
from tests.integration.procs import proc, router_proc, service_args, session
from tests.messages import examples

pytestmark = pytest.mark.integration

SERVICES = {
    "policy_server": ("services.policy_server", ()),
    "exec_bridge": ("services.exec_bridge", ()),
    "wbc": ("services.wbc", ()),
    "sim": (
        "services.sim",
        ("cameras.head.enabled=false", "cameras.wrist_left.enabled=false", "cameras.wrist_right.enabled=false"),
    ),
}
N_RANDOM = 40
N_MUTATED = 40


def _valid_payload(schema: str) -> bytes:
    ex = {type(m).SCHEMA: m for m in examples().values()}
    return codec.encode(ex[schema])


def _mutate(payload: bytes, rng: random.Random) -> bytes:
    b = bytearray(payload)
    op = rng.randrange(3)
    if op == 0:  # flip a few bytes
        for _ in range(rng.randint(1, 8)):
            i = rng.randrange(len(b))
            b[i] = rng.randrange(256)
        return bytes(b)
    if op == 1:  # truncate
        return bytes(b[: rng.randrange(len(b))])
    return bytes(b) + bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))  # trailing junk


def _wait_health(s, keys, name, timeout=30.0):  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        h = query_health(s, keys, name, timeout=1.0)
        if h is not None and h.streams:
            return h
        time.sleep(0.1)
    raise TimeoutError(f"{name} never answered health")


@pytest.mark.parametrize("name", sorted(SERVICES))
def test_garbage_on_every_subscribed_key_is_rejected_and_counted(name: str) -> None:
    module, sets = SERVICES[name]
    port = free_port()
    keys = Keys("rby1")
    rng = random.Random(1234)
    with router_proc(port), session(port) as s, proc(service_args(module, port, *sets)) as p:
        h0 = _wait_health(s, keys, name)
        targets = {n: st for n, st in h0.streams.items() if st.key and n != "clock"}
        assert targets, "the service subscribes to nothing?"
        pubs = {n: s.declare_publisher(st.key.replace("*", "fuzz")) for n, st in targets.items()}
        sent_invalid = {}
        for n, st in targets.items():
            valid = _valid_payload(st.schema_name)
            count = 0
            for _ in range(N_RANDOM):
                pubs[n].put(bytes(rng.randrange(256) for _ in range(rng.randint(0, 300))))
                count += 1
            for _ in range(N_MUTATED):
                m = _mutate(valid, rng)
                try:
                    codec.decode(m, type(next(e for e in examples().values() if st.schema_name == type(e).SCHEMA)))
                except Exception:
                    count += 1
                pubs[n].put(m)
            sent_invalid[n] = count
        deadline = time.monotonic() + 20
        while True:
            h = query_health(s, keys, name, timeout=1.0)
            assert p.poll() is None, f"{name} crashed: {p.stderr.read().decode()[-2000:] if p.stderr else ''}"
            if h is not None and all(
                h.streams[n].rejected - h0.streams[n].rejected >= sent_invalid[n] for n in targets
            ):
                break
            assert time.monotonic() < deadline, f"rejections not counted: {h}"
            time.sleep(0.1)
        for n in targets:
            assert h.streams[n].rejected - h0.streams[n].rejected == sent_invalid[n]
        assert p.poll() is None
