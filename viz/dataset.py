"""A dataset episode (human, simulated or robot) in the UMI/HoMMI replay-buffer layout, drawn step by step.

Layout (../shared/docs/notes-data.md section 3): ``data/<key>`` arrays over all 60 Hz steps, ``meta/episode_ends``.
Drawn, on the ``step`` timeline and on ``robot_time`` (step / fps):

- ``camera_head_main_rgb``, ``camera_left_main_rgb``, ``camera_right_main_rgb``: the three camera streams (as
  ``head``, ``wrist_left``, ``wrist_right``);
- ``gripper_{head,left,right}_eef_pos`` + ``_rot_axis_angle``: the head and both gripper paths (whole episode)
  and the current frames;
- ``camera_head_lookatpoint`` ((0, 0, d) in the head camera frame): the look-at label in 3D, with the gaze ray,
  and over the head image;
- ``camera_head_pointmap`` (head camera frame, pixel-aligned with the head image): coloured points in 3D, the
  points the policy's arm mask drops in magenta, in 3D and over the head image. The head camera's intrinsics are
  fitted to the pointmap (``u = fx x / z + cx``), which is what places the look-at over the image;
- ``gripper_{left,right}_gripper_width``: plots.

Keys an episode lacks are reported (``EpisodeSummary.missing`` and an event), never guessed. The human data's
world is ARKit's (y up); pass ``up="z"`` for data in the robot's odometry frame.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import rerun as rr

from common.errors import HommiError
from common.geometry import transform_points
from viz import paths
from viz.arm_mask import DATASET_FORWARD_AXIS
from viz.config import DrawConfig
from viz.draw import LOOK_COLOUR, SIDE_COLOURS, RateGate, draw_head_points, project, set_robot_time, transform

HEAD_RGB = "camera_head_main_rgb"
WRIST_RGB = {"wrist_left": "camera_left_main_rgb", "wrist_right": "camera_right_main_rgb"}
POINTMAP = "camera_head_pointmap"
LOOK_AT = "camera_head_lookatpoint"
BODIES = ("head", "left", "right")
HEAD_COLOUR = (230, 230, 230)
DEFAULT_FPS = 60.0


class DatasetError(HommiError):
    """A dataset cannot be opened or lacks what an episode needs."""


def pos_key(body: str) -> str:
    return f"gripper_{body}_eef_pos"


def rot_key(body: str) -> str:
    return f"gripper_{body}_eef_rot_axis_angle"


def width_key(side: str) -> str:
    return f"gripper_{side}_gripper_width"


def rotvec_to_mat(rv: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) from rotation vectors (..., 3) (Rodrigues)."""
    rv = np.asarray(rv, dtype=np.float64)
    theta = np.linalg.norm(rv, axis=-1, keepdims=True)
    k = np.where(theta > 1e-12, rv / np.maximum(theta, 1e-12), 0.0)
    kx, ky, kz = k[..., 0], k[..., 1], k[..., 2]
    z = np.zeros_like(kx)
    K = np.stack([np.stack([z, -kz, ky], -1), np.stack([kz, z, -kx], -1), np.stack([-ky, kx, z], -1)], -2)
    t = theta[..., None]
    return np.eye(3) + np.sin(t) * K + (1.0 - np.cos(t)) * (K @ K)


