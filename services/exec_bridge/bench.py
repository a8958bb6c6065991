"""Bridge benchmarks (``make bench-bridge``), one JSON object per line.

1. ``bridge_transport``: request-to-reply time of a full observation (two 224x224 wrist RGB, 512x512 head RGB, a
   32x32 head pointmap, proprioception; 2 steps) answered by a zero-time backend on localhost. ``ours`` is the
   streaming design over a direct link: each policy input is streamed to the server as it is captured (a
   ``PolicyFrame`` per input and step, outside the timed span, as the bridge does when a frame arrives), the
   timed request names its frames and carries only proprioception and poses, and bridge and policy server are
   zenoh peers connected to each other (the server listens on its own endpoint) as well as to the router. The
   baseline, in the same run, is openpi-style: websocket + openpi-client's msgpack-numpy codec, the whole
   observation in one binary frame per request and per reply. Both include encoding, transport and decoding on
   both sides.
2. ``bridge_transport_routed``: the streaming design through the router (the multi-host / mTLS deployment).
   ``bridge_transport_inline``: the frames inside each request, through the router (our inline design, the
   bridge's fallback).

   Cadence (``bench_transport``, ``schedule``): the four designs (direct, routed, inline, websocket baseline) take
   turns, one request period each, in a fresh random order every round, so none is always first or always
   behind another's traffic, and each sees one bridge's load, as in a deployment. In a streamed period the
   frames arrive as a real bridge streams them: per camera (20 Hz; head RGB and pointmap together) the newest
   named frame arrived ``d`` before the request, ``d`` uniform in [0, 50) ms independently per camera (the 10 Hz
   request tick has an arbitrary phase to each camera), so a request can land right behind a 786 KB frame; the
   camera's next frame arrives ``50 - d`` after the request, so it can overlap the reply (streamed when within
   25 ms); the older named frame is streamed 60 ms before the request (it arrived 50 + d before). Frames are
   streamed from a camera thread while the request and its reply wait run on the caller's thread. The time is
   from encoding the request to the caller's thread waking with the decoded reply (the websocket baseline: send
   to decoded reply on one thread).
3. ``bridge_link``: streamed vs inline through a bandwidth-capped link (``netfault`` proxy between the bridge side
   and the router, zenoh shared memory off everywhere so every byte crosses it), same run. Frames arrive at the
   cameras' cadence (two steps 50 ms apart) and the request follows the newest one after a random phase in
   [0, 50) ms, as the 10 Hz request tick does.
4. ``bridge_tick``: the bridge's own per-tick cost (building a window from sensor histories, streaming one frame,
   target sampling).
5. ``bridge_jpeg``: JPEG for streamed RGB (slow links): encode/decode CPU per frame and its effect on the policy
   input (PSNR, max error) on rendered-like and noisy images.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import random
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from common import codec
from common.config import ZenohConfig
from common.keys import Keys
from common.schemas import ActionChunk, ObservationWindow, PolicyFrame
from common.service import zenoh_config

REPO = Path(__file__).resolve().parents[2]
POSE = np.array([0.3, 0.2, 1.0, 1.0, 0, 0, 0])
SPEC = {"rgb/wrist_left": [224, 224, 3], "rgb/wrist_right": [224, 224, 3], "rgb/head": [512, 512, 3]}
SPEC |= {"pointmap/head": [32, 32, 3]}
MS = 1_000_000


def full_obs(request_id: int) -> ObservationWindow:
    rng = np.random.default_rng(request_id)
    T = 2
    poses = np.tile(POSE, (T, 1))
    return ObservationWindow(
        client_id="bench",
        request_id=request_id,
        anchor_ns=10**9 + request_id * 100_000_000,  # a 10 Hz request tick: the server keeps ~1 s of frames
        deadline_ns=2 * 10**9 + request_id * 100_000_000,  # a 1 s budget
        dt_ns=50_000_000,
        timestamps_ns=np.array([10**9 + request_id * 100_000_000 - 50_000_000, 10**9 + request_id * 100_000_000]),
        rgb={
            "wrist_left": rng.integers(0, 255, (T, 224, 224, 3), dtype=np.uint8),
            "wrist_right": rng.integers(0, 255, (T, 224, 224, 3), dtype=np.uint8),
            "head": rng.integers(0, 255, (T, 512, 512, 3), dtype=np.uint8),
        },
        pointmaps={"head": rng.random((T, 32, 32, 3), dtype=np.float32)},
        T_odom_camera={"head": poses},
        capture_ns={"head": np.array([1, 2])},
        ee_left=poses,
        ee_right=poses,
        gripper_widths=np.full((T, 2), 0.05),
        base_pose=poses,
        head_pose=poses,
    )


def streamed(obs: ObservationWindow) -> tuple[list[PolicyFrame], ObservationWindow]:
    """The frames of ``obs`` as the bridge streams them (one per input and step, seq ``3 * request + step``, and
    each camera's next frame, seq ``3 * request + 2``, which the request does not name) and the request that names
    the window's two."""
    frames, refs = [], {}
    for name in SPEC:
        kind, _, cam = name.partition("/")
        stack = (obs.rgb if kind == "rgb" else obs.pointmaps)[cam]
        seqs = [3 * obs.request_id + j for j in range(stack.shape[0])]
        refs[name] = np.array(seqs, dtype=np.int64)
        enc = "rgb8" if kind == "rgb" else "xyz32f"
        for j in range(stack.shape[0] + 1):
            t = int(obs.timestamps_ns[-1]) + (j - stack.shape[0] + 1) * int(obs.dt_ns)
            data = stack[min(j, stack.shape[0] - 1)]
            frames.append(
                PolicyFrame(
                    client_id=obs.client_id, input=name, seq=3 * obs.request_id + j, t_ns=t, encoding=enc, data=data
                )
            )
    req = obs.model_copy(update={"rgb": {}, "pointmaps": {}, "frame_refs": refs})
    return frames, ObservationWindow.model_validate(req.model_dump(), context={"wire": True})


def _pct(a: list[float]) -> tuple[float, float]:
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


@contextlib.contextmanager
def _proc(args: list[str]) -> Iterator[subprocess.Popen[bytes]]:
    p = subprocess.Popen([sys.executable, *args], cwd=REPO)
    try:
        yield p
    finally:
        p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


def _wait_port(port: int, timeout: float = 30.0) -> None:
    import socket

    deadline = time.monotonic() + timeout
    while True:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), 0.2):
            return
        if time.monotonic() > deadline:
            raise RuntimeError(f"nothing listens on port {port}")
        time.sleep(0.05)


