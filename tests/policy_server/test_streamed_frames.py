"""Streamed policy inputs: the server's frame store, requests that name their frames, waits and missing frames."""

from __future__ import annotations

import asyncio

import cv2
import numpy as np
import pytest

from common import codec
from common.keys import Keys
from common.schemas import ObservationWindow, PolicyFrame
from services.policy_server.backend import BackendConfig
from services.policy_server.config import PolicyServerConfig
from services.policy_server.frames import FrameStore
from services.policy_server.server import run
from tests.conftest import free_port
from tests.harness import client_config, router, running, wait_for
from tests.messages import examples
from tests.policy_server.test_server import Client, GatedBackend, _register  # noqa: F401 (autouse fixture)


def _cfg(port: int, frame_wait_ms: float) -> PolicyServerConfig:
    return PolicyServerConfig(
        zenoh=client_config(port), backend=BackendConfig(name="gated"), frame_wait_ms=frame_wait_ms
    )


SPEC = {"rgb/head": (6, 8, 3), "pointmap/head": (2, 2, 3)}
MS = 1_000_000


def pf(seq: int, name: str = "rgb/head", client: str = "bridge", t_ns: int | None = None) -> PolicyFrame:
    if name.startswith("rgb"):
        data, enc = np.full(SPEC.get(name, (6, 8, 3)), seq % 256, np.uint8), "rgb8"
    else:
        data, enc = np.full(SPEC[name], float(seq), np.float32), "xyz32f"
    return PolicyFrame(
        client_id=client, input=name, seq=seq, t_ns=t_ns if t_ns is not None else seq * 50 * MS, encoding=enc, data=data
    )


def streamed(request_id: int, seqs: list[int], names: tuple[str, ...] = ("rgb/head",)) -> ObservationWindow:
    o = examples()["ObservationWindow_streamed"]
    return o.model_copy(
        update={
            "request_id": request_id,
            "deadline_ns": o.anchor_ns + 10**9,
            "frame_refs": {n: np.array(seqs, dtype=np.int64) for n in names},
        }
    )


# ---------------------------------------------------------------------------------------------- the store
def test_store_fills_a_window_with_the_named_frames() -> None:
    st = FrameStore(SPEC)
    for s in (3, 4):
        assert st.add(pf(s)) is None and st.add(pf(s, "pointmap/head")) is None
    obs = streamed(1, [3, 4], ("rgb/head", "pointmap/head"))
    assert st.missing(obs) == []
    full = st.fill(obs, st.take(obs))
    assert full.frame_refs == {} and full.rgb["head"][:, 0, 0, 0].tolist() == [3, 4]
    assert full.pointmaps["head"][:, 0, 0, 2].tolist() == [3.0, 4.0]
    # what the backend gets is a valid inline window
    again = codec.decode(codec.encode(full), ObservationWindow)
    assert again.rgb["head"].shape == (2, 6, 8, 3) and not again.frame_refs


def test_store_rejects_what_the_policy_does_not_take_and_bounds_memory() -> None:
    st = FrameStore(SPEC, keep_s=0.2, max_frames=4, max_clients=3)
    assert "not one the policy takes" in (st.add(pf(1, "rgb/wrist_left")) or "")
    bad = PolicyFrame(
        client_id="bridge", input="rgb/head", seq=1, t_ns=0, encoding="rgb8", data=np.zeros((4, 4, 3), np.uint8)
    )
    assert "shape" in (st.add(bad) or "")
    for s in range(10):  # 50 ms apart: 0.2 s keeps 5, max_frames 4
        assert st.add(pf(s)) is None
    assert st.add(pf(1, client="a")) is None and st.add(pf(1, client="b")) is None
    assert "3 clients" in (st.add(pf(1, client="c")) or "")  # "bridge", a, b
    m = st.missing(streamed(1, [5, 9]))
    assert [x.seqs for x in m] == [[5]] and m[0].held == [6, 7, 8, 9]
    assert m[0].text() == "rgb/head seq [5] never arrived (the server holds 6..9)"


def test_store_decodes_jpeg_and_refuses_a_broken_one() -> None:
    st = FrameStore({"rgb/head": (16, 16, 3)})
    img = np.zeros((16, 16, 3), np.uint8)
    img[:, :8, 0] = 200  # a red left half: channel order survives the round trip
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 95])
    assert ok
    st.add(PolicyFrame(client_id="bridge", input="rgb/head", seq=1, t_ns=0, encoding="jpeg", data=buf.reshape(-1)))
    st.add(PolicyFrame(client_id="bridge", input="rgb/head", seq=2, t_ns=1, encoding="jpeg", data=buf.reshape(-1)[:50]))
    obs = streamed(1, [1, 1])
    out = st.fill(obs, st.take(obs)).rgb["head"]
    assert out.shape == (2, 16, 16, 3) and np.abs(out[0].astype(int) - img).mean() < 4
    assert out[0, :, :4, 0].min() > 150 and out[0, :, :4, 2].max() < 50  # red stays red (RGB, not BGR)
    bad = streamed(2, [2, 2])
    with pytest.raises(ValueError, match="JPEG does not decode"):
        st.fill(bad, st.take(bad))


