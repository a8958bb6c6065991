"""Codec benchmark: pack/unpack of a 512x512x3 RGB CameraFrame (and a pointmap), vs raw ``tobytes`` baseline.

python -m common.bench_codec     # one JSON line per case
"""

from __future__ import annotations

import json
import time

import numpy as np

from common import codec
from common.schemas import CameraFrame, Intrinsics


def _time(fn, n: int) -> np.ndarray:  # type: ignore[no-untyped-def]
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn()
        out[i] = (time.perf_counter_ns() - t0) / 1e3
    return out


def main(n: int = 300) -> None:
    rng = np.random.default_rng(0)
    cases = {
        "rgb512": ("rgb8", rng.integers(0, 255, (512, 512, 3), dtype=np.uint8)),
        "pointmap512": ("xyz32f", rng.random((512, 512, 3), dtype=np.float32)),
    }
    for name, (enc, data) in cases.items():
        K = Intrinsics(width=512, height=512, fx=300, fy=300, cx=256, cy=256)
        msg = CameraFrame(
            camera_id="head",
            seq=1,
            capture_ns=1,
            receive_ns=2,
            encoding=enc,
            intrinsics=K,  # type: ignore[arg-type]
            T_base_camera=np.array([0, 0, 1, 1, 0, 0, 0.0]),
            data=data,
        )
        payload = codec.encode(msg)
        pack = _time(lambda msg=msg: codec.encode(msg), n)
        unpack = _time(lambda p=payload: codec.decode(p, CameraFrame), n)
        base = _time(lambda d=data: d.tobytes(), n)
        print(
            json.dumps(
                {
                    "bench": "codec",
                    "case": name,
                    "bytes": len(payload),
                    "pack_p50_us": round(float(np.percentile(pack, 50)), 1),
                    "pack_p99_us": round(float(np.percentile(pack, 99)), 1),
                    "unpack_p50_us": round(float(np.percentile(unpack, 50)), 1),
                    "unpack_p99_us": round(float(np.percentile(unpack, 99)), 1),
                    "tobytes_p50_us": round(float(np.percentile(base, 50)), 1),
                    "pack_vs_tobytes_p50": round(float(np.percentile(pack, 50) / np.percentile(base, 50)), 2),
                }
            )
        )


if __name__ == "__main__":
    main()