@contextlib.contextmanager
def _pipeline(port: int, shm: bool, direct_port: int | None = None) -> Iterator[None]:
    """A router and the real policy server (``hold`` backend, the bench's obs_spec) on ``port``. With
    ``direct_port`` the server is a zenoh peer that also listens there (a bridge on the same host or LAN connects
    to it directly, ``deploy/lockstep.yaml``); it stays connected to the router for everyone else."""
    spec = json.dumps(SPEC)
    shm_set = [] if shm else ["--set", "zenoh.shared_memory=false"]
    router = ["-m", "deploy.router", "--set", f"listen=tcp/127.0.0.1:{port}", "--set", "log_level=warning"]
    server = ["-m", "services.policy_server", "--set", f"zenoh.connect=['tcp/127.0.0.1:{port}']"]
    if direct_port is not None:
        server += ["--set", "zenoh.mode=peer", "--set", f"zenoh.listen=['tcp/127.0.0.1:{direct_port}']"]
    server += ["--set", "backend.name=hold", "--set", f"backend.options={{obs_spec: {spec}}}"]
    server += ["--set", "log_level=warning", "--set", "frame_wait_ms=1000", "--set", "max_request_hz=100000", *shm_set]
    with _proc(router + ([] if shm else ["--set", "shared_memory=false"])):
        _wait_port(port)
        with _proc(server):
            yield


