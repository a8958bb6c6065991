"""``python -m calibration``: print a board, solve a dataset into the robot's calibration file, check a file.

    python -m calibration board --out board.png [--px-per-mm 10]
    python -m calibration solve DATASET --out calib/rby1.yaml [--mjcf model.xml] [--set limits.max_rms_px=0.4]
    python -m calibration check calib/rby1.yaml

A dataset is recorded live with ``python -m services.drivers.cameras.capture`` (next to the camera driver: it
opens the cameras and ``state/robot``, which this library must not); ``calibration.dataset`` is the format.
``solve`` writes nothing when a fit violates the limits (exit code 1, each problem listed) and keeps the latency
measurements of an existing file at ``--out``. The last stdout line is a JSON summary.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

import cv2
import yaml

from calibration.board import board_image
from calibration.dataset import Dataset
from calibration.intrinsics import CalibrationError
from calibration.solve import solve
from common.calibration import BoardSpec, Limits, PoorCalibration, load_calibration, save_calibration
from common.camera_geometry import Undistorter, rectify_pair
from common.errors import HommiError


def _limits(sets: list[str]) -> Limits:
    data: dict[str, object] = {}
    for item in sets:
        key, _, value = item.partition("=")
        if not key.startswith("limits.") or not value:
            raise HommiError(f"--set {item!r}: expected limits.<field>=<value>; fields: {list(Limits.model_fields)}")
        data[key.removeprefix("limits.")] = yaml.safe_load(value)
    return Limits.model_validate(data)


def cmd_board(a: argparse.Namespace) -> dict[str, object]:
    spec = BoardSpec() if a.board is None else BoardSpec.model_validate_json(a.board)
    img = board_image(spec, a.px_per_mm * 1000.0, margin_px=round(a.px_per_mm * 10))
    if not cv2.imwrite(a.out, img):
        raise HommiError(f"cannot write {a.out}")
    return {"board": spec.model_dump(), "out": a.out, "px_per_mm": a.px_per_mm, "size_px": list(img.shape[::-1])}


def cmd_solve(a: argparse.Namespace) -> dict[str, object]:
    ds = Dataset(a.dataset)
    kin = None
    if ds.spec.mounts:
        from calibration.kinematics import ModelKinematics

        kin = ModelKinematics(a.mjcf).T_base_link
    out = Path(a.out)
    previous = load_calibration(out) if out.is_file() else None
    calib = solve(ds, kin, limits=_limits(a.set), previous=previous, progress=not a.quiet)
    summary = {
        "cameras": {k: {"rms_px": round(c.rms_px, 4), "views": c.views} for k, c in calib.cameras.items()},
        "stereo": {
            k: {"rms_px": round(s.rms_px, 4), "baseline_m": round(s.baseline_m, 5)} for k, s in calib.stereo.items()
        },
        "mounts": {
            k: {"rot_rms_deg": round(m.rot_rms_deg, 4), "trans_rms_mm": round(m.trans_rms_mm, 3)}
            for k, m in calib.mounts.items()
        },
    }
    save_calibration(calib, out)
    return {**summary, "written": str(out)}


def cmd_check(a: argparse.Namespace) -> dict[str, object]:
    calib = load_calibration(a.file)
    cover = {}
    for name, o in calib.outputs.items():
        if o.stereo is not None:
            pair = calib.pair(o.stereo)
            rect = rectify_pair(calib.camera(pair.left), calib.camera(pair.right), pair)
            cover[name] = min(
                Undistorter.for_view(calib.camera(pair.left), o.view, rect.R_left, supersample=1).coverage,
                Undistorter.for_view(calib.camera(pair.right), o.view, rect.R_right, supersample=1).coverage,
            )
        else:
            cover[name] = Undistorter.for_view(calib.camera(str(o.camera)), o.view, supersample=1).coverage
    problems = calib.problems()
    # an output view wider than what the camera sees leaves black borders the policy never saw
    problems += [f"outputs.{k}: the camera sees only {v:.0%} of the view" for k, v in cover.items() if v < 0.98]
    return {"file": a.file, "problems": problems, "view_coverage": cover}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m calibration", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("board", help="write a printable ChArUco board image")
    b.add_argument("--out", required=True)
    b.add_argument("--px-per-mm", type=float, default=10.0)
    b.add_argument("--board", help="board spec as JSON (default: the file format's default board)")
    s = sub.add_parser("solve", help="dataset directory -> calibration file")
    s.add_argument("dataset")
    s.add_argument("--out", required=True)
    s.add_argument("--mjcf", help="robot MJCF for forward kinematics (default: $HOMMI_RBY1_MJCF)")
    s.add_argument("--set", action="append", default=[], metavar="limits.FIELD=VALUE")
    s.add_argument("--quiet", action="store_true", help="no progress bars")
    c = sub.add_parser("check", help="validate a calibration file and report problems")
    c.add_argument("file")
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(levelname)s %(name)s %(message)s")
    try:
        res = {"solve": cmd_solve, "board": cmd_board, "check": cmd_check}[a.cmd](a)
    except (PoorCalibration, CalibrationError) as e:
        print(f"error: {e}", file=sys.stderr)
        print(json.dumps({"cmd": a.cmd, "ok": False, "error": str(e)}))
        sys.exit(1)
    except HommiError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    ok = not res.get("problems")
    print(json.dumps({"cmd": a.cmd, "ok": ok, **res}))
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
