"""``make ingest SRC=run.mcap``: a recording of the pipeline becomes a robot episode of the same dataset."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common import codec
from common.geometry import T_to_pose7, make_T, pose7_to_T, rot_z
from common.schemas import CameraFrame, Intrinsics, RobotState, WbcTarget
from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.run import ingest
from hommi.data.input_error import InputError
from hommi.data.store import Dataset
from recording.writer import Received, RecordingWriter

P = "hommi/@v1/rby1"
K = Intrinsics(width=64, height=48, fx=50.0, fy=50.0, cx=31.5, cy=23.5)
T_BASE_HEAD_CAM = np.array([0.1, 0.0, 1.3, 1.0, 0.0, 0.0, 0.0])


def _state(t_ns: int) -> RobotState:
    s = t_ns * 1e-9
    base = T_to_pose7(make_T(rot_z(0.1 * s), np.array([0.2 * s, 0.0, 0.0])))
    return RobotState(
        seq=t_ns // 10_000_000,
        capture_ns=t_ns,
        joint_names=("a",),
        q=np.zeros(1),
        dq=np.zeros(1),
        base_pose=base,
        base_velocity=np.zeros(3),
        ee_left=np.array([0.5 + 0.1 * s, 0.2, 1.0, 1, 0, 0, 0.0]),
        ee_right=np.array([0.5, -0.2, 1.0 + 0.05 * s, 1, 0, 0, 0.0]),
        head_pose=np.array([0.1, 0, 1.4, 1, 0, 0, 0.0]),
        gripper_widths=np.array([0.02 + 0.01 * s, 0.05]),
    )


def write_run(
    path: Path, seconds: float = 1.5, *, cameras: tuple[str, ...] = ("head", "wrist_left", "wrist_right")
) -> None:
    w = RecordingWriter(path)
    for k in range(int(seconds * 100)):
        t = 1_000_000_000 + k * 10_000_000
        w.add(Received(f"{P}/state/robot", codec.encode(_state(t)), t + 1_000_000))
        if k % 10 == 0:
            g = WbcTarget(
                seq=k,
                start_ns=t,
                duration_ns=100_000_000,
                ee_left=np.array([0.5, 0.2, 1, 1, 0, 0, 0.0]),
                ee_right=np.array([0.5, -0.2, 1, 1, 0, 0, 0.0]),
                look_at=np.array([1.0, 0.0, 0.01 * k]),
                gripper_widths=np.zeros(2),
            )
            w.add(Received(f"{P}/bridge/target", codec.encode(g), t + 1_000_000))
        if k % 5 == 0:
            for cam in cameras:
                img = np.full((48, 64, 3), k % 255, np.uint8)
                f = CameraFrame(
                    camera_id=cam,
                    seq=k,
                    capture_ns=t,
                    receive_ns=t + 5_000_000,
                    encoding="rgb8",
                    intrinsics=K,
                    T_base_camera=T_BASE_HEAD_CAM,
                    data=img,
                )
                w.add(Received(f"{P}/sensors/camera/{cam}/rgb", codec.encode(f), t + 5_000_000))
            d = CameraFrame(
                camera_id="head",
                seq=k,
                capture_ns=t,
                receive_ns=t + 5_000_000,
                encoding="depth32f",
                intrinsics=K,
                T_base_camera=T_BASE_HEAD_CAM,
                data=np.full((48, 64), 1.5, np.float32),
            )
            w.add(Received(f"{P}/sensors/camera/head/depth", codec.encode(d), t + 5_000_000))
    w.close()


def test_robot_run_episode(tmp_path: Path) -> None:
    run = tmp_path / "run.mcap"
    write_run(run)
    out = tmp_path / "ds.zarr"
    res = ingest(run, out, IngestConfig(), progress=False)
    assert [e.status for e in res.episodes] == ["written"]
    ds = Dataset(out)
    ep = ds.episode(0)
    s = ep.steps
    assert ep.meta.origin == "robot" and Dataset(out).step_rate_hz == 60.0
    t = s.timestamps_ns
    ref = [_state(int(x)) for x in t]
    assert np.allclose(s.T_left[:, :3, 3], [r.ee_left[:3] for r in ref], atol=1e-9)
    assert np.allclose(s.widths, [r.gripper_widths for r in ref], atol=1e-9)
    # look-at: the target in force; head camera pose: odom<-base at the step @ the frame's T_base_camera
    assert np.all(s.look_at[:, 0] == 1.0)
    i = len(s) // 2
    want = pose7_to_T(ref[i].base_pose) @ pose7_to_T(T_BASE_HEAD_CAM)
    assert np.allclose(s.T_head_camera[i], want, atol=1e-6)
    # 20 Hz frames at 60 Hz steps: each shown for three steps, the latest at or before the step
    v = s.rgb["wrist_left"][:, 112, 112, 0].astype(int)
    k_latest = ((t - 1_000_000_000) // 50_000_000) * 5
    assert np.all(v == k_latest % 255)
    # ... and stored once each (the frame index repeats it): 20 Hz of storage, not 60 Hz
    n_frames = len(np.unique(k_latest))
    assert ds.n_frames("rgb", "wrist_left") == n_frames == ds.n_frames("pointmap", "head")
    assert ds.layout.frame_index["rgb_head"].max() + 1 == n_frames and len(s) >= 3 * n_frames - 3
    assert s.rgb["head"].shape[1:] == (512, 512, 3) and s.pointmaps["head"].shape[1:] == (256, 256, 3)
    assert np.allclose(s.pointmaps["head"][0, 128, 128, 2], 1.5, atol=1e-3)
    # idempotent
    again = ingest(run, out, IngestConfig(), progress=False)
    assert [e.status for e in again.episodes] == ["skipped"]
    # a changed config: re-ingested in place (or stale and kept)
    other = IngestConfig(qa={"max_speed_m_s": 4.0})
    kept = ingest(run, out, other.model_copy(update={"replace_changed": False}), progress=False)
    assert [e.status for e in kept.episodes] == ["stale"] and not kept.ok
    replaced = ingest(run, out, other, progress=False)
    assert [e.status for e in replaced.episodes] == ["replaced"]
    ds2 = Dataset(out)
    assert ds2.n_episodes == 1 and len(ds2) == len(s) and ds2.dead_rows == len(s)
    assert ds2.episodes[0].meta.ingest_fingerprint != ep.meta.ingest_fingerprint


def test_robot_run_missing_camera(tmp_path: Path) -> None:
    run = tmp_path / "run.mcap"
    write_run(run, 0.6, cameras=("head", "wrist_left"))
    with pytest.raises(InputError, match=r"run\.mcap: has no rgb frames for cameras \['wrist_right'\]"):
        ingest(run, tmp_path / "ds.zarr", IngestConfig(), progress=False)
    assert not (tmp_path / "ds.zarr").exists()