class _Client:
    """The bridge side: publishers for requests and streamed frames, a reply subscriber."""

    def __init__(self, port: int, shm: bool = True, direct_port: int | None = None, client: str = "bench") -> None:
        import zenoh

        self.zenoh = zenoh
        self.keys = Keys("rby1")
        self.client = client
        zc = ZenohConfig(mode="client", connect=[f"tcp/127.0.0.1:{port}"], shared_memory=shm)
        if direct_port is not None:  # a peer: the router for everything, the server's own endpoint for the server
            zc = ZenohConfig(
                mode="peer", connect=[f"tcp/127.0.0.1:{port}", f"tcp/127.0.0.1:{direct_port}"], shared_memory=shm
            )
        self.s = zenoh.open(zenoh_config(zc))
        self.got = threading.Event()
        self.box: list[ActionChunk] = []
        self.sub = self.s.declare_subscriber(self.keys.policy_actions(client), self._on_reply)
        self.pub = self.s.declare_publisher(
            self.keys.policy_obs(client),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
        )
        # the bridge streams with drop congestion (QOS[POLICY_FRAMES]); the bench must not lose a frame it times
        self.frame_pubs = {
            name: self.s.declare_publisher(
                self.keys.policy_frames(client, name),
                congestion_control=zenoh.CongestionControl.BLOCK,  # the bench must not lose frames to time them
                priority=zenoh.Priority.DATA_HIGH,
            )
            for name in SPEC
        }
        self.put_ms: list[float] = []

    def _on_reply(self, sample) -> None:  # type: ignore[no-untyped-def]
        self.box.append(codec.decode(sample.payload.to_bytes(), ActionChunk))
        self.got.set()

    def wait_server(self) -> None:
        deadline = time.monotonic() + 60
        while not any(r.ok for r in self.s.liveliness().get(self.keys.live("policy_server"), timeout=1.0)):
            if time.monotonic() > deadline:
                raise RuntimeError("policy server did not come up")
            time.sleep(0.1)
        time.sleep(0.3)  # its subscriptions reach the router

    def stream(self, frames: list[PolicyFrame]) -> None:
        for f in frames:
            t0 = time.perf_counter()
            self.frame_pubs[f.input].put(codec.encode(f))
            self.put_ms.append((time.perf_counter() - t0) * 1e3)

    def request(self, req: ObservationWindow, timeout: float = 10.0) -> float:
        self.got.clear()
        t0 = time.perf_counter()
        self.pub.put(codec.encode(req))
        if not self.got.wait(timeout):
            raise RuntimeError(f"no reply to request {req.request_id}")
        dt = (time.perf_counter() - t0) * 1e3
        r = self.box[-1]
        if r.request_id != req.request_id or r.status != "ok":
            raise RuntimeError(f"request {req.request_id}: reply {r.request_id} {r.status} {r.error}")
        return dt

    def close(self) -> None:
        self.sub.undeclare()
        self.s.close()


CAM_DT_S = 0.05  # the cameras' period (20 Hz)
LEAD_S = 0.06  # a request period starts this long before its request: the older named frames are streamed then
TAIL_S = 0.025  # a camera's next frame is streamed when it arrives up to this long after the request
DESIGNS = ("direct", "streamed", "inline", "baseline")


