"""A recording of the pipeline (MCAP from ``services/recorder``) -> one robot episode of the same dataset.

What is read (keys of ``common.keys``, messages of ``common.schemas``):
- ``sensors/camera/<cam>/rgb`` for ``head``, ``wrist_left``, ``wrist_right`` (``CameraFrame`` rgb8), and the head's
  ``pointmap`` (xyz32f) or, without it, its ``depth`` (depth32f, back-projected with the frame's intrinsics);
- ``state/robot`` (``RobotState``: TCPs already in this robot's TCP axes and odometry, head link, base, widths);
- ``bridge/target`` (``WbcTarget``): the look-at point in force at each step (the gaze the robot was commanded);
  without targets the label is the point 1 m along the head link's forward axis (the held gaze).

The grid is the dataset's step rate (``IngestConfig.fps``, so robot runs and human demos share a dataset) over the
span every stream covers, on the robot clock (capture times). Per step: each camera's latest frame at or before
it, the state interpolated (slerp) at it, the head camera pose ``T_odom_base(t) @ T_base_camera`` of the frame
shown. Each camera frame is stored once and shown at every step it covers through the dataset's frame index
(``Steps.frame_index``: a 20 Hz camera over 60 Hz steps costs 20 Hz of storage). Frames are letterboxed to the
dataset's sizes like the human data. Streamed in two passes (low-dim first, then frames), so a long run never
sits in memory.
"""

from __future__ import annotations

import time
from pathlib import Path

import cv2
import numpy as np
from tqdm import tqdm

from common import codec
from common.geometry import point_ahead, pose7_to_T
from common.pointmap import depth_to_pointmap
from common.robot_model import HEAD_FORWARD_AXIS
from common.schemas import CameraFrame, RobotState, SceneStatus, WbcTarget
from hommi.data.episode import EpisodeMeta, SourceFile, Steps
from hommi.data.frame_codec import ImageCodec, pointmap_codec
from hommi.data.ingest import align
from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.human import _sha256
from hommi.data.input_error import InputError
from hommi.data.iphone.video import letterbox_geometry
from hommi.data.store import DatasetWriter
from recording.reader import RecordingError, RecordingReader

CAMS = ("head", "wrist_left", "wrist_right")


def _kind(topic: str) -> tuple[str, str] | None:
    parts = topic.split("/")
    if len(parts) >= 3 and parts[-3] == "camera" and parts[-2] in CAMS:
        return parts[-2], parts[-1]
    return None


def _letterbox(img: np.ndarray, out: int, *, nearest: bool) -> np.ndarray:
    h, w = img.shape[:2]
    if (h, w) == (out, out):
        return img
    cw, ch, left, top = letterbox_geometry(w, h, out)
    r = cv2.resize(img, (cw, ch), interpolation=cv2.INTER_NEAREST if nearest else cv2.INTER_AREA)
    canvas = np.zeros((out, out, *img.shape[2:]), dtype=img.dtype)
    canvas[top : top + ch, left : left + cw] = r
    return canvas