# ---------------------------------------------------------------------------------------------- the server
class FramePub:
    def __init__(self, s, keys: Keys) -> None:  # type: ignore[no-untyped-def]
        self.s, self.keys, self.pubs = s, keys, {}

    def send(self, f: PolicyFrame) -> None:
        key = self.keys.policy_frames(f.client_id, f.input)
        if key not in self.pubs:
            self.pubs[key] = self.s.declare_publisher(key)
        self.pubs[key].put(codec.encode(f))


@pytest.mark.integration
async def test_server_answers_a_request_that_names_its_frames() -> None:
    port = free_port()
    keys = Keys("rby1")
    seen: list[ObservationWindow] = []
    with router(port) as rs:
        async with running("policy_server", _cfg(port, 1500.0), run, live=False):
            await wait_for(lambda: GatedBackend.instances and GatedBackend.instances[0].warmed.is_set())
            b = GatedBackend.instances[0]
            real = b.infer
            b.infer = lambda obs: (seen.append(obs), real(obs))[1]  # type: ignore[method-assign]
            b.gate.set()
            c, fp = Client(rs, keys), FramePub(rs, keys)
            await asyncio.sleep(0.3)  # the server's subscriptions reach the router
            fp.send(pf(3))
            fp.send(pf(4))
            await asyncio.sleep(0.2)
            c.send(streamed(1, [3, 4]))
            await wait_for(lambda: len(c.replies) == 1)
            assert c.replies[0].status == "ok" and seen[0].rgb["head"][:, 0, 0, 0].tolist() == [3, 4]
            assert c.replies[0].timings_ms["frames_wait_ms"] < 100
            # a frame that comes after its request: the request waits for it
            c.send(streamed(2, [4, 5]))
            await asyncio.sleep(0.3)
            assert len(c.replies) == 1
            # meanwhile another client is served: a request waiting for a frame blocks no one
            other = Client(rs, keys, "other")
            await asyncio.sleep(0.2)
            inline = examples()["ObservationWindow"].model_copy(
                update={"client_id": "other", "request_id": 1, "deadline_ns": 10**9}
            )
            other.send(inline)
            await wait_for(lambda: len(other.replies) == 1)
            assert other.replies[0].status == "ok" and len(c.replies) == 1
            fp.send(pf(5))
            await wait_for(lambda: len(c.replies) == 2)
            assert c.replies[1].status == "ok" and seen[-1].rgb["head"][:, 0, 0, 0].tolist() == [4, 5]
            assert c.replies[1].timings_ms["frames_wait_ms"] >= 250


@pytest.mark.integration
async def test_a_frame_that_never_arrives_is_a_clear_missing_frames_reply() -> None:
    port = free_port()
    keys = Keys("rby1")
    with router(port) as rs:
        async with running("policy_server", _cfg(port, 150.0), run, live=False):
            await wait_for(lambda: GatedBackend.instances and GatedBackend.instances[0].warmed.is_set())
            b = GatedBackend.instances[0]
            b.gate.set()
            c, fp = Client(rs, keys), FramePub(rs, keys)
            await asyncio.sleep(0.3)
            fp.send(pf(7))
            await asyncio.sleep(0.2)
            t0 = asyncio.get_running_loop().time()
            c.send(streamed(1, [7, 8]))
            await wait_for(lambda: len(c.replies) == 1)
            waited = asyncio.get_running_loop().time() - t0
            r = c.replies[0]
            assert r.status == "missing_frames" and r.actions.shape[0] == 0 and waited >= 0.14
            assert "rgb/head seq [8] never arrived (the server holds 7..7)" in r.error
            assert b.calls == []  # the backend never saw it


def test_store_hands_windows_as_views_that_later_frames_never_overwrite() -> None:
    from services.policy_server.frames import BLOCK

    st = FrameStore(SPEC, max_frames=64, steps=2)
    held = []
    for s in range(3 * BLOCK + 1):  # across block boundaries: every consecutive pair is still one view
        assert st.add(pf(s)) is None
        if s >= 1:
            obs = streamed(s, [s - 1, s])
            w = st.fill(obs, st.take(obs)).rgb["head"]
            assert w[:, 0, 0, 0].tolist() == [s - 1, s] and w.base is not None and not w.flags.writeable
            held.append((s, w))
    for s in range(3 * BLOCK + 1, 6 * BLOCK):  # many more frames: a view taken earlier keeps its pixels
        st.add(pf(s))
    assert all(w[:, 0, 0, 0].tolist() == [s - 1, s] for s, w in held)
    # evenly spaced arrivals are a strided view; frames in another order are stacked (a copy), same pixels
    obs = streamed(99, [6 * BLOCK - 5, 6 * BLOCK - 3])
    assert st.fill(obs, st.take(obs)).rgb["head"][:, 0, 0, 0].tolist() == [6 * BLOCK - 5, 6 * BLOCK - 3]
    obs = streamed(100, [6 * BLOCK - 1, 6 * BLOCK - 2])
    w = st.fill(obs, st.take(obs)).rgb["head"]
    assert w[:, 0, 0, 0].tolist() == [6 * BLOCK - 1, 6 * BLOCK - 2] and not w.flags.writeable
