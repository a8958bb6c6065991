"""Bridge benchmarks (``make bench-bridge``), one JSON object per line.

1. ``bridge_transport``: request-to-reply overhead of a full observation window (two 224x224 wrist RGB, 512x512
   head RGB, a 32x32 head pointmap, proprioception; 2 steps) answered by a zero-time backend, on localhost through
   the router: ours (msgpack codec + zenoh pub/sub through ``deploy.router`` into the real policy_server with the
   ``hold`` backend) and, in the same run, an openpi-style baseline (websocket + openpi-client's msgpack-numpy codec,
   one binary frame per request and per reply). Both include encoding, transport and decoding on both sides.
2. ``bridge_tick``: the bridge's own per-tick cost (building a full window from sensor histories, target sampling).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from common import codec
from common.config import ZenohConfig
from common.keys import Keys
from common.schemas import ActionChunk, ObservationWindow
from common.service import zenoh_config

REPO = Path(__file__).resolve().parents[2]
POSE = np.array([0.3, 0.2, 1.0, 1.0, 0, 0, 0])


def full_obs(request_id: int) -> ObservationWindow:
    rng = np.random.default_rng(request_id)
    T = 2
    poses = np.tile(POSE, (T, 1))
    return ObservationWindow(
        client_id="bench",
        request_id=request_id,
        anchor_ns=10**9 + request_id,
        deadline_ns=10**10,
        dt_ns=50_000_000,
        timestamps_ns=np.array([10**9 + request_id - 50_000_000, 10**9 + request_id]),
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


def _pct(a: list[float]) -> tuple[float, float]:
    return float(np.percentile(a, 50)), float(np.percentile(a, 99))


def bench_ours(n: int, warmup: int, port: int) -> tuple[list[float], int]:
    import zenoh

    env_sets = [
        "--set",
        f"zenoh.connect=['tcp/127.0.0.1:{port}']",
        "--set",
        "backend.name=hold",
        "--set",
        "log_level=warning",
    ]
    router = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "deploy.router",
            "--set",
            f"listen=tcp/127.0.0.1:{port}",
            "--set",
            "log_level=warning",
        ],
        cwd=REPO,
    )
    server = None
    try:
        time.sleep(0.5)
        server = subprocess.Popen([sys.executable, "-m", "services.policy_server", *env_sets], cwd=REPO)
        keys = Keys("rby1")
        s = zenoh.open(zenoh_config(ZenohConfig(mode="client", connect=[f"tcp/127.0.0.1:{port}"])))
        got = threading.Event()
        box: list[ActionChunk] = []

        def on_reply(sample: zenoh.Sample) -> None:
            box.append(codec.decode(sample.payload.to_bytes(), ActionChunk))
            got.set()

        sub = s.declare_subscriber(keys.policy_actions("bench"), on_reply)
        pub = s.declare_publisher(
            keys.policy_obs("bench"),
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
        )
        deadline = time.monotonic() + 60
        while not any(r.ok for r in s.liveliness().get(keys.live("policy_server"), timeout=1.0)):
            if time.monotonic() > deadline:
                raise RuntimeError("policy server did not come up")
            time.sleep(0.1)
        msgs = [full_obs(i) for i in range(n + warmup)]
        size = len(codec.encode(msgs[0]))
        out = []
        for i, m in enumerate(msgs):
            got.clear()
            t0 = time.perf_counter()
            pub.put(codec.encode(m))
            if not got.wait(5):
                raise RuntimeError(f"no reply to request {i}")
            dt = (time.perf_counter() - t0) * 1e3
            assert box[-1].request_id == m.request_id
            if i >= warmup:
                out.append(dt)
        sub.undeclare()
        s.close()
        srv = {k: float(np.median([b.timings_ms.get(k, np.nan) for b in box[warmup:]])) for k in box[-1].timings_ms}
        print(json.dumps({"server_timings_p50_ms": srv}), file=sys.stderr)
        return out, size
    finally:
        if server is not None:
            server.terminate()
            server.wait(5)
        router.terminate()
        router.wait(5)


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


def bench_baseline(n: int, warmup: int, port: int) -> tuple[list[float], int]:
    from openpi_client import msgpack_numpy
    from websockets.sync.client import connect

    srv = subprocess.Popen([sys.executable, "-c", BASELINE_SERVER, str(port)], stdout=subprocess.PIPE, cwd=REPO)
    try:
        assert srv.stdout is not None and srv.stdout.readline().strip() == b"ready"
        packer = msgpack_numpy.Packer()
        msgs = [_obs_dict(full_obs(i)) for i in range(n + warmup)]
        out = []
        with connect(f"ws://127.0.0.1:{port}", max_size=None, compression=None) as ws:
            size = len(packer.pack(msgs[0]))
            for i, m in enumerate(msgs):
                t0 = time.perf_counter()
                ws.send(packer.pack(m))
                reply = msgpack_numpy.unpackb(ws.recv())
                dt = (time.perf_counter() - t0) * 1e3
                assert reply["request_id"] == i
                if i >= warmup:
                    out.append(dt)
        return out, size
    finally:
        srv.terminate()
        srv.wait(5)


def bench_tick(n: int) -> dict[str, float]:
    """The bridge's own cost per tick with full-size frames: building a window (nearest frames, proprio
    interpolation, pointmap downsampling 512 -> 32) and sampling the plan for a target."""
    from common.robot_model import COMMAND_JOINTS
    from common.schemas import CameraFrame, Intrinsics, PolicyMeta, RobotState
    from services.exec_bridge.bridge import ExecBridge
    from services.exec_bridge.config import ExecBridgeConfig

    ms = 1_000_000
    cfg = ExecBridgeConfig()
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
    pm = rng.random((512, 512, 3), dtype=np.float32)

    def frame(cam: str, kind: str, t: int, seq: int) -> CameraFrame:
        size = 512 if cam == "head" else 224
        K = Intrinsics(width=size, height=size, fx=300.0, fy=300.0, cx=size / 2, cy=size / 2)
        return CameraFrame(
            camera_id=cam,
            seq=seq,
            capture_ns=t,
            receive_ns=t + 30 * ms,
            encoding="rgb8" if kind == "rgb" else "xyz32f",
            intrinsics=K,
            T_base_camera=POSE,
            data=imgs[size] if kind == "rgb" else pm,
        )

    req_ms, tgt_ms = [], []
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
                b.on_frame(kind, frame(cam, kind, tf, k * 2 + j))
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
    return {
        "window_p50_ms": round(r50, 3),
        "window_p99_ms": round(r99, 3),
        "target_p50_ms": round(t50, 3),
        "target_p99_ms": round(t99, 3),
    }


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m services.exec_bridge.bench")
    ap.add_argument("-n", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=30)
    ap.add_argument("--port", type=int, default=17601)
    args = ap.parse_args(argv)
    ours, size = bench_ours(args.n, args.warmup, args.port)
    base, bsize = bench_baseline(args.n, args.warmup, args.port + 1)
    o50, o99 = _pct(ours)
    b50, b99 = _pct(base)
    print(
        json.dumps(
            {
                "bench": "bridge_transport",
                "n": args.n,
                "payload_bytes": size,
                "baseline_payload_bytes": bsize,
                "ours_p50_ms": round(o50, 3),
                "ours_p99_ms": round(o99, 3),
                "baseline_p50_ms": round(b50, 3),
                "baseline_p99_ms": round(b99, 3),
                "ratio_p50": round(b50 / o50, 2),
                "ratio_p99": round(b99 / o99, 2),
                "ours": "zenoh pub/sub via deploy.router -> policy_server(hold)",
                "baseline": "websocket + msgpack-numpy",
            }
        ),
        flush=True,
    )
    print(json.dumps({"bench": "bridge_tick", "n": 200, **bench_tick(200)}), flush=True)


if __name__ == "__main__":
    main()