def ingest_mcap(src: Path, out: Path, cfg: IngestConfig, *, progress: bool = True):
    from hommi.data.ingest.human import EpisodePlan  # noqa: F401 (type only)
    from hommi.data.ingest.run import CHANGED, EpisodeResult, SessionResult, existing_episodes

    t0 = time.perf_counter()
    name = f"robot_{src.stem}"
    try:
        reader = RecordingReader(src)
    except RecordingError as e:
        raise InputError(src, str(e)) from e
    h = (
        __import__("hashlib")
        .sha256((cfg.fingerprint() + f"|{src.stat().st_size}|{src.stat().st_mtime_ns}").encode())
        .hexdigest()
    )
    have = existing_episodes(out)
    replace = name in have and have[name] != h and cfg.replace_changed
    if name in have and not replace:
        status, why = (
            ("skipped", "already in the dataset with the same recording and config")
            if have[name] == h
            else ("stale", "in the dataset, but the recording or the config changed (replace_changed=false)")
        )
        return SessionResult(str(src), str(out), [EpisodeResult(name, status, [why])], [], time.perf_counter() - t0)

    # pass 1: low-dim and camera times
    st_t, st_l, st_r, st_h, st_b, st_w = [], [], [], [], [], []
    tg_t, tg_look = [], []
    cam_t: dict[tuple[str, str], list[int]] = {}
    success = None
    for m in reader.messages():
        k = _kind(m.topic)
        if k is not None:
            cam_t.setdefault(k, []).append(m.publish_time)
        elif m.schema == "RobotState":
            s = codec.decode(m.data, RobotState)
            st_t.append(s.capture_ns)
            st_l.append(s.ee_left)
            st_r.append(s.ee_right)
            st_h.append(s.head_pose)
            st_b.append(s.base_pose)
            st_w.append(s.gripper_widths)
        elif m.schema == "WbcTarget":
            g = codec.decode(m.data, WbcTarget)
            tg_t.append(g.start_ns)
            tg_look.append(g.look_at)
        elif m.schema == "SceneStatus":
            success = bool(codec.decode(m.data, SceneStatus).success)
    note = f"recording cut short ({reader.error}); using what was read" if reader.truncated else ""
    if len(st_t) < 2:
        raise InputError(src, "has fewer than two RobotState messages (state/robot)")
    missing = [c for c in CAMS if (c, "rgb") not in cam_t]
    if missing:
        raise InputError(src, f"has no rgb frames for cameras {missing}")
    head_geo = "pointmap" if ("head", "pointmap") in cam_t else ("depth" if ("head", "depth") in cam_t else None)
    if head_geo is None:
        raise InputError(src, "has neither a head pointmap nor a head depth stream")
    order = np.argsort(st_t)
    ts = np.asarray(st_t, dtype=np.float64)[order] * 1e-9
    if np.any(np.diff(ts) <= 0):
        raise InputError(src, "RobotState capture times are duplicated")
    streams = {(c, "rgb"): np.sort(np.asarray(cam_t[(c, "rgb")])) for c in CAMS}
    streams[("head", head_geo)] = np.sort(np.asarray(cam_t[("head", head_geo)]))
    spans = [(ts[0], ts[-1])] + [(v[0] * 1e-9, v[-1] * 1e-9 + 1.0 / cfg.policy_hz) for v in streams.values()]
    grid = align.make_grid(spans, cfg.fps)
    if grid.size < 2:
        raise InputError(src, "its streams do not overlap in time")
    P = {
        k: pose7_to_T(np.asarray(v, dtype=np.float64)[order])
        for k, v in (("l", st_l), ("r", st_r), ("h", st_h), ("b", st_b))
    }
    Tl, Tr, Th, Tb = (align.interpolate_poses(ts, P[k], grid) for k in "lrhb")
    W = np.asarray(st_w, dtype=np.float64)[order]
    widths = np.stack([np.interp(grid, ts, W[:, 0]), np.interp(grid, ts, W[:, 1])], -1)
    if tg_t:
        o = np.argsort(tg_t)
        tt = np.asarray(tg_t, dtype=np.float64)[o] * 1e-9
        look = np.asarray(tg_look, dtype=np.float64)[o][align.latest_index(tt, grid)]
        look_src = "bridge/target look_at in force"
    else:
        look = np.stack([point_ahead(np.r_[T[:3, 3], _quat(T)], HEAD_FORWARD_AXIS) for T in Th])
        look_src = "1 m along the head link's forward axis (no targets recorded)"
    ns = np.round(grid * 1e9).astype(np.int64)

    # pass 2: frames, streamed in grid order
    n = grid.size
    chunk = max(1, int(cfg.chunk_s * cfg.fps))
    pending: dict[tuple[str, str], list[tuple[int, CameraFrame]]] = {k: [] for k in streams}
    done = dict.fromkeys(streams, False)
    counts = {k: 0 for k in streams}
    res_for = {"head": cfg.head_res, "wrist_left": cfg.wrist_res, "wrist_right": cfg.wrist_res}
    meta = EpisodeMeta(
        name=name,
        origin="robot",
        success=success,
        source_files=(SourceFile(path=src.name, sha256=_sha256(src), size_bytes=src.stat().st_size),),
        ingest_config=cfg.model_dump(mode="json"),
        ingest_fingerprint=h,
        extra={
            "look_at_source": look_src,
            "head_geometry": head_geo,
            "note": note,
            "recording_metadata": reader.metadata,
        },
    )
    buf: dict[str, list[np.ndarray]] = {"head": [], "wrist_left": [], "wrist_right": [], "pm": []}
    shape = {c: (res_for[c], res_for[c], 3) for c in CAMS} | {"pm": (cfg.pointmap_res, cfg.pointmap_res, 3)}
    key_of = {c: f"rgb/{c}" for c in CAMS} | {"pm": "pointmap/head"}
    shown: dict[str, list[int]] = {k: [] for k in buf}  # episode-local frame number at each step of the chunk
    stored = dict.fromkeys(buf, 0)  # frames stored so far per key
    last: dict[str, CameraFrame | None] = dict.fromkeys(buf)
    Thc: list[np.ndarray] = []
    i = 0
    bar = tqdm(total=n, unit="step", desc=name, disable=not progress)
    with (
        DatasetWriter(
            out,
            step_rate_hz=cfg.fps,
            image_codec=ImageCodec(cfg.image_codec),
            pointmap_codec=pointmap_codec(cfg.pointmap_clevel) if cfg.pointmap_clevel else None,
        ) as w,
        w.open_episode(meta, replace=replace) as app,
    ):

        def ready(t_ns: int) -> bool:
            return all(done[k] or (pending[k] and pending[k][-1][0] > t_ns) for k in streams)

        def emit_until(final: bool) -> None:
            nonlocal i
            while i < n and (final or ready(int(ns[i]))):
                for k in streams:
                    lst = pending[k]
                    while len(lst) > 1 and lst[1][0] <= ns[i]:
                        lst.pop(0)
                    if not lst:
                        raise InputError(src, f"no {k[0]} {k[1]} frame at or before step {i}")
                cam_frames = {k: pending[k][0][1] for k in streams}
                for c in CAMS:
                    f = cam_frames[(c, "rgb")]
                    if f is not last[c]:
                        buf[c].append(_letterbox(f.data, res_for[c], nearest=False))
                        last[c], stored[c] = f, stored[c] + 1
                    shown[c].append(stored[c] - 1)
                g = cam_frames[("head", head_geo)]
                if g is not last["pm"]:
                    pm = g.data if head_geo == "pointmap" else depth_to_pointmap(g.data, g.intrinsics)
                    buf["pm"].append(
                        _letterbox(np.asarray(pm, dtype=np.float32), cfg.pointmap_res, nearest=True).astype(np.float16)
                    )
                    last["pm"], stored["pm"] = g, stored["pm"] + 1
                shown["pm"].append(stored["pm"] - 1)
                Thc.append(Tb[i] @ pose7_to_T(np.asarray(cam_frames[("head", "rgb")].T_base_camera)))
                i += 1
                if len(Thc) == chunk or i == n:
                    a = i - len(Thc)
                    app.append(
                        Steps(
                            timestamps_ns=ns[a:i],
                            T_left=Tl[a:i],
                            T_right=Tr[a:i],
                            T_head_camera=np.stack(Thc),
                            widths=widths[a:i],
                            look_at=look[a:i],
                            T_head=Th[a:i],
                            rgb={c: _stack(buf[c], shape[c], np.uint8) for c in CAMS},
                            pointmaps={"head": _stack(buf["pm"], shape["pm"], np.float16)},
                            frame_index={key_of[k]: np.asarray(v, dtype=np.int64) for k, v in shown.items()},
                        )
                    )
                    bar.update(len(Thc))
                    for lst in (*buf.values(), *shown.values()):
                        lst.clear()
                    Thc.clear()

        for m in reader.messages():
            k = _kind(m.topic)
            if k is None or k not in streams:
                continue
            f = codec.decode(m.data, CameraFrame)
            pending[k].append((f.capture_ns, f))
            counts[k] += 1
            if counts[k] == len(streams[k]):
                done[k] = True
            emit_until(False)
        for k in streams:
            done[k] = True
        emit_until(True)
    bar.close()
    return SessionResult(
        str(src),
        str(out),
        [
            EpisodeResult(
                name,
                "replaced" if replace else "written",
                [r for r in (CHANGED if replace else "", note) if r],
                None,
                n,
                time.perf_counter() - t0,
            )
        ],
        [],
        time.perf_counter() - t0,
    )


def _stack(frames: list[np.ndarray], shape: tuple[int, ...], dtype: type) -> np.ndarray:
    """The chunk's new frames (none when every step shows a frame an earlier chunk stored)."""
    return np.stack(frames) if frames else np.zeros((0, *shape), dtype=dtype)


def _quat(T: np.ndarray) -> np.ndarray:
    from common.geometry import mat_to_quat

    return mat_to_quat(T[:3, :3])


__all__ = ["ingest_mcap"]
