"""One simulated demonstration in the iPhone export layout (the test scene, a hand-made plan): the files and JSON
are the app's, and ``make ingest`` recovers the simulation's truth within the ARKit error we add."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hommi.data import conventions as cv
from hommi.data.iphone.layout import SIMULATION_KEY, RecordingJson, RecordingName, parse_times
from hommi.data.iphone.video import probe
from simhuman.motion import MotionConfig, Operator, human_motion, upsample
from simhuman.record import RecordConfig, Truth, record_calibration, record_demo
from simhuman.rig import CameraSizes, GripperRig
from simhuman.world import PHYSICS_DT_S, World
from tests.demos.plans import pinch_and_lift
from tests.demos.scene import BlockScene

START = datetime(2026, 5, 1, 10, 0, 0, tzinfo=UTC)
SIZES = CameraSizes(head_main=(320, 240), wrist_main=(160, 120), ultrawide=(640, 480))


@dataclass
class Verdict:
    success: bool
    detail: dict = field(default_factory=dict)


@dataclass
class Recorded:
    root: Path
    prefix: str
    truth: Truth
    result: object
    cfg: RecordConfig


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Recorded:
    root = tmp_path_factory.mktemp("sim") / "export"
    cfg = RecordConfig(sizes=SIZES, session="simtest")
    w = World.build(BlockScene(), cfg.gripper, cfg.cap, cfg.sizes)
    try:
        cal = {}
        for k, side in enumerate(("left", "right")):
            mujoco.mj_resetData(w.model, w.data)
            cal[side], _ = record_calibration(
                w, side, root=root, start=START, rand=100 + k, cfg=cfg, rng=np.random.default_rng(k)
            )
        mujoco.mj_resetData(w.model, w.data)
        w.scene.randomize(w.model, w.data, np.random.default_rng(0))
        rng = np.random.default_rng(7)
        op = Operator(height_m=1.82)
        plan = pinch_and_lift(w.scene, duration_s=5.5)
        m = upsample(human_motion(plan, op, cfg.cap, MotionConfig(), rng), np.arange(0, 5.5, PHYSICS_DT_S))
        for side, T in (("left", m.T_left[0]), ("right", m.T_right[0])):
            w.hold_fingers(side, 0.075)
            w.place_gripper(side, T)
        w.forward()
        name = RecordingName.make(START.replace(minute=2), 4242, cfg.session, "demonstration", "head")
        truth = Truth()
        res = record_demo(
            w,
            m,
            root=root,
            name=name,
            start=START.replace(minute=2),
            seed=11,
            task="test_block",
            operator=op,
            plan_s=5.5,
            judge=lambda: Verdict(False, {"why": 1.0}),  # a failed demonstration: labelled, never hidden
            cfg=cfg,
            calibration_names=cal,
            rng=rng,
            truth=truth,
        )
    finally:
        w.close()
    return Recorded(root, name.prefix, truth, res, cfg)


def _json(r: Recorded, side: str) -> tuple[Path, RecordingJson]:
    p = Path(r.result.files[side])
    return p, RecordingJson.model_validate(json.loads(p.read_text()))


def test_files_and_json_are_the_apps(recorded: Recorded) -> None:
    for side in ("left", "right", "head"):
        p, m = _json(recorded, side)
        assert p.parent.parent.name == "2026-05-01" and p.parent.name == f"{recorded.prefix}_{side}"
        stem = p.name[: -len(".json")]
        n = m.frameCount
        assert n == len(m.poseTimes) == len(m.rgbTimes) == len(m.poseTransforms) == len(m.ultrawideRGBTimes) > 300
        assert all(s.endswith("Z") and len(s) == 24 for s in m.poseTimes[:5])
        assert np.all(np.diff(parse_times(m.poseTimes, "poseTimes")) >= 0)
        uw = [s for s in m.ultrawideRGBTimes if s]
        assert abs(len(uw) - n / 6) <= 1 and m.ultrawideRGBTimes[1] == ""
        w, h = SIZES.head_main if side == "head" else SIZES.wrist_main
        info = probe(p.parent / f"{stem}_rgb.mp4")
        assert (info.width, info.height, info.n_frames) == (w, h, n)
        K = np.asarray(m.mainCameraIntrinsics)
        assert np.allclose(K, GripperRig.K_main((w, h))) and 0 < K[0, 2] < w
        assert probe(p.parent / f"{stem}_ultrawidergb.mp4").n_frames == len(uw)
        sim = json.loads(p.read_text())[SIMULATION_KEY]
        assert sim["seed"] == 11 and sim["operatorHeightM"] == 1.82 and sim["success"] is False
        assert m.sidesPresent == ["left", "right", "head"] and m.hasRGB and m.hasUltrawideRGB
        if side == "head":
            assert m.hasDepth and m.isVoiceHost
            size = (p.parent / f"{stem}_depth.raw").stat().st_size
            assert size == len(m.depthTimes) * 256 * 192 * 2 and not any(m.depthFrameIsRepeat)
            d = np.fromfile(p.parent / f"{stem}_depth.raw", "<f2").reshape(-1, 192, 256)
            assert 0.3 < float(np.median(d[0][d[0] > 0])) < 5.0
        else:
            assert not m.hasDepth and m.gripperCalibrationRunName.endswith(f"grippercalibration_{side}")


def test_poses_are_row_major_world_from_camera_in_arkit_axes(recorded: Recorded) -> None:
    _, m = _json(recorded, "head")
    T_W_I = np.asarray(m.poseTransforms)
    assert np.allclose(T_W_I[:, 3], [0, 0, 0, 1])  # row-major: translation in the last column
    # gravity-aligned, y up: the cap is 1.5-1.8 m above the floor on ARKit's y axis
    assert 1.5 < np.median(T_W_I[:, 1, 3]) < 1.8
    # camera z points back toward the user: the optical axis (-z) looks down at the block (negative y)
    assert np.median(-T_W_I[:, 1, 2]) < -0.3
    _, T_true, _ = recorded.truth.arrays("head")
    err = np.linalg.norm(cv.arkit_world_to_ours(T_W_I)[:, :3, 3] - T_true[:, :3, 3], axis=1)
    assert 0.001 < err.mean() < 0.012  # the ARKit error we add (mean 5 mm), nothing else


@pytest.mark.integration
def test_ingest_recovers_the_simulation(recorded: Recorded, tmp_path: Path) -> None:
    from hommi.data.ingest.config import IngestConfig
    from hommi.data.ingest.run import ingest
    from hommi.data.store import Dataset

    out = tmp_path / "ds.zarr"
    res = ingest(recorded.root, out, IngestConfig(workers=1), progress=False)
    assert [e.status for e in res.episodes] == ["written"], [(e.status, e.reasons) for e in res.episodes]
    ep = Dataset(out).episode(0)
    assert ep.meta.origin == "sim" and ep.meta.task == "test_block" and ep.meta.operator_height_m == 1.82
    assert ep.meta.success is False
    s = ep.steps
    head_off = recorded.result.clocks["head"]["offset_s"]
    t_rec = s.timestamps_ns * 1e-9 - head_off - START.replace(minute=2).timestamp()  # grid on the head's clock
    rig = recorded.cfg.gripper
    for k, (side, T) in enumerate((("left", s.T_left), ("right", s.T_right))):
        tt, T_I, opening = recorded.truth.arrays(side)
        T_P = T_I @ np.linalg.inv(rig.T_P_I())  # the true TCP
        j = np.clip(np.searchsorted(tt, t_rec), 1, tt.size - 1)
        near = np.where(np.abs(tt[j] - t_rec) < np.abs(tt[j - 1] - t_rec), j, j - 1)
        ok = np.abs(tt[near] - t_rec) < 0.01
        dp = np.linalg.norm(T[ok, :3, 3] - T_P[near[ok], :3, 3], axis=1)
        assert dp.mean() < 0.009 and np.percentile(dp, 95) < 0.02, (side, dp.mean(), np.percentile(dp, 95))
        R = np.einsum("nji,njk->nik", T[ok, :3, :3], T_P[near[ok], :3, :3])
        ang = np.degrees(np.arccos(np.clip((np.trace(R, axis1=1, axis2=2) - 1) / 2, -1, 1)))
        assert ang.mean() < 1.5, (side, ang.mean())
        dw = np.abs(s.widths[ok, k] - opening[near[ok]])
        assert np.median(dw) < 0.002, (side, np.median(dw))
    # the left hand pinched the 16 mm fold: the ingest's width there is the squeezed fold
    held = (t_rec > 3.3) & (t_rec < 4.7)
    assert 0.008 < np.median(s.widths[held, 0]) < 0.017