def schedule(rng: random.Random, frames: list[PolicyFrame]) -> list[tuple[float, list[PolicyFrame]]]:
    """When, relative to the request (s), each of one request's streamed frames arrives, as a real bridge streams
    them: ``frames`` holds three steps per input (seq ``3 r + j``: the two the request names and the camera's
    next one). Per camera (head rgb and pointmap together) the newest named frame arrived ``d`` before the
    request, ``d`` uniform in [0, 50) ms (the 10 Hz request tick has an arbitrary phase to each 20 Hz camera,
    independently), so it can land right before it; the camera's next frame arrives ``50 - d`` after it, so it
    can overlap the reply (streamed when within ``TAIL_S``); the older named frame arrived ``50 + d`` before it,
    streamed at the period's start (``LEAD_S`` before the request), as long before the request as in reality."""
    by_cam: dict[str, list[PolicyFrame]] = {}
    for f in frames:
        by_cam.setdefault(f.camera_id, []).append(f)
    events: list[tuple[float, list[PolicyFrame]]] = []
    for fs in by_cam.values():
        d = rng.uniform(0.0, CAM_DT_S)
        steps = sorted({f.seq % 3 for f in fs})
        at = {0: -LEAD_S, 1: -d, 2: CAM_DT_S - d}
        for j in steps:
            if at[j] <= TAIL_S:
                events.append((at[j], [f for f in fs if f.seq % 3 == j]))
    events.sort(key=lambda e: e[0])
    return events


class _Streamer:
    """The bridge's camera side: a thread that streams scheduled frames at their times (the request and its reply
    wait happen on the caller's thread, as the bridge's loop does while frames arrive on callback threads)."""

    def __init__(self) -> None:
        self.cond = threading.Condition()
        self.todo: list[tuple[float, _Client, list[PolicyFrame]]] = []
        self.stop = False
        self.thread = threading.Thread(target=self._run, name="bench-camera", daemon=True)
        self.thread.start()

    def submit(self, items: list[tuple[float, _Client, list[PolicyFrame]]]) -> None:
        with self.cond:
            self.todo = sorted(items, key=lambda x: x[0])
            self.cond.notify()

    def wait_idle(self) -> None:
        with self.cond:
            while self.todo:
                self.cond.wait()

    def _run(self) -> None:
        while True:
            with self.cond:
                while not self.todo and not self.stop:
                    self.cond.wait()
                if self.stop:
                    return
                due, client, frames = self.todo[0]
            left = due - time.perf_counter()
            if left > 0:
                time.sleep(left)
            client.stream(frames)
            with self.cond:
                self.todo.pop(0)
                self.cond.notify_all()

    def close(self) -> None:
        with self.cond:
            self.stop = True
            self.cond.notify_all()
        self.thread.join(5)


def bench_transport(
    n: int, warmup: int, port: int, seed: int = 0
) -> tuple[dict[str, list[float]], dict[str, int], list[float], int]:
    """Every design on one pipeline, one request period each, in a fresh random order every round: streamed over
    a direct peer link, streamed through the router, inline through the router (all against the one policy
    server) and the websocket baseline (its own server). A period is one request at the real cadence
    (``schedule``); the next one starts when its reply is in and its frames are out."""
    from openpi_client import msgpack_numpy
    from websockets.sync.client import connect

    rng = random.Random(seed)
    direct = port + 50
    srv = subprocess.Popen([sys.executable, "-c", BASELINE_SERVER, str(port + 1)], stdout=subprocess.PIPE, cwd=REPO)
    try:
        assert srv.stdout is not None and srv.stdout.readline().strip() == b"ready"
        packer = msgpack_numpy.Packer()
        with (
            _pipeline(port, shm=True, direct_port=direct),
            connect(f"ws://127.0.0.1:{port + 1}", max_size=None, compression=None) as ws,
        ):
            c = _Client(port)
            d = _Client(port, direct_port=direct, client="direct")
            cam = _Streamer()
            try:
                c.wait_server()
                d.wait_server()
                out: dict[str, list[float]] = {k: [] for k in DESIGNS}
                rid = 0
                for i in range(n + warmup):
                    if i == warmup:
                        c.put_ms.clear()
                        d.put_ms.clear()
                    for design in rng.sample(DESIGNS, len(DESIGNS)):
                        rid += 1
                        obs = full_obs(rid)
                        t_req = time.perf_counter() + LEAD_S
                        if design in ("direct", "streamed"):
                            cl = d if design == "direct" else c
                            obs = obs.model_copy(update={"client_id": cl.client})
                            frames, req = streamed(obs)
                            cam.submit([(t_req + at, cl, fs) for at, fs in schedule(rng, frames)])
                            _sleep_until(t_req)
                            dt = cl.request(req)
                        elif design == "inline":
                            _sleep_until(t_req)
                            dt = c.request(obs)
                        else:
                            msg = _obs_dict(obs)
                            _sleep_until(t_req)
                            t0 = time.perf_counter()
                            ws.send(packer.pack(msg))
                            reply = msgpack_numpy.unpackb(ws.recv())
                            dt = (time.perf_counter() - t0) * 1e3
                            assert reply["request_id"] == rid
                        cam.wait_idle()
                        if i >= warmup:
                            out[design].append(dt)
                frames, req = streamed(full_obs(1))
                sizes = {"streamed": len(codec.encode(req)), "inline": len(codec.encode(full_obs(1)))}
                sizes["frames"] = sum(len(codec.encode(f)) for f in frames if f.seq % 3 != 2)
                bsize = len(packer.pack(_obs_dict(full_obs(1))))
                for name, cl in (("direct", d), ("router", c)):
                    boxes = [b for b in cl.box[-n:] if b.timings_ms.get("frames_wait_ms") is not None]
                    srv_t = {
                        k: float(np.median([b.timings_ms.get(k, np.nan) for b in boxes])) for k in boxes[-1].timings_ms
                    }
                    print(json.dumps({f"server_timings_p50_ms_{name}_streamed": srv_t}), file=sys.stderr)
                return out, sizes, c.put_ms + d.put_ms, bsize
            finally:
                cam.close()
                d.close()
                c.close()
    finally:
        srv.terminate()
        srv.wait(5)