def poses(pos: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """(N, 4, 4) from positions (N, 3) and rotation vectors (N, 3)."""
    R = rotvec_to_mat(rotvec)
    T = np.zeros((len(pos), 4, 4))
    T[:, :3, :3] = R
    T[:, :3, 3] = pos
    T[:, 3, 3] = 1.0
    return T


def fit_intrinsics(pointmap: np.ndarray) -> np.ndarray | None:
    """Pinhole K (3x3) of a pixel-aligned pointmap (H, W, 3) by least squares, or None with < 100 valid points."""
    h, w = pointmap.shape[:2]
    p = np.asarray(pointmap, dtype=np.float64).reshape(-1, 3)
    v, u = np.divmod(np.arange(h * w), w)
    ok = np.isfinite(p).all(axis=1) & (p[:, 2] > 1e-3)
    if ok.sum() < 100:
        return None
    xz, yz = p[ok, 0] / p[ok, 2], p[ok, 1] / p[ok, 2]
    (fx, cx), *_ = np.linalg.lstsq(np.column_stack([xz, np.ones_like(xz)]), u[ok] + 0.5, rcond=None)
    (fy, cy), *_ = np.linalg.lstsq(np.column_stack([yz, np.ones_like(yz)]), v[ok] + 0.5, rcond=None)
    if not (fx > 0 and fy > 0):
        return None
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass
class Dataset:
    """A replay buffer: ``data`` maps keys to arrays over all steps (numpy or zarr, sliceable), and
    ``episode_ends`` (E,) the exclusive end step of each episode."""

    data: Mapping[str, Any]
    episode_ends: np.ndarray
    attrs: dict[str, Any] = field(default_factory=dict)
    path: str = ""

    def __len__(self) -> int:
        return len(self.episode_ends)

    def bounds(self, episode: int) -> tuple[int, int]:
        if not 0 <= episode < len(self.episode_ends):
            raise DatasetError(f"episode {episode} out of range: {self.path or 'dataset'} has {len(self)} episodes")
        start = 0 if episode == 0 else int(self.episode_ends[episode - 1])
        return start, int(self.episode_ends[episode])


def open_dataset(path: str | Path) -> Dataset:
    """Open a ``.zarr.zip`` replay buffer or a zarr directory (zarr 2 or 3; JPEG-XL images via imagecodecs)."""
    p = Path(path)
    if not p.exists():
        raise DatasetError(f"dataset {str(p)!r} does not exist")
    try:
        import zarr
    except ImportError as e:
        raise DatasetError("reading a zarr dataset needs the packages zarr and imagecodecs (the dataset extra)") from e
    try:
        from imagecodecs.numcodecs import register_codecs

        register_codecs()
    except ImportError:
        pass  # datasets without JPEG-XL images still open; a JPEG-XL array then names the missing codec
    try:
        if p.suffix == ".zip":
            store = zarr.storage.ZipStore(str(p), mode="r") if hasattr(zarr, "storage") else zarr.ZipStore(str(p))
            root = zarr.open_group(store, mode="r")
        else:
            root = zarr.open_group(str(p), mode="r")
        data = root["data"]
        ends = np.asarray(root["meta"]["episode_ends"][:], dtype=np.int64)
    except Exception as e:
        raise DatasetError(f"{str(p)!r} is not a replay buffer (data/, meta/episode_ends): {e}") from e
    return Dataset({k: data[k] for k in data}, ends, dict(root.attrs), str(p))


@dataclass
class EpisodeSummary:
    episode: int
    steps: int
    drawn: dict[str, int] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)


def _cam_root(cam: str, in_3d: bool) -> str:
    """Cameras placed in 3D are pinholes under ``world``; the others are plain 2D entities under ``cams``."""
    return paths.cam(cam) if in_3d else f"cams/{cam}"


def episode_layout(ds: Dataset) -> dict[str, str]:
    """Entity of each camera: the head is placed in 3D when the dataset has its pose and a pointmap."""
    head_3d = pos_key("head") in ds.data and POINTMAP in ds.data
    return {"head": _cam_root("head", head_3d), **{c: _cam_root(c, False) for c in WRIST_RGB}}


