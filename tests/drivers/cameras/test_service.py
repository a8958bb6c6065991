"""The camera driver as a zenoh service on fakes of harvesters and VideoCapture (real time, loose bounds): the
sim's keys and messages, latency-corrected capture times, health counters, a disconnected wrist camera that
reconnects while the head keeps publishing."""

from __future__ import annotations

import asyncio
import functools
import time
from pathlib import Path

import numpy as np
import pytest
import zenoh

from common import codec
from common.calibration import OutputStream, save_calibration, training_view
from common.camera_geometry import view_intrinsics
from common.schemas import CameraFrame, RobotState
from common.service import query_health, zenoh_config
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.genicam import GenICamCamera
from services.drivers.cameras.service import run
from services.drivers.cameras.uvc import UvcCamera
from tests.drivers.cameras import scene
from tests.drivers.cameras.fakes import FakeGenICamDevice, FakeHarvester, FakeVideoCapture, WallFakeClock
from tests.harness import client_config, router, running, wait_for

pytestmark = pytest.mark.integration
MS = 1_000_000
IDENT = np.array([0.0, 0, 0, 1, 0, 0, 0])


def _calibration(tmp: Path) -> Path:
    c = scene.calib()
    small = {
        "head": OutputStream(stereo="head", view=training_view(128)),
        "wrist_left": OutputStream(camera="wrist_left", view=training_view(96)),
    }
    return save_calibration(c.model_copy(update={"outputs": small}), tmp / "rby1.yaml", check=False)


def _state(t_ns: int, seq: int) -> RobotState:
    return RobotState(
        seq=seq,
        capture_ns=t_ns,
        joint_names=(),
        q=np.zeros(0),
        dq=np.zeros(0),
        base_pose=IDENT,
        base_velocity=np.zeros(3),
        ee_left=np.array([0.5, 0.2, 0.9, 1, 0, 0, 0]),
        ee_right=IDENT,
        head_pose=np.array([0.1, 0, 1.4, 1, 0, 0, 0]),
        gripper_widths=np.zeros(2),
    )


