"""Head stereo -> depth -> pointmap on a synthetic scene with known depth, wrist undistortion, the training
geometry of every output, camera poses at capture time, and the stereo matcher plug-in interface.

Stated limits (SGBM on the 512x384 rectified view of 960x600 cameras, 0.10 m baseline, textured planes at
0.6-1.2 m): >= 90 % of the truly visible pixels get depth, median relative error < 1 %, 90th percentile < 3 %.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from calibration.synthetic import SyntheticCamera
from calibration.synthetic_rig import T_wrist
from common.calibration import TRAINING_VIEWS, CalibrationFile
from common.camera_geometry import rectify_pair, view_intrinsics
from common.errors import ConfigError
from common.geometry import pose7_to_T, transform_points
from common.pointmap import valid_points
from common.schemas import RobotState
from common.stereo import RectifiedPair, make_matcher, register_matcher
from services.drivers.cameras.config import CamerasConfig
from services.drivers.cameras.frames import RawFrame, TimedFrame
from services.drivers.cameras.pipeline import CameraPipeline
from services.drivers.cameras.processing import MonoOutput, StereoOutput
from tests.drivers.cameras import scene

SGBM_MIN_VALID, SGBM_MEDIAN_REL, SGBM_P90_REL = 0.90, 0.01, 0.03
IDENT = np.array([0.0, 0, 0, 1, 0, 0, 0])


def robot_state(capture_ns: int, ee_left: np.ndarray) -> RobotState:
    return RobotState(
        seq=0,
        capture_ns=capture_ns,
        joint_names=(),
        q=np.zeros(0),
        dq=np.zeros(0),
        base_pose=IDENT,
        base_velocity=np.zeros(3),
        ee_left=ee_left,
        ee_right=IDENT,
        head_pose=IDENT,
        gripper_widths=np.zeros(2),
    )


@pytest.fixture(scope="module")
def head() -> tuple[Any, np.ndarray]:
    out = StereoOutput(scene.calib(), "head", streams=("rgb", "depth", "pointmap"))
    left, right = scene.head_images()
    return out.process(left, right), scene.head_truth_depth()


def test_sgbm_depth_matches_the_known_scene(head: tuple[Any, np.ndarray]) -> None:
    prod, truth = head
    seen = (truth > 0.1) & (truth < 4.0)
    ok = seen & (prod.depth > 0)
    assert ok.sum() / seen.sum() > SGBM_MIN_VALID
    rel = np.abs(prod.depth[ok] - truth[ok]) / truth[ok]
    assert np.median(rel) < SGBM_MEDIAN_REL and np.percentile(rel, 90) < SGBM_P90_REL


def test_outputs_have_the_training_geometry(head: tuple[Any, np.ndarray]) -> None:
    """512x512 RGB (uint8, RGB order), 4:3 content letterboxed with 64 black rows top and bottom; depth and
    pointmap the same size with nothing in the bars; depth outside [0.1, 4.0] m (the far wall) is 0."""
    prod, truth = head
    v = TRAINING_VIEWS["head"]
    assert (v.width, v.height, v.inner_height, v.pad_top) == (512, 512, 384, 64)
    assert abs(v.hfov_deg - 72.79) < 0.05  # the iPhone 15 Pro main camera's 1303 px focal length at 1920
    assert prod.rgb.shape == (512, 512, 3) and prod.rgb.dtype == np.uint8
    assert prod.depth.shape == (512, 512) and prod.pointmap.shape == (512, 512, 3)
    for a in (prod.rgb, prod.depth, prod.pointmap):
        assert not a[:64].any() and not a[-64:].any()
    assert prod.rgb[64:-64].mean() > 20
    far = truth > 4.0
    assert far.sum() > 1000 and (prod.depth[far] == 0).mean() > 0.95  # a few mismatches may land inside the range
    d = prod.depth[prod.depth > 0]
    assert d.min() >= 0.1 and d.max() <= 4.0


def test_pointmap_is_in_the_rectified_left_optical_frame(head: tuple[Any, np.ndarray]) -> None:
    """Points moved into the physical left camera frame lie on the wall at z = 1.2 m."""
    prod, truth = head
    c = scene.calib()
    rect = rectify_pair(c.cameras["head_left"], c.cameras["head_right"], c.stereo["head"])
    wall = (np.abs(truth - scene.WALL_Z_M) < 0.15) & (prod.depth > 0)
    pts = transform_points(rect.T_left_rect, prod.pointmap[wall])
    on_wall = np.abs(pts[:, 2] - scene.WALL_Z_M) < 0.05
    assert on_wall.mean() > 0.9
    np.testing.assert_array_equal(valid_points(prod.pointmap), prod.depth > 0)
    # x right, y down: the left image half holds points with negative x
    row = prod.pointmap[256]
    assert row[100, 0] < 0 < row[400, 0]


def test_depth_at_half_scale_is_cheaper_and_still_close() -> None:
    out = StereoOutput(scene.calib(), "head", streams=("depth",), depth_scale=0.5)
    prod = out.process(*scene.head_images())
    truth = scene.head_truth_depth()
    ok = (truth > 0.1) & (truth < 4.0) & (prod.depth > 0)
    rel = np.abs(prod.depth[ok] - truth[ok]) / truth[ok]
    assert np.median(rel) < 0.03 and prod.rgb is None


def test_wrist_fisheye_undistorts_to_the_training_pinhole() -> None:
    """A point seen by the fisheye lands where the 224 training pinhole puts it."""
    c = scene.calib()
    out = MonoOutput(c, "wrist_left")
    cam = c.cameras["wrist_left"]
    from calibration.synthetic import Plane

    img = np.zeros((64, 64), np.uint8)
    img[28:36, 28:36] = 255  # a bright square 8 cm wide centred at (0.03, -0.03, 0.5)
    pl = [Plane(np.array([[1, 0, 0, -0.29], [0, 1, 0, -0.35], [0, 0, 1, 0.5], [0, 0, 0, 1.0]]), img, (0.64, 0.64))]
    raw = SyntheticCamera(cam, 2).render(np.eye(4), pl, background=0).image
    prod = out.process(raw)
    assert prod.rgb.shape == (224, 224, 3) and not prod.rgb[:28].any() and not prod.rgb[-28:].any()
    K = view_intrinsics(TRAINING_VIEWS["wrist_left"])
    ys, xs = np.nonzero(prod.rgb[..., 0] > 128)
    centre = np.array([0.03, -0.03, 0.5])
    u, v = K.fx * centre[0] / centre[2] + K.cx, K.fy * centre[1] / centre[2] + K.cy
    assert abs(xs.mean() - u) < 0.5 and abs(ys.mean() - v) < 0.5


def _cfg(**kw: Any) -> CamerasConfig:
    return CamerasConfig(
        calibration="unused.yaml",
        sources={
            "head_left": {"kind": "genicam", "serial": "L"},
            "head_right": {"kind": "genicam", "serial": "R"},
            "wrist_left": {"kind": "uvc", "device": "/dev/fake0", "width": 640, "height": 360},
        },
        streams={"head": ["rgb", "depth", "pointmap"], "wrist_left": ["rgb"]},
        **kw,
    )


class _NoSource:
    has_device_clock = True
    name = "x"


def _pipeline(calib: CalibrationFile, **kw: Any) -> CameraPipeline:
    return CameraPipeline(
        _cfg(**kw),
        calib,
        now_ns=lambda: 0,
        on_frame=lambda k, f: None,
        on_error=lambda t: None,
        source_factory=lambda name, src, role: _NoSource(),  # type: ignore[arg-type,return-value]
    )


def test_frames_carry_the_camera_pose_at_capture_time() -> None:
    """T_base_camera = T_base_link at the capture time (interpolated between states) @ the calibrated mount;
    no state around the capture time -> not published."""
    c = scene.calib()
    pipe = _pipeline(c)
    ms = 1_000_000
    for k, x in ((0, 0.0), (1, 0.1)):  # the left wrist moves 10 cm along base x between two states 10 ms apart
        pipe.add_state(
            robot_state(capture_ns=1000 * ms + 10 * k * ms, ee_left=np.array([0.4 + x, 0.2, 0.9, 1, 0, 0, 0]))
        )
    img = np.zeros((360, 640, 3), np.uint8)
    f = TimedFrame("wrist_left", 7, 1005 * ms, RawFrame(img, 1040 * ms))
    frames = pipe.process("wrist_left", (f, None))
    assert [k for k, _ in frames] == ["rgb"]
    msg = frames[0][1]
    assert (msg.camera_id, msg.seq, msg.capture_ns, msg.receive_ns) == ("wrist_left", 7, 1005 * ms, 1040 * ms)
    assert msg.intrinsics == view_intrinsics(TRAINING_VIEWS["wrist_left"])
    tcp_offset = np.array([0.0, 0.0, -0.2601])
    link = np.eye(4)
    link[:3, 3] = np.array([0.45, 0.2, 0.9]) - tcp_offset
    np.testing.assert_allclose(pose7_to_T(msg.T_base_camera), link @ T_wrist(), atol=1e-9)
    late = TimedFrame("wrist_left", 8, 1200 * ms, RawFrame(img, 1240 * ms))
    assert pipe.process("wrist_left", (late, None)) == [] and pipe.stats["wrist_left"].no_pose == 1


def test_pipeline_refuses_incomplete_configs() -> None:
    c = scene.calib()
    with pytest.raises(ConfigError, match="needs camera 'head_right': add it to 'sources'"):
        CameraPipeline(
            CamerasConfig(
                calibration="x", sources={"head_left": {"kind": "genicam", "serial": "L"}}, streams={"head": ["depth"]}
            ),
            c,
            now_ns=lambda: 0,
            on_frame=lambda k, f: None,
            on_error=lambda t: None,
            source_factory=lambda n, s, r: _NoSource(),  # type: ignore[arg-type,return-value]
        )
    with pytest.raises(ConfigError, match="not an output of the calibration"):
        _pipeline(c.model_copy(update={"outputs": {"head": c.outputs["head"]}}))
    no_timing = c.model_copy(
        update={"cameras": {**c.cameras, "head_right": c.cameras["head_right"].model_copy(update={"timing": None})}}
    )
    with pytest.raises(ConfigError, match=r"no latency measurement \(cameras.head_right.timing\)"):
        _pipeline(no_timing)
    with pytest.raises(ConfigError, match="capture 640x480 but the calibration is for 640x360"):
        CameraPipeline(
            _cfg().model_copy(
                update={
                    "sources": {
                        **_cfg().sources,
                        "wrist_left": _cfg().sources["wrist_left"].model_copy(update={"height": 480}),
                    }
                }
            ),
            c,
            now_ns=lambda: 0,
            on_frame=lambda k, f: None,
            on_error=lambda t: None,
            source_factory=lambda n, s, r: _NoSource(),  # type: ignore[arg-type,return-value]
        )


# ------------------------------------------------------------------------------------------ matcher plug-ins
class OracleMatcher:
    """A plug-in that returns a fixed disparity (stands in for a learned model; the interface is the point)."""

    name = "oracle"

    def __init__(self, pair: RectifiedPair, disparity_px: float) -> None:
        self.pair = pair
        self.disparity_px = disparity_px

    def disparity(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        return np.full(left.shape[:2], self.disparity_px, np.float32)


def make_oracle(pair: RectifiedPair, opts: dict[str, Any]) -> OracleMatcher:
    return OracleMatcher(pair, float(opts["disparity_px"]))


def test_matcher_plugin_by_module_path_sets_the_depth() -> None:
    out = StereoOutput(
        scene.calib(),
        "head",
        streams=("depth",),
        matcher="tests.drivers.cameras.test_pipeline:make_oracle",
        matcher_options={"disparity_px": 20.0},
    )
    prod = out.process(*scene.head_images())
    want = out.view.fx * out.baseline_m / 20.0
    inner = prod.depth[64:-64]
    np.testing.assert_allclose(inner, want, rtol=1e-6)
    assert out.margin_px == 0  # a plug-in matches the view as it is unless told otherwise


def test_matcher_registry_names_and_errors() -> None:
    pair = RectifiedPair(64, 48, 50.0, 0.1)
    register_matcher("oracle_test", make_oracle)
    assert isinstance(make_matcher("oracle_test", pair, {"disparity_px": 3}), OracleMatcher)
    with pytest.raises(ConfigError, match=r"unknown stereo matcher 'foundation'; valid: .*'sgbm'"):
        make_matcher("foundation", pair)
    with pytest.raises(ConfigError, match="cannot be loaded"):
        make_matcher("no.such.module:factory", pair)
    with pytest.raises(ConfigError, match="num_disparities must be a multiple of 16"):
        make_matcher("sgbm", pair, {"num_disparities": 20})


def test_torchscript_plugin_runs_an_exported_model(tmp_path: Any) -> None:
    """The learned-stereo plug-in loads a TorchScript export and runs it (CPU here, CUDA on the robot)."""
    torch = pytest.importorskip("torch")

    class Const(torch.nn.Module):
        def forward(self, left: torch.Tensor, right: torch.Tensor) -> torch.Tensor:
            return torch.full_like(left[:, :1], 12.5) + 0.0 * right[:, :1]

    path = tmp_path / "stereo.pt"
    torch.jit.script(Const()).save(str(path))
    pair = RectifiedPair(70, 50, 50.0, 0.1)
    m = make_matcher("torchscript", pair, {"path": str(path), "device": "cpu"})
    img = np.random.default_rng(0).integers(0, 255, (50, 70, 3), dtype=np.uint8)
    d = m.disparity(img, img)
    assert d.shape == (50, 70) and d.dtype == np.float32
    np.testing.assert_allclose(d, 12.5)