def _sleep_until(t: float) -> None:
    left = t - time.perf_counter()
    if left > 0:
        time.sleep(left)


def bench_link(n: int, warmup: int, port: int, mbit: float, seed: int = 0) -> dict[str, object]:
    """Streamed vs inline through a ``netfault`` proxy capped at ``mbit`` Mbit/s (SHM off), interleaved."""
    rng = random.Random(seed)
    with _pipeline(port, shm=False):
        proxy = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "netfault",
                "--upstream",
                f"127.0.0.1:{port}",
                "--listen",
                "127.0.0.1:0",
                "--bandwidth-kbps",
                str(mbit * 1000),
            ],
            cwd=REPO,
            stdout=subprocess.PIPE,
        )
        try:
            assert proxy.stdout is not None
            pport = int(json.loads(proxy.stdout.readline())["port"])
            _wait_port(pport)
            c = _Client(pport, shm=False)
            try:
                c.wait_server()
                out: dict[str, list[float]] = {"streamed": [], "inline": []}
                for i in range(n + warmup):
                    obs = full_obs(2 * i)
                    frames, req = streamed(obs)
                    named = [f for f in frames if f.seq % 3 != 2]  # the camera's next frames are not used here
                    half = len(named) // 2  # step 0 of every input, then step 1 of every input
                    order = sorted(named, key=lambda f: f.seq)
                    c.stream(order[:half])
                    time.sleep(0.05)  # the cameras' next frame
                    c.stream(order[half:])
                    time.sleep(rng.uniform(0.0, 0.05))  # the request tick's phase
                    dt_s = c.request(req)
                    time.sleep(0.05)  # the link idles between designs: each starts on an empty link
                    inline = full_obs(2 * i + 1)
                    time.sleep(rng.uniform(0.0, 0.05))
                    dt_i = c.request(inline)
                    if i >= warmup:
                        out["streamed"].append(dt_s)
                        out["inline"].append(dt_i)
            finally:
                c.close()
        finally:
            proxy.terminate()
            proxy.wait(5)
    s50, s99 = _pct(out["streamed"])
    i50, i99 = _pct(out["inline"])
    return {
        "bench": "bridge_link",
        "link_mbit_s": mbit,
        "n": n,
        "ours": "streamed: frames cross the link as captured, the request names them",
        "baseline": "inline: each request carries its frames",
        "ours_p50_ms": round(s50, 3),
        "ours_p99_ms": round(s99, 3),
        "baseline_p50_ms": round(i50, 3),
        "baseline_p99_ms": round(i99, 3),
        "ratio_p50": round(i50 / s50, 2),
        "ratio_p99": round(i99 / s99, 2),
        "link": "netfault proxy (asyncio TCP) between the bridge side and the router; zenoh shared memory off",
    }