async def test_service_publishes_the_sim_streams_and_survives_a_replug(port: int, tmp_path: Path) -> None:
    clock = WallFakeClock()
    left_img, right_img = scene.head_images()
    left = FakeGenICamDevice("L", clock, lambda t: left_img, width=960, height=600, transfer_ns=15 * MS)
    right = FakeGenICamDevice("R", clock, lambda t: right_img, width=960, height=600, primary=left)
    wrist_img = np.full((360, 640, 3), (200, 100, 30), np.uint8)
    wrist = {"present": True, "caps": []}

    def capture(device: str) -> FakeVideoCapture:
        cap = FakeVideoCapture(
            clock, lambda t: wrist_img, width=640, height=360, transfer_ns=35 * MS, present=wrist["present"]
        )
        wrist["caps"].append(cap)
        return cap

    def factory(name: str, src: object, role: str) -> object:
        if name == "wrist_left":
            return UvcCamera(name, src, rate_hz=20.0, now_ns=clock.now_ns, capture_factory=capture)  # type: ignore[arg-type]
        h = FakeHarvester([left, right])
        return GenICamCamera(
            name,
            src,
            producers=["/fake.cti"],
            role=role,
            rate_hz=20.0,  # type: ignore[arg-type]
            now_ns=clock.now_ns,
            harvester_factory=lambda: h,
        )

    cfg = CamerasConfig(
        zenoh=client_config(port),
        calibration=str(_calibration(tmp_path)),
        sources={
            "head_left": {"kind": "genicam", "serial": "L"},
            "head_right": {"kind": "genicam", "serial": "R"},
            "wrist_left": {"kind": "uvc", "device": "/dev/fake0", "width": 640, "height": 360},
        },
        streams={"head": ["rgb", "depth", "pointmap"], "wrist_left": ["rgb"]},
        stall_s=0.5,
        reconnect_s=0.2,
        health_period_s=0.1,
    )
    got: dict[str, list[tuple[int, CameraFrame]]] = {}
    with router(port):
        async with running("cameras", cfg, functools.partial(run, source_factory=factory)) as rt:
            k = rt.keys
            s = await asyncio.to_thread(zenoh.open, zenoh_config(client_config(port)))
            stop = asyncio.Event()
            task: asyncio.Task[None] | None = None
            try:

                def on(sample: zenoh.Sample) -> None:
                    f = codec.decode(sample.payload.to_bytes(), CameraFrame)
                    kind = str(sample.key_expr).rsplit("/", 1)[1]
                    got.setdefault(f"{f.camera_id}/{kind}", []).append((time.monotonic_ns(), f))

                sub = s.declare_subscriber(k.cameras, on)
                pub = s.declare_publisher(k.robot_state)

                async def states() -> None:
                    i = 0
                    while not stop.is_set():
                        pub.put(codec.encode(_state(time.monotonic_ns(), i)))
                        i += 1
                        await asyncio.sleep(0.01)

                task = asyncio.create_task(states())
                await wait_for(
                    lambda: all(
                        len(got.get(n, [])) >= 5 for n in ("head/rgb", "head/depth", "head/pointmap", "wrist_left/rgb")
                    ),
                    timeout=60,
                )
                h = await asyncio.to_thread(query_health, s, k, "cameras")
                assert h is not None and h.state == "ready"
                assert h.metrics["head_left_device_stamps"] == 1.0 and "wrist_left_device_stamps" not in h.metrics
                # counters lag 0.1 s; unpaired frames happen here when a reader thread is starved (2 busy cores)
                assert h.counters["head_pairs"] >= 3 and h.counters["head_unpaired_right"] <= h.counters["head_pairs"]
                # unplug the wrist camera: the head keeps publishing, health reports the fault
                wrist["present"] = False
                wrist["caps"][-1].unplugged = True
                await wait_for(lambda: rt.state == "fault", timeout=20)
                n_head = len(got["head/rgb"])
                await wait_for(lambda: len(got["head/rgb"]) >= n_head + 3, timeout=30)
                h = await asyncio.to_thread(query_health, s, k, "cameras")
                assert h is not None and h.metrics["wrist_left_up"] == 0.0 and h.counters["wrist_left_disconnects"] == 1
                assert any("wrist_left" in e for e in h.errors)
                wrist["present"] = True
                n_wrist = len(got["wrist_left/rgb"])
                await wait_for(lambda: len(got["wrist_left/rgb"]) >= n_wrist + 3, timeout=30)
                await wait_for(lambda: rt.state == "ready", timeout=10)
                assert rt.counters["wrist_left_reconnects"] == 1
                sub.undeclare()
                pub.undeclare()
            finally:
                stop.set()
                await asyncio.gather(*([task] if task else []), return_exceptions=True)
                s.close()
    head = [f for _, f in got["head/rgb"]]
    pm = got["head/pointmap"][-1][1]
    assert head[-1].intrinsics == view_intrinsics(training_view(128)) and head[-1].data.shape == (128, 128, 3)
    assert (
        pm.encoding == "xyz32f" and pm.data.shape == (128, 128, 3) and (pm.data[..., 2] > 0).mean() > 0.4
    )  # 25 % letterbox, the far wall
    wr = got["wrist_left/rgb"][-1][1]
    assert wr.data.shape == (96, 96, 3) and tuple(wr.data[48, 48]) == (200, 100, 30)  # RGB order
    # capture times: device stamps of the left camera mapped to the robot clock, -2.5 ms latency corrected
    exposures = set(left.exposures)
    for f in head[-5:]:
        assert min(abs(f.capture_ns - 2.5 * MS - e) for e in exposures) < 0.2 * MS
        assert f.receive_ns - f.capture_ns > 10 * MS  # delivered after the 15 ms transfer
    seqs = [f.seq for f in head]
    assert seqs == sorted(seqs)
    # wrist: receive time minus the 35 ms measured latency = its exposure (exactly so in test_sources)
    caps = [e for c in wrist["caps"] for e in c.exposures]
    # (real time on a busy machine: a frame read late is stamped late, never early)
    for _, f in got["wrist_left/rgb"][-3:]:
        late = min(f.capture_ns - e for e in caps if e <= f.capture_ns + 2 * MS)
        assert -2 * MS <= late < 50 * MS