def draw_episode(
    rec: rr.RecordingStream,
    ds: Dataset,
    episode: int,
    cfg: DrawConfig | None = None,
    *,
    fps: float = DEFAULT_FPS,
    up: Literal["y", "z"] = "y",
) -> EpisodeSummary:
    cfg = cfg or DrawConfig()
    start, end = ds.bounds(episode)
    n = end - start
    out = EpisodeSummary(episode, n)
    want = [HEAD_RGB, *WRIST_RGB.values(), POINTMAP, LOOK_AT]
    want += [k for b in BODIES for k in (pos_key(b), rot_key(b))] + [width_key(s) for s in paths.SIDES]
    out.missing = [k for k in want if k not in ds.data]
    layout = episode_layout(ds)
    world_coords = rr.ViewCoordinates.RIGHT_HAND_Y_UP if up == "y" else rr.ViewCoordinates.RIGHT_HAND_Z_UP
    rec.log(paths.WORLD, world_coords, static=True)

    T: dict[str, np.ndarray] = {}
    for b in BODIES:
        if pos_key(b) in ds.data and rot_key(b) in ds.data:
            T[b] = poses(np.asarray(ds.data[pos_key(b)][start:end]), np.asarray(ds.data[rot_key(b)][start:end]))
            colour = HEAD_COLOUR if b == "head" else SIDE_COLOURS[b]
            rec.log(f"{paths.PATHS}/{b}", rr.LineStrips3D([T[b][:, :3, 3]], colors=colour, radii=0.003), static=True)
            rec.log(f"{paths.PATHS}/{b}/now", rr.TransformAxes3D(0.08), static=True)
    widths = {
        s: np.asarray(ds.data[width_key(s)][start:end]).reshape(n, -1)[:, 0]
        for s in paths.SIDES
        if width_key(s) in ds.data
    }
    for s in widths:
        rec.log(f"{paths.PLOTS}/gripper/{s}/measured", rr.SeriesLines(names=s, colors=SIDE_COLOURS[s]), static=True)
    K = None
    if POINTMAP in ds.data:
        for i in range(0, n, max(1, n // 10)):
            K = fit_intrinsics(np.asarray(ds.data[POINTMAP][start + i]))
            if K is not None:
                break
    head_3d = layout["head"].startswith(paths.WORLD) and "head" in T
    if head_3d and K is not None and HEAD_RGB in ds.data:
        h, w = ds.data[HEAD_RGB].shape[1:3]
        rec.log(
            layout["head"],
            rr.Pinhole(
                image_from_camera=K,
                resolution=[w, h],
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=cfg.image_plane_m,
            ),
            static=True,
        )
    if out.missing:
        set_robot_time(rec, 0)
        rec.log(
            f"{paths.EVENTS}/dataset", rr.TextLog(f"episode {episode} lacks {', '.join(out.missing)}", level="WARN")
        )

    gate = RateGate()
    drawn: dict[str, int] = {}

    def count(k: str) -> None:
        drawn[k] = drawn.get(k, 0) + 1

    for i in range(n):
        t_ns = round(i * 1e9 / fps)
        rec.set_time(paths.STEP_TIMELINE, sequence=i)
        set_robot_time(rec, t_ns)
        for b, Tb in T.items():
            rec.log(f"{paths.PATHS}/{b}/now", transform(Tb[i]))
        if head_3d:
            rec.log(layout["head"], transform(T["head"][i]))
        for s, w in widths.items():
            rec.log(f"{paths.PLOTS}/gripper/{s}/measured", rr.Scalars(float(w[i])))
        rgb_head = None
        if gate.allow("images", t_ns, cfg.image_hz):
            for cam, key in (("head", HEAD_RGB), *WRIST_RGB.items()):
                if key in ds.data:
                    img = np.asarray(ds.data[key][start + i])
                    if cam == "head":
                        rgb_head = img
                    im = rr.Image(img)
                    rec.log(f"{layout[cam]}/image", im.compress(cfg.jpeg_quality) if cfg.jpeg_quality else im)
                    count(f"image/{cam}")
            if LOOK_AT in ds.data and "head" in T:
                look = transform_points(T["head"][i], np.asarray(ds.data[LOOK_AT][start + i], dtype=np.float64)[None])[
                    0
                ]
                head = T["head"][i][:3, 3]
                rec.log(f"{paths.TARGETS}/look_at", rr.Points3D([look], colors=LOOK_COLOUR, radii=0.02))
                rec.log(paths.GAZE, rr.LineStrips3D([np.stack([head, look])], colors=LOOK_COLOUR, radii=0.003))
                if K is not None and head_3d:
                    uv = project(K, T["head"][i], look)
                    rec.log(
                        f"{layout['head']}/look_at",
                        rr.Points2D([] if uv is None else [uv], colors=LOOK_COLOUR, radii=6.0, labels="look-at"),
                    )
                count("look_at")
        if POINTMAP in ds.data and "head" in T and gate.allow("points", t_ns, cfg.points_hz):
            pm = np.asarray(ds.data[POINTMAP][start + i], dtype=np.float32)
            if rgb_head is None and HEAD_RGB in ds.data:
                rgb_head = np.asarray(ds.data[HEAD_RGB][start + i])
            grippers = (T["left"][i], T["right"][i]) if cfg.arm_mask and "left" in T and "right" in T else None
            fx = float(K[0, 0]) if K is not None else pm.shape[1] / 2.0
            draw_head_points(
                rec,
                np.where(np.isfinite(pm), pm, 0.0),
                rgb_head if rgb_head is not None and rgb_head.shape[:2] == pm.shape[:2] else None,
                T["head"][i],
                grippers,
                fx=fx,
                grid=cfg.points_grid,
                image_entity=layout["head"] if head_3d and K is not None else None,
                forward_axis=DATASET_FORWARD_AXIS,
            )
            count("points")
    out.drawn = drawn
    return out


__all__ = [
    "Dataset",
    "DatasetError",
    "EpisodeSummary",
    "draw_episode",
    "episode_layout",
    "fit_intrinsics",
    "open_dataset",
    "rotvec_to_mat",
]
