"""A calibration dataset on disk: what to calibrate (``dataset.yaml``) and the captured shots (``shots.jsonl``).

``dataset.yaml``::

    robot_id: rby1
    board: {dictionary: DICT_5X5_100, squares_x: 9, squares_y: 6, square_m: 0.04, marker_m: 0.03}
    cameras: {head_left: pinhole, head_right: pinhole, wrist_left: fisheye, wrist_right: fisheye}
    stereo: {head: [head_left, head_right]}
    mounts:
      head_left: {link: link_head_2, method: static_board}
      wrist_left: {link: link_left_arm_6, method: static_board}
      # or: {link: link_head_2, method: board_on_link, holder: link_right_arm_6}
    outputs:          # optional; default: head <- stereo head, wrist_<side> <- camera wrist_<side> (training views)
      head: {stereo: head}

``shots.jsonl``: one JSON object per line, ``{"images": {"<camera>": "relative/path.png", ...}, "joints":
{"<joint>": rad, ...}, "capture_ns": {"<camera>": ns, ...}, "state_ns": ns}``; images of one shot are taken at
the same time with the robot standing still; ``capture_ns`` (each image's capture time) and ``state_ns`` (the
capture time of the robot state the joints come from) are on the robot clock, optional. Images are stored as
the camera delivered them, RGB in PNG, ``<camera>/<index:04d>.png``. ``write_shot`` writes one and never
replaces an existing image; the live capture tool (``python -m services.drivers.cameras.capture``: the cameras
through the driver's sources, joints from ``state/robot``) writes shots with it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from common.calibration import BoardSpec, CameraModel, View
from common.config import read_yaml
from common.errors import ConfigError, options


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MountSpec(_Model):
    link: str
    method: Literal["static_board", "board_on_link"] = "static_board"
    holder: str | None = Field(default=None, description="board_on_link: the link holding the board")

    @model_validator(mode="after")
    def _holder(self) -> MountSpec:
        if (self.method == "board_on_link") != (self.holder is not None):
            raise ValueError("'holder' is required for board_on_link and not allowed for static_board")
        return self


class OutputSpec(_Model):
    stereo: str | None = None
    camera: str | None = None
    view: View | None = Field(default=None, description="None = the training view of this camera id")


class DatasetSpec(_Model):
    robot_id: str = Field(pattern=r"^[a-z0-9_]+$")
    board: BoardSpec = Field(default_factory=BoardSpec)
    cameras: dict[str, CameraModel]
    stereo: dict[str, tuple[str, str]] = Field(default_factory=dict)
    mounts: dict[str, MountSpec] = Field(default_factory=dict)
    outputs: dict[str, OutputSpec] | None = None

    @model_validator(mode="after")
    def _refs(self) -> DatasetSpec:
        for name, (a, b) in self.stereo.items():
            for c in (a, b):
                if c not in self.cameras:
                    raise ValueError(f"stereo.{name}: unknown camera {c!r}; cameras: {options(self.cameras)}")
        for c in self.mounts:
            if c not in self.cameras:
                raise ValueError(f"mounts.{c}: unknown camera; cameras: {options(self.cameras)}")
        return self


class Shot(_Model):
    images: dict[str, str]
    joints: dict[str, float] = Field(default_factory=dict, description="joint positions (rad) during the shot")
    capture_ns: dict[str, int] = Field(default_factory=dict, description="per camera: capture time (robot clock, ns)")
    state_ns: int | None = Field(default=None, description="capture time of the joints' robot state (robot clock, ns)")


class Dataset:
    """A dataset directory: the spec, the shots, and image loading (RGB uint8)."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)
        try:
            self.spec = DatasetSpec.model_validate(read_yaml(self.root / "dataset.yaml"))
        except ValidationError as e:
            raise ConfigError(f"{self.root / 'dataset.yaml'}: {e}") from e
        shots_path = self.root / "shots.jsonl"
        if not shots_path.is_file():
            raise ConfigError(f"dataset {str(self.root)!r} has no shots.jsonl")
        self.shots: list[Shot] = []
        for i, line in enumerate(shots_path.read_text().splitlines()):
            if not line.strip():
                continue
            try:
                shot = Shot.model_validate(json.loads(line))
            except (json.JSONDecodeError, ValidationError) as e:
                raise ConfigError(f"{shots_path}:{i + 1}: {e}") from e
            unknown = set(shot.images) - set(self.spec.cameras)
            if unknown:
                raise ConfigError(f"{shots_path}:{i + 1}: unknown cameras {sorted(unknown)}")
            self.shots.append(shot)

    def image(self, shot: Shot, camera: str) -> np.ndarray | None:
        rel = shot.images.get(camera)
        if rel is None:
            return None
        p = self.root / rel
        bgr = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if bgr is None:
            raise ConfigError(f"cannot read image {str(p)!r}")
        return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def write_shot(
    root: str | Path,
    index: int,
    images: dict[str, np.ndarray],
    joints: dict[str, float],
    *,
    capture_ns: dict[str, int] | None = None,
    state_ns: int | None = None,
) -> Shot:
    """Store one shot (RGB images as PNG) and append it to ``shots.jsonl``. An image file of this index that
    already exists is never replaced (ConfigError, nothing written)."""
    root = Path(root)
    rel = {cam: f"{cam}/{index:04d}.png" for cam in images}
    taken = [p for p in rel.values() if (root / p).exists()]
    if taken:
        raise ConfigError(f"dataset {str(root)!r}: shot {index} would overwrite {taken}; nothing written")
    for cam, img in images.items():
        (root / cam).mkdir(parents=True, exist_ok=True)
        if not cv2.imwrite(str(root / rel[cam]), cv2.cvtColor(img, cv2.COLOR_RGB2BGR)):
            raise ConfigError(f"cannot write {root / rel[cam]}")
    shot = Shot(images=rel, joints=joints, capture_ns=capture_ns or {}, state_ns=state_ns)
    with (root / "shots.jsonl").open("a") as f:
        f.write(shot.model_dump_json() + "\n")
    return shot


def next_index(shots: list[Shot]) -> int:
    """The index after every numbered image of ``shots`` (``<camera>/<index>.png``), so appending never reuses one."""
    nums = [int(Path(p).stem) for sh in shots for p in sh.images.values() if Path(p).stem.isdigit()]
    return max(nums, default=len(shots) - 1) + 1
