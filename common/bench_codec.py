"""Codec benchmark: pack/unpack of a 512x512x3 RGB CameraFrame (and a pointmap), vs raw ``tobytes`` baseline;
and the small control-loop messages every tick decodes (RobotState, Clock, ClockAck, RobotCommand), decode
vs the bare ``msgpack.unpackb`` of the same bytes (no array hook, no validation: the floor) in the same run.

python -m common.bench_codec     # one JSON line per case
"""

from __future__ import annotations

import json
import time

import msgpack
import numpy as np

from common import codec
from common.robot_model import COMMAND_JOINTS
from common.schemas import CameraFrame, Clock, ClockAck, Intrinsics, Message, RobotCommand, RobotState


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


def control_messages() -> dict[str, Message]:
    """One of each message the WBC and the bridge decode or encode every 10 ms tick (the robot's 22 joints)."""
    rng = np.random.default_rng(0)
    n = len(COMMAND_JOINTS)
    pose = np.array([0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0])
    keys = {"hommi/@v1/rby1/state/robot": 100, "hommi/@v1/rby1/bridge/target": 9, "hommi/@v1/rby1/robot/command": 99}
    return {
        "RobotState": RobotState(
            seq=100,
            capture_ns=10**9,
            joint_names=COMMAND_JOINTS,
            q=rng.random(n),
            dq=rng.random(n),
            base_pose=pose,
            base_velocity=np.zeros(3),
            ee_left=pose,
            ee_right=pose,
            head_pose=pose,
            gripper_widths=np.array([0.05, 0.06]),
        ),
        "Clock": Clock(t_ns=10**9, step=100, seqs=keys),
        "ClockAck": ClockAck(service="wbc", t_ns=10**9, step=100, seqs={"hommi/@v1/rby1/robot/command": 99}),
        "RobotCommand": RobotCommand(
            seq=99,
            stamp_ns=10**9,
            joint_names=COMMAND_JOINTS,
            q=rng.random(n),
            dq=rng.random(n),
            base_velocity=np.zeros(3),
            gripper_widths=np.array([0.05, 0.06]),
        ),
    }


def main_control(n: int = 3000) -> None:
    for name, msg in control_messages().items():
        payload = codec.encode(msg)
        cls = type(msg)
        unpack = _time(lambda p=payload, c=cls: codec.decode(p, c), n)
        pack = _time(lambda m=msg: codec.encode(m), n)
        base = _time(lambda p=payload: msgpack.unpackb(p, raw=False), n)
        print(
            json.dumps(
                {
                    "bench": "codec",
                    "case": name,
                    "bytes": len(payload),
                    "pack_p50_us": round(float(np.percentile(pack, 50)), 2),
                    "unpack_p50_us": round(float(np.percentile(unpack, 50)), 2),
                    "unpack_p99_us": round(float(np.percentile(unpack, 99)), 2),
                    "unpackb_p50_us": round(float(np.percentile(base, 50)), 2),
                    "unpack_vs_unpackb_p50": round(float(np.percentile(unpack, 50) / np.percentile(base, 50)), 2),
                }
            )
        )


if __name__ == "__main__":
    main()
    main_control()
