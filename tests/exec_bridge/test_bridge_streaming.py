"""Bridge logic with streamed observations: frames streamed as they arrive, requests naming them, fallbacks."""

from __future__ import annotations

import cv2
import numpy as np

from common.schemas import ActionChunk, PolicyFrame
from services.exec_bridge.bridge import ExecBridge, policy_input
from services.exec_bridge.config import CameraInput, ExecBridgeConfig
from tests.exec_bridge.synth import DT, MS, frame_at, meta, state_at

LAT = 30 * MS
SPEC = {"rgb/head": [8, 8, 3], "pointmap/head": [4, 4, 3]}  # frames are 16x16: resized and downsampled


class Counters(dict):
    def __call__(self, name: str, n: int = 1) -> None:
        self[name] = self.get(name, 0) + n


def make(**kw: object) -> tuple[ExecBridge, Counters]:
    kw.setdefault("inputs", ["rgb/head", "pointmap/head"])
    cfg = ExecBridgeConfig(
        cameras={"head": CameraInput(timestamp="receive", latency_ms=30.0)},
        **kw,  # type: ignore[arg-type]
    )
    c = Counters()
    return ExecBridge(cfg, c), c


def feed(b: ExecBridge, t0: int, t1: int, now: int | None = None) -> list[PolicyFrame]:
    """States every 10 ms and head frames every 50 ms captured in [t0, t1], delivered 30 ms later."""
    out = []
    for t in range(t0, t1 + 1, 10 * MS):
        b.on_state(state_at(t + LAT, t // (10 * MS)))
    for t in range(t0, t1 + 1, DT):
        for kind in ("rgb", "pointmap"):
            f = frame_at("head", kind, t, LAT, t // DT)
            f = f.model_copy(update={"data": _texture(f.data, t // DT)})
            pf = b.on_frame(kind, f, now if now is not None else t + LAT)
            if pf is not None:
                out.append(pf)
    return out


def _texture(a: np.ndarray, seq: int) -> np.ndarray:
    """Frames with structure, so resizing and downsampling are not trivially the identity."""
    g = np.add.outer(np.arange(a.shape[0]), np.arange(a.shape[1])) + seq
    if a.dtype == np.uint8:
        return np.repeat((g % 256).astype(np.uint8)[..., None], 3, axis=2)
    out = a.copy()
    out[..., 0] = g
    return out


def test_frames_stream_as_they_arrive_and_requests_name_them() -> None:
    b, c = make()
    feed(b, 0, 400 * MS)  # before the handshake: nothing to stream to
    b.set_policy(True, meta(SPEC), 0)
    frames = feed(b, 450 * MS, 1000 * MS)
    assert len(frames) == 2 * 12 and c["frames_streamed"] == 24
    pf = next(f for f in frames if f.input == "rgb/head" and f.seq == 19)
    src = _texture(frame_at("head", "rgb", 950 * MS, LAT, 19).data, 19)
    np.testing.assert_array_equal(pf.data, cv2.resize(src, (8, 8), interpolation=cv2.INTER_AREA))
    assert pf.t_ns == 950 * MS and pf.encoding == "rgb8" and pf.client_id == "bridge"
    pm = next(f for f in frames if f.input == "pointmap/head" and f.seq == 19)
    assert pm.data.shape == (4, 4, 3) and pm.encoding == "xyz32f"
    req = b.make_request(1000 * MS + LAT)
    assert req is not None, dict(c)
    assert req.rgb == {} and req.pointmaps == {}
    assert {k: v.tolist() for k, v in req.frame_refs.items()} == {"rgb/head": [19, 20], "pointmap/head": [19, 20]}
    assert req.capture_ns["head"].tolist() == [950 * MS, 1000 * MS] and "head" in req.T_odom_camera


def test_streamed_frames_are_the_bytes_an_inline_window_holds() -> None:
    s, _ = make()
    i, _ = make(obs_frames="inline")
    s.set_policy(True, meta(SPEC), 0)
    i.set_policy(True, meta(SPEC), 0)
    frames = {(f.input, f.seq): f.data for f in feed(s, 0, 600 * MS)}
    feed(i, 0, 600 * MS)
    rs, ri = s.make_request(630 * MS), i.make_request(630 * MS)
    assert rs is not None and ri is not None and ri.frame_refs == {}
    for name, group in (("rgb/head", ri.rgb), ("pointmap/head", ri.pointmaps)):
        got = np.stack([frames[(name, int(q))] for q in rs.frame_refs[name]])
        assert got.tobytes() == group["head"].tobytes()
    f = frame_at("head", "rgb", 0, LAT, 0).model_copy(update={"data": np.zeros((16, 16, 3), np.uint8)})
    assert policy_input("rgb", f, [16, 16, 3]) is f.data  # already the policy's size: not copied


def test_depth_serves_the_pointmap_input_bit_for_bit() -> None:
    """A bridge subscribed to the head depth sends the same pointmap input as one subscribed to the pointmap."""
    from common.pointmap import depth_to_pointmap
    from common.schemas import CameraFrame

    def run(source: str) -> tuple[list[PolicyFrame], object]:
        b, _ = make(inputs=["rgb/head", f"{source}/head"])
        b.set_policy(True, meta(SPEC), 0)
        out = []
        for seq, t in enumerate(range(0, 400 * MS, DT)):
            b.on_state(state_at(t + LAT, seq))
            rgb = frame_at("head", "rgb", t, LAT, seq)
            d = (np.add.outer(np.arange(16), np.arange(16)) * 0.1 + 1 + seq).astype(np.float32)
            d[3, 3] = 0.0
            K = rgb.intrinsics
            enc, data = ("depth32f", d) if source == "depth" else ("xyz32f", depth_to_pointmap(d, K))
            f = CameraFrame(**{**rgb.__dict__, "encoding": enc, "data": data})
            for kind, fr in (("rgb", rgb), (source, f)):
                pf = b.on_frame(kind, fr, t + LAT)
                if pf is not None:
                    out.append(pf)
        return out, b.make_request(400 * MS)

    (fd, rd), (fp, rp) = run("depth"), run("pointmap")
    assert [f.input for f in fd] == [f.input for f in fp] and any(f.input == "pointmap/head" for f in fd)
    assert all(a.data.tobytes() == b.data.tobytes() for a, b in zip(fd, fp, strict=True))
    assert rd is not None and rp is not None and rd.frame_refs.keys() == rp.frame_refs.keys()


def test_frames_from_before_the_handshake_go_inline() -> None:
    b, c = make()
    feed(b, 0, 900 * MS)
    b.set_policy(True, meta(SPEC), 0)
    feed(b, 950 * MS, 950 * MS)  # only the newest frame is streamed
    req = b.make_request(950 * MS + LAT)
    assert req is not None and req.frame_refs == {} and req.rgb["head"].shape == (2, 8, 8, 3)
    assert c["obs_inline_not_streamed"] == 2
    # a new server (liveliness) holds none of the frames streamed to the old one
    b.set_policy(True, meta(SPEC, horizon=16), 0)
    assert b.streamed == {}


def test_missing_frames_reply_sends_frames_inline_for_a_while() -> None:
    b, c = make(inline_fallback_s=0.5)
    b.set_policy(True, meta(SPEC), 0)
    feed(b, 0, 1000 * MS)
    now = 1000 * MS + LAT
    req = b.make_request(now)
    assert req is not None and req.frame_refs
    b.request_sent(req, now)
    miss = ActionChunk(
        client_id="bridge",
        request_id=req.request_id,
        model_id="synthetic",
        anchor_ns=req.anchor_ns,
        dt_ns=DT,
        actions=np.zeros((0, 23)),
        status="missing_frames",
        error="rgb/head seq [19] never arrived",
    )
    assert not b.on_reply(miss, now + 5 * MS)
    assert c["inline_fallbacks"] == 1 and c["replies_missing_frames"] == 1
    # within the fallback: frames are not streamed and the request carries them
    frames = feed(b, 1050 * MS, 1400 * MS, now=now + 100 * MS)
    assert frames == []
    req2 = b.make_request(1400 * MS + LAT)
    assert req2 is not None and req2.frame_refs == {} and req2.rgb["head"].shape == (2, 8, 8, 3)
    # after it: streamed again, and named once both steps were streamed
    feed(b, 1450 * MS, 1600 * MS, now=now + 600 * MS)
    b.in_flight = None
    req3 = b.make_request(1600 * MS + LAT)
    assert req3 is not None and set(req3.frame_refs) == {"rgb/head", "pointmap/head"}


def test_jpeg_streaming_for_slow_links() -> None:
    b, _ = make(stream_jpeg_quality=90)
    b.set_policy(True, meta({"rgb/head": [16, 16, 3]}), 0)
    frames = feed(b, 0, 100 * MS)
    rgb = [f for f in frames if f.input == "rgb/head"]
    assert rgb and all(f.encoding == "jpeg" and f.data.ndim == 1 for f in rgb)
    img = cv2.cvtColor(cv2.imdecode(rgb[0].data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    src = _texture(frame_at("head", "rgb", 0, LAT, 0).data, 0)
    assert img.shape == (16, 16, 3) and np.abs(img.astype(int) - src).mean() < 4
