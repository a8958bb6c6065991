"""Dataset -> calibration file: detect the board in every image, fit every camera, every stereo pair and every
mount, attach the output streams, keep earlier latency measurements, and check the result against the limits."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from tqdm import tqdm

from calibration.board import BoardDetector, Detection
from calibration.dataset import Dataset
from calibration.hand_eye import board_on_link, static_board
from calibration.intrinsics import CalibrationError, board_pose, calibrate_intrinsics
from calibration.stereo_pair import calibrate_pair
from common.calibration import (
    TRAINING_VIEWS,
    CalibrationFile,
    CameraIntrinsics,
    CameraMount,
    Limits,
    OutputStream,
    StereoPairCalibration,
)

log = logging.getLogger("hommi.calibration")

#: (joints, link) -> 4x4 link pose in the base frame (``calibration.kinematics.ModelKinematics.T_base_link``)
LinkPoses = Callable[[dict[str, float], str], np.ndarray]


@dataclass
class Detections:
    """Per camera, per shot index: the board detection (None = not seen) and the image size."""

    found: dict[str, list[Detection | None]] = field(default_factory=dict)
    sizes: dict[str, tuple[int, int]] = field(default_factory=dict)


def detect_all(ds: Dataset, *, progress: bool = True) -> Detections:
    det = BoardDetector(ds.spec.board)
    out = Detections({c: [] for c in ds.spec.cameras})
    for shot in tqdm(ds.shots, desc="detect", unit="shot", disable=not progress):
        for cam in ds.spec.cameras:
            img = ds.image(shot, cam)
            if img is None:
                out.found[cam].append(None)
                continue
            size = (img.shape[1], img.shape[0])
            if out.sizes.setdefault(cam, size) != size:
                raise CalibrationError(f"camera {cam}: images of different sizes {out.sizes[cam]} and {size}")
            out.found[cam].append(det.detect(img))
    return out


def default_outputs(ds: Dataset) -> dict[str, OutputStream]:
    """Training views for the usual camera ids: head <- stereo 'head', wrist_<side> <- camera 'wrist_<side>'."""
    out = {}
    if "head" in ds.spec.stereo:
        out["head"] = OutputStream(stereo="head", view=TRAINING_VIEWS["head"])
    for w in ("wrist_left", "wrist_right"):
        if w in ds.spec.cameras:
            out[w] = OutputStream(camera=w, view=TRAINING_VIEWS[w])
    return out


def solve(
    ds: Dataset,
    link_poses: LinkPoses | None,
    *,
    limits: Limits | None = None,
    previous: CalibrationFile | None = None,
    progress: bool = True,
) -> CalibrationFile:
    """Fit everything the dataset asks for. ``link_poses`` is needed when the dataset has mounts. Latency
    measurements (``cameras.<c>.timing``) of ``previous`` are kept for cameras of the same name."""
    spec = ds.spec
    dets = detect_all(ds, progress=progress)
    cams: dict[str, CameraIntrinsics] = {}
    for cam, model in spec.cameras.items():
        if cam not in dets.sizes:
            raise CalibrationError(f"camera {cam}: no images in the dataset")
        w, h = dets.sizes[cam]
        fit = calibrate_intrinsics([d for d in dets.found[cam] if d is not None], spec.board, model, w, h)
        timing = previous.cameras[cam].timing if previous is not None and cam in previous.cameras else None
        cams[cam] = fit.model_copy(update={"timing": timing})
        log.info("intrinsics", extra={"camera": cam, "rms_px": fit.rms_px, "views": fit.views})
    pairs: dict[str, StereoPairCalibration] = {}
    for name, (a, b) in spec.stereo.items():
        views = [
            (da, db) for da, db in zip(dets.found[a], dets.found[b], strict=True) if da is not None and db is not None
        ]
        pairs[name] = calibrate_pair(cams[a], cams[b], views, spec.board, (a, b))
    mounts: dict[str, CameraMount] = {}
    for cam, m in spec.mounts.items():
        if link_poses is None:
            raise CalibrationError("the dataset has mounts: hand-eye needs the robot model's forward kinematics")
        T_link, T_holder, T_cb = [], [], []
        for shot, d in zip(ds.shots, dets.found[cam], strict=True):
            if d is None:
                continue
            T_cb.append(board_pose(cams[cam], d, spec.board))
            T_link.append(link_poses(shot.joints, m.link))
            if m.holder is not None:
                T_holder.append(link_poses(shot.joints, m.holder))
        res = static_board(T_link, T_cb) if m.method == "static_board" else board_on_link(T_link, T_holder, T_cb)
        mounts[cam] = CameraMount(
            link=m.link,
            T_link_camera=res.pose7(),
            method=m.method,
            rot_rms_deg=res.rot_rms_deg,
            trans_rms_mm=res.trans_rms_mm,
            views=res.views,
        )
    if spec.outputs is None:
        outputs = default_outputs(ds)
    else:
        outputs = {
            k: OutputStream(stereo=o.stereo, camera=o.camera, view=o.view or TRAINING_VIEWS[k])
            for k, o in spec.outputs.items()
        }
    return CalibrationFile(
        robot_id=spec.robot_id,
        board=spec.board,
        limits=limits or Limits(),
        cameras=cams,
        stereo=pairs,
        mounts=mounts,
        outputs=outputs,
    )