BASELINE_SERVER = r"""
import sys, numpy as np
from openpi_client import msgpack_numpy
from websockets.sync.server import serve
packer = msgpack_numpy.Packer()
def handler(ws):
    for msg in ws:
        obs = msgpack_numpy.unpackb(msg)
        ws.send(packer.pack({"actions": np.zeros((32, 23)), "request_id": obs["request_id"],
                             "server_timing": {"infer_ms": 0.0}}))
with serve(handler, "127.0.0.1", int(sys.argv[1]), max_size=None, compression=None) as srv:
    print("ready", flush=True)
    srv.serve_forever()
"""


def _obs_dict(m: ObservationWindow) -> dict[str, object]:
    return {
        "request_id": m.request_id,
        "anchor_ns": m.anchor_ns,
        "images": dict(m.rgb),
        "pointmaps": dict(m.pointmaps),
        "state": {
            "ee_left": m.ee_left,
            "ee_right": m.ee_right,
            "gripper_widths": m.gripper_widths,
            "base_pose": m.base_pose,
            "head_pose": m.head_pose,
        },
    }


def bench_tick(n: int, obs_frames: str = "stream") -> dict[str, float]:
    """The bridge's own cost per tick with full-size frames: building a window (nearest frames, proprio
    interpolation; inline: the frames stacked, pointmap downsampled 512 -> 32), streaming a frame as it arrives
    (stream: downsampling, the PolicyFrame) and sampling the plan for a target."""
    from common.robot_model import COMMAND_JOINTS
    from common.schemas import CameraFrame, Intrinsics, PolicyMeta, RobotState
    from services.exec_bridge.bridge import ExecBridge
    from services.exec_bridge.config import ExecBridgeConfig

    ms = 1_000_000
    cfg = ExecBridgeConfig(obs_frames=obs_frames)  # type: ignore[arg-type]
    counts: dict[str, int] = {}
    b = ExecBridge(cfg, lambda k, v=1: counts.__setitem__(k, counts.get(k, 0) + v))
    spec = {
        "rgb/head": [512, 512, 3],
        "rgb/wrist_left": [224, 224, 3],
        "rgb/wrist_right": [224, 224, 3],
        "pointmap/head": [32, 32, 3],
        "obs_dt_ns": [50 * ms],
    }
    b.set_policy(
        True,
        PolicyMeta(model_id="b", backend="b", dt_ns=50 * ms, obs_steps=2, action_horizon=32, obs_spec=spec),
        0,
    )
    rng = np.random.default_rng(0)
    nj = len(COMMAND_JOINTS)
    imgs = {
        512: rng.integers(0, 255, (512, 512, 3), dtype=np.uint8),
        224: rng.integers(0, 255, (224, 224, 3), dtype=np.uint8),
    }
    depth = (rng.random((512, 512), dtype=np.float32) * 4).astype(np.float32)
    data = {"rgb": None, "depth": depth, "pointmap": rng.random((512, 512, 3), dtype=np.float32)}
    enc = {"rgb": "rgb8", "depth": "depth32f", "pointmap": "xyz32f"}

    def frame(cam: str, kind: str, t: int, seq: int) -> CameraFrame:
        size = 512 if cam == "head" else 224
        K = Intrinsics(width=size, height=size, fx=300.0, fy=300.0, cx=size / 2, cy=size / 2)
        return CameraFrame(
            camera_id=cam,
            seq=seq,
            capture_ns=t,
            receive_ns=t + 30 * ms,
            encoding=enc[kind],  # type: ignore[arg-type]
            intrinsics=K,
            T_base_camera=POSE,
            data=imgs[size] if kind == "rgb" else data[kind],
        )

    req_ms, tgt_ms, frame_ms = [], [], []
    t = 0
    for k in range(n):
        for j in range(10):  # 100 Hz state
            ts = t + j * 10 * ms
            b.on_state(
                RobotState(
                    seq=k * 10 + j,
                    capture_ns=ts,
                    joint_names=COMMAND_JOINTS,
                    q=np.zeros(nj),
                    dq=np.zeros(nj),
                    base_pose=POSE,
                    base_velocity=np.zeros(3),
                    ee_left=POSE,
                    ee_right=POSE,
                    head_pose=POSE,
                    gripper_widths=np.zeros(2),
                )
            )
        for j in range(2):  # 20 Hz frames
            tf = t + j * 50 * ms
            for name in cfg.inputs:
                kind, _, cam = name.partition("/")
                f = frame(cam, kind, tf, k * 2 + j)
                t0 = time.perf_counter()
                pf = b.on_frame(kind, f, tf)
                if pf is not None:
                    codec.encode(pf)  # what the service then publishes
                frame_ms.append((time.perf_counter() - t0) * 1e3)
        t += 100 * ms
        now = t + 30 * ms
        t0 = time.perf_counter()
        req = b.make_request(now)
        req_ms.append((time.perf_counter() - t0) * 1e3)
        assert req is not None, counts
        b.request_sent(req, now)
        acts = np.zeros((32, 23))
        acts[:, 3] = acts[:, 7] = acts[:, 12] = acts[:, 16] = 1.0
        b.on_reply(
            ActionChunk(
                client_id="bridge",
                request_id=req.request_id,
                model_id="b",
                anchor_ns=req.anchor_ns,
                dt_ns=50 * ms,
                actions=acts,
            ),
            now,
        )
        t0 = time.perf_counter()
        b.target(now, now)
        tgt_ms.append((time.perf_counter() - t0) * 1e3)
    r50, r99 = _pct(req_ms[5:])
    t50, t99 = _pct(tgt_ms[5:])
    f50, f99 = _pct(frame_ms[20:])
    return {
        "obs_frames": obs_frames,
        "window_p50_ms": round(r50, 3),
        "window_p99_ms": round(r99, 3),
        "frame_in_p50_ms": round(f50, 3),
        "frame_in_p99_ms": round(f99, 3),
        "target_p50_ms": round(t50, 3),
        "target_p99_ms": round(t99, 3),
    }


