"""Sim benchmark: real-time factor with physics at 500 Hz and all cameras at 20 Hz, per render profile.

    python -m services.sim.bench                         # light and full, laundry scene, 5 s of sim time each
    python -m services.sim.bench --profiles light --seconds 10 --scene delivery
    python -m services.sim.bench --profiles light --floor plain   # the untextured floor option (SimConfig.floor)

Prints one JSON object per line, one per profile::

    {"bench": "sim", "profile": "light", "rtf": 2.4, "render_ms": {"head": {"p50": ..., "p99": ...}, ...}, ...}

The loop is the service's (``SimLoop``: state every 10 ms control step, cameras captured and queued with their
latency), without zenoh; ``--encode`` also msgpack-encodes every message as the service would.
``cpu_core_s_per_sim_s`` is the process's CPU time over the loop (every thread: physics, the render thread,
llvmpipe's) per second of sim time; ``main_thread_cpu_ms_per_step`` the loop thread's alone (physics, state,
encoding). Compare them between two builds only within one run of each, alternated, on the same load. Cameras: head
512x512 RGB + depth, two wrists 224x224 RGB (the issue's set). ``rtf`` = sim time / wall time. ``render_ms``
per camera is one capture (head: RGB + depth renders and the depth post-processing). The light line also times
the SGBM stereo path on the head pair (``sgbm_ms``) since it is selectable in config.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import Any

import numpy as np

from common import codec
from common.robot_model import ENV_MJCF
from services.sim.config import CameraConfig, CamerasConfig, SimConfig  # sets MUJOCO_GL=egl if unset
from services.sim.loop import SimLoop
from services.sim.plant import SimPlant


def bench_cameras() -> CamerasConfig:
    return CamerasConfig(
        head=CameraConfig(width=512, height=512, fovy_deg=90.0, streams=["rgb", "depth"]),
        wrist_left=CameraConfig(width=224, height=224, fovy_deg=100.0),
        wrist_right=CameraConfig(width=224, height=224, fovy_deg=100.0),
    )


def _pct(a: list[float]) -> dict[str, float]:
    return {"p50": round(float(np.percentile(a, 50)), 2), "p99": round(float(np.percentile(a, 99)), 2)}


def run_profile(
    profile: str, scene: str, seconds: float, encode: bool, mjcf: str | None = None, floor: str = "textured"
) -> dict[str, Any]:
    t_build = time.perf_counter()
    cfg = SimConfig(scene=scene, render_profile=profile, cameras=bench_cameras(), mjcf=mjcf, floor=floor)  # type: ignore[arg-type]
    plant = SimPlant(cfg)
    plant.warm_up()
    build_s = time.perf_counter() - t_build
    loop = SimLoop(plant)
    steps = round(seconds / cfg.control_dt)
    renders: dict[str, list[float]] = {c: [] for c in loop.schedules}
    physics_ms: list[float] = []
    encode_ms: list[float] = []
    frames = 0
    t0 = time.perf_counter()
    cpu0, main0 = time.process_time(), time.thread_time()
    for _ in range(steps):
        out = loop.tick()
        for cam, ms in out.render_ms.items():
            renders[cam].append(ms)
        frames += len(out.frames)
        if encode:
            te = time.perf_counter()
            for msg in [out.state, *(f for _, f in out.frames)]:
                if msg is not None:
                    codec.encode(msg)
            encode_ms.append((time.perf_counter() - te) * 1e3)
        tp = time.perf_counter()
        loop.advance(None)
        physics_ms.append((time.perf_counter() - tp) * 1e3)
    wall = time.perf_counter() - t0
    cpu, main = time.process_time() - cpu0, time.thread_time() - main0
    d = plant.decimation
    result: dict[str, Any] = {
        "bench": "sim",
        "profile": profile,
        "floor": floor,
        "rtf": round(steps * cfg.control_dt / wall, 3),
        "scene": scene,
        "sim_s": round(steps * cfg.control_dt, 3),
        "wall_s": round(wall, 3),
        "physics_hz": round(1.0 / cfg.physics_dt),
        "camera_hz": {c: getattr(cfg.cameras, c).rate_hz for c in loop.schedules},
        "render_ms": {c: _pct(v) for c, v in renders.items() if v},
        "physics_ms_per_control_step": _pct(physics_ms),
        "frames_published": frames,
        "cpu_core_s_per_sim_s": round(cpu / (steps * cfg.control_dt), 3),
        "main_thread_cpu_ms_per_step": round(main / steps * 1e3, 3),
        "visual_faces": d.faces_after if d.meshes else None,
        "build_s": round(build_s, 2),
        "cpus": os.cpu_count(),
        "mujoco_gl": os.environ.get("MUJOCO_GL"),
    }
    if encode:
        result["encode_ms_per_step"] = _pct(encode_ms)
    if profile == "light":
        result["sgbm_ms"] = plant.on_render_thread(lambda: _sgbm_ms(plant))
    plant.close()
    return result


def _sgbm_ms(plant: SimPlant, n: int = 5) -> dict[str, float]:
    """Right-image render + SGBM matching on the head pair (what ``stereo.depth_source: sgbm`` adds); call it on
    the plant's render thread (the GL context lives there)."""
    h = plant.cfg.cameras.head
    r = plant.renderer
    left = r.render(plant.data, "head", h.width, h.height).rgb
    assert left is not None
    times = []
    for _ in range(n):
        t = time.perf_counter()
        right = r.render(plant.data, "head_right", h.width, h.height).rgb
        assert right is not None
        plant.stereo().depth(left, right)
        times.append((time.perf_counter() - t) * 1e3)
    return _pct(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m services.sim.bench", description=__doc__.split("\n")[0])
    ap.add_argument("--profiles", default="light,full", help="comma-separated render profiles")
    ap.add_argument("--scene", default="laundry", help="scene to simulate")
    ap.add_argument("--seconds", type=float, default=5.0, help="sim seconds per profile")
    ap.add_argument("--encode", action="store_true", help="also msgpack-encode every message")
    ap.add_argument(
        "--floor", default="textured", choices=("textured", "plain"), help="light profile's floor (SimConfig.floor)"
    )
    ap.add_argument("--mjcf", default=None, help=f"RB-Y1M MJCF (default ${ENV_MJCF}, else the repository's copy)")
    args = ap.parse_args(argv)
    mjcf = args.mjcf
    for profile in args.profiles.split(","):
        if profile not in ("light", "full"):
            print(f"error: unknown profile {profile!r}; valid: 'full', 'light'", file=sys.stderr)
            return 2
        if args.floor != "textured" and profile != "light":
            print(f"error: --floor {args.floor} needs the light profile", file=sys.stderr)
            return 2
        print(json.dumps(run_profile(profile, args.scene, args.seconds, args.encode, mjcf, args.floor)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
