"""Camera driver benchmark: head stereo -> pointmap latency and CPU per frame at the policy's resolution.

    python -m services.drivers.cameras.bench [--frames 60] [--threads 0]     # make bench-cameras

Input: a synthetic scene with known depth rendered once through the nominal rig (``calibration.synthetic_rig``:
two 1920x1200 head cameras, a 1280x720 fisheye wrist camera). Per case, ``--frames`` frames are processed
exactly as the driver does (``processing``): rectify with 2x supersampling + INTER_AREA to the 512 training
view, match, pointmap, letterbox. One JSON object per line: wall ``latency_ms`` and ``cpu_ms`` (process CPU
time, all threads) p50/p99, the stage split, the depth error against the truth, and the ratio to the
rectify-only baseline measured in the same run. ``--threads`` sets OpenCV's thread count (0 = its default).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import cv2
import numpy as np

from calibration.synthetic import Plane, SyntheticCamera, random_texture, rot_xyz
from calibration.synthetic_rig import T_left_right, synthetic_calibration
from common.calibration import CameraIntrinsics
from common.camera_geometry import inner_K, letterbox, rectify_pair
from common.geometry import make_T
from services.drivers.cameras.processing import MonoOutput, StereoOutput


def _pct(v: list[float]) -> dict[str, float]:
    a = np.asarray(v)
    return {"p50": round(float(np.percentile(a, 50)), 2), "p99": round(float(np.percentile(a, 99)), 2)}


def _scene() -> list[Plane]:
    rng = np.random.default_rng(1)
    return [
        Plane(make_T(np.eye(3), np.array([-1.6, -1.1, 1.2])), random_texture((2200, 3200), rng, 1.5), (3.2, 2.2)),
        Plane(
            make_T(rot_xyz((0, 25, 0)), np.array([-0.5, -0.1, 0.7])), random_texture((800, 800), rng, 1.5), (0.4, 0.4)
        ),
    ]


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m services.drivers.cameras.bench", description=__doc__.split("\n")[0])
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--threads", type=int, default=0, help="cv2.setNumThreads (0 = OpenCV's default)")
    a = p.parse_args(argv)
    if a.threads:
        cv2.setNumThreads(a.threads)
    calib = synthetic_calibration(1.0)
    planes = _scene()
    t0 = time.perf_counter()
    left = SyntheticCamera(calib.cameras["head_left"], 1).render(np.eye(4), planes).image
    right = SyntheticCamera(calib.cameras["head_right"], 1).render(T_left_right(), planes).image
    wrist = SyntheticCamera(calib.cameras["wrist_left"], 1).render(np.eye(4), planes).image
    v = calib.outputs["head"].view
    K = inner_K(v)
    vc = CameraIntrinsics(
        model="pinhole",
        width=v.width,
        height=v.inner_height,
        fx=K[0, 0],
        fy=K[1, 1],
        cx=K[0, 2],
        cy=K[1, 2],
        dist=[0, 0, 0, 0, 0],
    )
    rect = rectify_pair(calib.cameras["head_left"], calib.cameras["head_right"], calib.stereo["head"])
    truth = letterbox(SyntheticCamera(vc, 1).render(rect.T_left_rect, planes, depth=True).depth, v)  # type: ignore[arg-type]
    print(f"scene rendered in {time.perf_counter() - t0:.1f} s", file=sys.stderr)

    cases = [
        ("head_rectify_only", StereoOutput(calib, "head", streams=("rgb",))),
        ("head_sgbm_full", StereoOutput(calib, "head", streams=("rgb", "depth", "pointmap"))),
        ("head_sgbm_half", StereoOutput(calib, "head", streams=("rgb", "depth", "pointmap"), depth_scale=0.5)),
        ("wrist_undistort", MonoOutput(calib, "wrist_left")),
    ]
    base_ms = None
    for name, out in cases:
        lat, cpu, stages = [], [], {}
        prod = None
        for i in range(a.frames + 3):
            w0, c0 = time.perf_counter(), time.process_time()
            prod = out.process(wrist) if isinstance(out, MonoOutput) else out.process(left, right)
            w, c = (time.perf_counter() - w0) * 1e3, (time.process_time() - c0) * 1e3
            if i >= 3:  # warm-up
                lat.append(w)
                cpu.append(c)
                for k, ms in prod.stage_ms.items():
                    stages.setdefault(k, []).append(ms)
        rec: dict[str, object] = {
            "bench": "cameras",
            "case": name,
            "frames": a.frames,
            "cv2_threads": cv2.getNumThreads(),
            "cpus": os.cpu_count(),
            "latency_ms": _pct(lat),
            "cpu_ms": _pct(cpu),
            "stages_ms_p50": {k: round(float(np.median(s)), 2) for k, s in stages.items()},
        }
        if isinstance(out, StereoOutput):
            rec["raw"] = [calib.cameras["head_left"].width, calib.cameras["head_left"].height]
            rec["out"] = [out.view.width, out.view.height]
            if prod is not None and prod.depth is not None:
                ok = (truth > 0.1) & (truth < 4.0) & (prod.depth > 0)
                rel = np.abs(prod.depth[ok] - truth[ok]) / truth[ok]
                rec["depth_valid"] = round(float(ok.sum() / ((truth > 0.1) & (truth < 4.0)).sum()), 3)
                rec["depth_rel_err_p50"] = round(float(np.median(rel)), 4)
        p50 = float(np.percentile(lat, 50))
        if base_ms is None:
            base_ms = p50
        rec["ratio_vs_rectify_only_p50"] = round(p50 / base_ms, 2)
        print(json.dumps(rec), flush=True)


if __name__ == "__main__":
    main()
