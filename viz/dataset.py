"""A dataset episode (human, simulated or robot), drawn step by step from ``hommi.data.store.Dataset``.

The store reads this project's replay buffers and the authors' ``dataset.zarr.zip`` alike and hands everything
over in this project's conventions (``hommi.data.conventions``: world z up, robot TCP axes with approach -z, head
camera optical frame, look-at in the world). Drawn, on the ``step`` timeline and on ``robot_time`` (the steps'
timestamps from the episode start):

- every RGB camera of the dataset (``head``, the wrists) as images;
- the head camera and both gripper paths (whole episode, static) and the current frames;
- the look-at label in 3D with the gaze ray from the head camera, and over the head image;
- the head pointmap as coloured points; the points the policy's arm mask drops (its rule and margin, with the
  robot TCP's approach axis) in magenta, in 3D and over the head image. The head intrinsics are fitted to the
  pointmap (``u = fx x / z + cx``: the pointmap is pixel-aligned with the head image), which places the look-at
  and the mask over the image;
- both gripper widths as plots.

Frames are read lazily (``Dataset.frame``) at the drawn rates only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import rerun as rr

from viz import paths
from viz.arm_mask import ROBOT_FORWARD_AXIS
from viz.config import DrawConfig
from viz.draw import LOOK_COLOUR, SIDE_COLOURS, RateGate, draw_head_points, project, set_robot_time, transform

HEAD_COLOUR = (230, 230, 230)
HEAD = "head"


class EpisodeSource(Protocol):
    """What the viewer needs of a dataset (``hommi.data.store.Dataset`` has it)."""

    episodes: list[Any]  # .start, .end, .meta.name
    low_dim: Any  # Steps over all steps: timestamps_ns, T_left, T_right, T_head_camera (N,4,4), widths, look_at

    @property
    def cameras(self) -> tuple[str, ...]: ...

    @property
    def pointmap_cameras(self) -> tuple[str, ...]: ...

    def frame(self, kind: Any, camera: str, index: int) -> np.ndarray: ...


def open_dataset(path: str) -> EpisodeSource:
    from hommi.data.store import Dataset

    return Dataset(path)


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
class EpisodeSummary:
    episode: int
    name: str
    steps: int
    drawn: dict[str, int] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)


def episode_layout(ds: EpisodeSource) -> dict[str, str]:
    """Entity of each camera: the head is a pinhole in 3D when it has a pointmap (intrinsics), others are 2D."""
    return {c: paths.cam(c) if c == HEAD and HEAD in ds.pointmap_cameras else f"cams/{c}" for c in ds.cameras}


def _head_intrinsics(ds: EpisodeSource, start: int, end: int) -> np.ndarray | None:
    if HEAD not in ds.pointmap_cameras:
        return None
    for i in range(start, end, max(1, (end - start) // 10)):
        K = fit_intrinsics(ds.frame("pointmap", HEAD, i))
        if K is not None:
            return K
    return None


def draw_episode(
    rec: rr.RecordingStream,
    ds: EpisodeSource,
    episode: int,
    cfg: DrawConfig | None = None,
    *,
    forward_axis: np.ndarray = ROBOT_FORWARD_AXIS,
) -> EpisodeSummary:
    cfg = cfg or DrawConfig()
    if not 0 <= episode < len(ds.episodes):
        from common.errors import ConfigError

        raise ConfigError(f"episode {episode} out of range: the dataset has {len(ds.episodes)} episodes")
    info = ds.episodes[episode]
    start, end = int(info.start), int(info.end)
    n = end - start
    ld = ds.low_dim
    out = EpisodeSummary(episode, str(getattr(info.meta, "name", episode)), n)
    layout = episode_layout(ds)
    have = {"rgb/head": HEAD in ds.cameras, "pointmap/head": HEAD in ds.pointmap_cameras}
    have["look_at"] = ld.look_at is not None
    out.missing = [what for what, ok in have.items() if not ok]
    rec.log(paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    T = {
        "head": np.asarray(ld.T_head_camera[start:end]),
        "left": np.asarray(ld.T_left[start:end]),
        "right": np.asarray(ld.T_right[start:end]),
    }
    for b, Tb in T.items():
        colour = HEAD_COLOUR if b == "head" else SIDE_COLOURS[b]
        rec.log(f"{paths.PATHS}/{b}", rr.LineStrips3D([Tb[:, :3, 3]], colors=colour, radii=0.003), static=True)
        rec.log(f"{paths.PATHS}/{b}/now", rr.TransformAxes3D(0.08), static=True)
    widths = np.asarray(ld.widths[start:end])
    for s in paths.SIDES:
        rec.log(f"{paths.PLOTS}/gripper/{s}/measured", rr.SeriesLines(names=s, colors=SIDE_COLOURS[s]), static=True)
    K = _head_intrinsics(ds, start, end)
    head_entity = layout.get(HEAD, "")
    head_3d = head_entity.startswith(paths.WORLD) and K is not None
    if head_3d:
        h, w = ds.frame("rgb", HEAD, start).shape[:2]
        rec.log(
            head_entity,
            rr.Pinhole(
                image_from_camera=K,
                resolution=[w, h],
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=cfg.image_plane_m,
            ),
            static=True,
        )
    t0 = int(ld.timestamps_ns[start])
    if out.missing:
        set_robot_time(rec, 0)
        rec.log(
            f"{paths.EVENTS}/dataset", rr.TextLog(f"episode {episode} has no {', '.join(out.missing)}", level="WARN")
        )
    gate = RateGate()
    drawn: dict[str, int] = {}
    for i in range(n):
        g = start + i
        t_ns = int(ld.timestamps_ns[g]) - t0
        rec.set_time(paths.STEP_TIMELINE, sequence=i)
        set_robot_time(rec, t_ns)
        for b, Tb in T.items():
            rec.log(f"{paths.PATHS}/{b}/now", transform(Tb[i]))
        if head_3d:
            rec.log(head_entity, transform(T["head"][i]))
        for s, wv in zip(paths.SIDES, widths[i], strict=True):
            rec.log(f"{paths.PLOTS}/gripper/{s}/measured", rr.Scalars(float(wv)))
        rgb_head = None
        if gate.allow("images", t_ns, cfg.image_hz):
            for cam, entity in layout.items():
                img = ds.frame("rgb", cam, g)
                rgb_head = img if cam == HEAD else rgb_head
                im = rr.Image(img)
                rec.log(f"{entity}/image", im.compress(cfg.jpeg_quality) if cfg.jpeg_quality else im)
                drawn[f"image/{cam}"] = drawn.get(f"image/{cam}", 0) + 1
            if ld.look_at is not None:
                look = np.asarray(ld.look_at[g], dtype=np.float64)
                head = T["head"][i][:3, 3]
                rec.log(f"{paths.TARGETS}/look_at", rr.Points3D([look], colors=LOOK_COLOUR, radii=0.02))
                rec.log(paths.GAZE, rr.LineStrips3D([np.stack([head, look])], colors=LOOK_COLOUR, radii=0.003))
                if head_3d and K is not None:
                    uv = project(K, T["head"][i], look)
                    rec.log(
                        f"{head_entity}/look_at",
                        rr.Points2D([] if uv is None else [uv], colors=LOOK_COLOUR, radii=6.0, labels="look-at"),
                    )
                drawn["look_at"] = drawn.get("look_at", 0) + 1
        if HEAD in ds.pointmap_cameras and gate.allow("points", t_ns, cfg.points_hz):
            pm = ds.frame("pointmap", HEAD, g)
            if rgb_head is None and HEAD in ds.cameras:
                rgb_head = ds.frame("rgb", HEAD, g)
            same = rgb_head is not None and rgb_head.shape[:2] == pm.shape[:2]
            draw_head_points(
                rec,
                np.where(np.isfinite(pm), pm, 0.0),
                rgb_head if same else None,
                T["head"][i],
                (T["left"][i], T["right"][i]) if cfg.arm_mask else None,
                fx=float(K[0, 0]) if K is not None else pm.shape[1] / 2.0,
                grid=cfg.points_grid,
                image_entity=head_entity if head_3d and same else None,
                forward_axis=forward_axis,
            )
            drawn["points"] = drawn.get("points", 0) + 1
    out.drawn = drawn
    return out


__all__ = ["EpisodeSource", "EpisodeSummary", "draw_episode", "episode_layout", "fit_intrinsics", "open_dataset"]