def bench_jpeg(repeats: int = 30) -> Iterator[dict[str, object]]:
    """JPEG for streamed RGB: CPU per frame (encode on the bridge, decode on the server) and what it does to the
    policy input, on a smooth rendered-like image and on a noisy one, at the policy's sizes."""
    import cv2

    from services.exec_bridge.bridge import jpeg_encode

    rng = np.random.default_rng(0)
    for size in (512, 224):
        yy, xx = np.mgrid[0:size, 0:size]
        smooth = np.stack([(xx * 255 // size), (yy * 255 // size), ((xx + yy) * 127 // size)], -1).astype(np.uint8)
        smooth[size // 4 : size // 2, size // 4 : size // 2] = (200, 30, 30)  # an object with sharp edges
        noisy = np.clip(smooth.astype(int) + rng.normal(0, 12, smooth.shape), 0, 255).astype(np.uint8)
        for name, img in (("rendered", smooth), ("noisy", noisy)):
            for q in (90, 75):
                enc, dec = [], []
                for _ in range(repeats):
                    t0 = time.perf_counter()
                    buf = jpeg_encode(img, q)
                    enc.append((time.perf_counter() - t0) * 1e3)
                    t0 = time.perf_counter()
                    out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
                    dec.append((time.perf_counter() - t0) * 1e3)
                err = out.astype(np.float64) - img
                mse = float(np.mean(err**2))
                yield {
                    "bench": "bridge_jpeg",
                    "image": f"{name} {size}x{size}",
                    "quality": q,
                    "raw_bytes": img.nbytes,
                    "jpeg_bytes": int(buf.size),
                    "size_ratio": round(img.nbytes / buf.size, 1),
                    "encode_p50_ms": round(float(np.median(enc)), 3),
                    "decode_p50_ms": round(float(np.median(dec)), 3),
                    "psnr_db": round(10 * np.log10(255.0**2 / mse), 1) if mse > 0 else None,
                    "max_abs_err": int(np.abs(err).max()),
                    "mean_abs_err": round(float(np.abs(err).mean()), 2),
                }


def _transport_row(
    bench: str,
    n: int,
    ours: list[float],
    base: list[float],
    sizes: dict[str, int],
    what: str,
    bsize: int,
    extra: dict[str, object],
) -> dict[str, object]:
    o50, o99 = _pct(ours)
    b50, b99 = _pct(base)
    return {
        "bench": bench,
        "n": n,
        "payload_bytes": sizes,
        "baseline_payload_bytes": bsize,
        "ours_p50_ms": round(o50, 3),
        "ours_p99_ms": round(o99, 3),
        "baseline_p50_ms": round(b50, 3),
        "baseline_p99_ms": round(b99, 3),
        "ratio_p50": round(b50 / o50, 2),
        "ratio_p99": round(b99 / o99, 2),
        "ours": what,
        "baseline": "websocket + msgpack-numpy (openpi-style), the whole observation per request",
        **extra,
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m services.exec_bridge.bench")
    ap.add_argument("-n", type=int, default=200, help="timed requests per design (a round of four takes ~0.4 s)")
    ap.add_argument("--warmup", type=int, default=20)
    ap.add_argument("--port", type=int, default=17601)
    ap.add_argument("--link-mbit", type=float, default=1000.0, help="bandwidth cap of the bridge_link row (Mbit/s)")
    ap.add_argument("--link-n", type=int, default=100)
    ap.add_argument("--skip-link", action="store_true")
    ap.add_argument("--transport-only", action="store_true", help="only the bridge_transport* rows")
    args = ap.parse_args(argv)
    ours, sizes, put_ms, bsize = bench_transport(args.n, args.warmup, args.port)
    base = ours["baseline"]
    p50, p99 = _pct(put_ms)
    stream_extra = {
        "stream_put_p50_ms": round(p50, 3),
        "stream_put_p99_ms": round(p99, 3),
        "streamed_bytes_per_request": sizes["frames"],
    }
    print(
        json.dumps(
            _transport_row(
                "bridge_transport",
                args.n,
                ours["direct"],
                base,
                sizes["streamed"],
                "streamed over a direct peer link: policy inputs streamed as captured (untimed), the request names "
                "them; bridge side a zenoh peer connected to the router and to the policy_server(hold)'s own "
                "endpoint, which is a peer too",
                bsize,
                stream_extra,
            )
        ),
        flush=True,
    )
    print(
        json.dumps(
            _transport_row(
                "bridge_transport_routed",
                args.n,
                ours["streamed"],
                base,
                sizes["streamed"],
                "streamed: policy inputs streamed as captured (untimed), the request names them; zenoh via "
                "deploy.router -> policy_server(hold)",
                bsize,
                {},
            )
        ),
        flush=True,
    )
    print(
        json.dumps(
            _transport_row(
                "bridge_transport_inline",
                args.n,
                ours["inline"],
                base,
                sizes["inline"],
                "inline: the frames inside each request; zenoh via deploy.router -> policy_server(hold)",
                bsize,
                {},
            )
        ),
        flush=True,
    )
    if args.transport_only:
        return
    if not args.skip_link:
        print(json.dumps(bench_link(args.link_n, 10, args.port + 2, args.link_mbit)), flush=True)
    for mode in ("stream", "inline"):
        print(json.dumps({"bench": "bridge_tick", "n": 200, **bench_tick(200, mode)}), flush=True)
    for row in bench_jpeg():
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
