"""Read one phone's recording (JSON, main video, ultrawide video, depth) and check it against itself.

Every check that fails raises ``InputError`` naming the file: unparsable JSON, non-monotonic or duplicated
timestamps, a clock jump (wall-clock steps the video's presentation times do not show), NaN or non-rigid poses,
frame counts that disagree with the timestamp lists, a truncated video or depth file. Times are absolute (seconds
since the epoch, each phone's own wall clock); the main video's presentation times (0.1 ms resolution, the ARKit
clock) refine the JSON's millisecond strings (``refine_times``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hommi.data.input_error import InputError
from hommi.data.iphone import video
from hommi.data.iphone.layout import RecordingJson, RecordingName, parse_times, recording_files

DEPTH_BYTES = 2  # float16


@dataclass
class FrameMap:
    """Which JSON entry each decoded frame of a video is (frames the writer dropped have no frame)."""

    json_index: np.ndarray  # (n_frames,) int64, strictly increasing
    n_listed: int  # entries in the JSON's time list

    @property
    def n_missing(self) -> int:
        return self.n_listed - int(self.json_index.shape[0])


@dataclass
class SideRecording:
    json_path: Path
    name: RecordingName
    meta: RecordingJson
    files: dict[str, Path]
    pose_t: np.ndarray  # (N,) s, absolute; refined by the main video's PTS when available
    T_W_I: np.ndarray  # (N, 4, 4) world <- ARKit camera
    rgb_t: np.ndarray
    depth_t: np.ndarray
    depth_repeat: np.ndarray
    uw_t: np.ndarray  # times of the ultrawide frames (non-empty entries)
    K_main: np.ndarray
    K_uw: np.ndarray
    rgb: video.VideoInfo | None = None
    rgb_map: FrameMap | None = None
    uw: video.VideoInfo | None = None
    uw_map: FrameMap | None = None
    depth_hw: tuple[int, int] | None = None
    time_refinement: dict = field(default_factory=dict)

    @property
    def side(self) -> str:
        return self.name.side

    def depth_frames(self) -> np.ndarray:
        """(n, H, W) float16 memory map of the depth file (read-only; never copies the file)."""
        if self.depth_hw is None:
            raise InputError(self.files["depth"], "this recording has no depth")
        h, w = self.depth_hw
        return np.memmap(self.files["depth"], dtype="<f2", mode="r").reshape(-1, h, w)


def _load_json(path: Path) -> RecordingJson:
    try:
        raw = json.loads(path.read_bytes())
    except (OSError, ValueError) as e:
        raise InputError(path, f"is not readable JSON: {e}") from e
    try:
        return RecordingJson.model_validate(raw)
    except Exception as e:  # pydantic ValidationError: keep its field-level message
        raise InputError(path, f"does not match the iPhUMI JSON layout: {e}") from e


def _times(path: Path, values: list[str], what: str, *, max_gap_s: float) -> np.ndarray:
    try:
        t = parse_times(values, what)
    except ValueError as e:
        raise InputError(path, str(e)) from e
    if t.size > 1:
        d = np.diff(t)
        if np.any(d == 0):
            i = int(np.flatnonzero(d == 0)[0])
            raise InputError(path, f"{what} has duplicated timestamps at entries {i} and {i + 1} ({values[i]})")
        if np.any(d < 0):
            i = int(np.flatnonzero(d < 0)[0])
            raise InputError(path, f"{what} is not monotonic: entry {i + 1} ({values[i + 1]}) is before {values[i]}")
        if np.any(d > max_gap_s):
            i = int(np.flatnonzero(d > max_gap_s)[0])
            raise InputError(
                path, f"{what} jumps by {d[i]:.3f} s between entries {i} and {i + 1} (clock jump; limit {max_gap_s} s)"
            )
    return t


def _matrix3(path: Path, m: list[list[float]], what: str) -> np.ndarray:
    K = np.asarray(m, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(path, f"{what} is not a valid 3x3 pinhole matrix: {m}")
    return K


def _poses(path: Path, m: RecordingJson) -> np.ndarray:
    T = np.asarray(m.poseTransforms, dtype=np.float64) if m.poseTransforms else np.zeros((0, 4, 4))
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise InputError(path, f"poseTransforms must be a list of 4x4 matrices, got shape {T.shape}")
    bad = ~np.isfinite(T).reshape(len(T), 16).all(axis=1)
    if bad.any():
        raise InputError(
            path, f"poseTransforms has {int(bad.sum())} NaN/inf poses (first at entry {int(np.flatnonzero(bad)[0])})"
        )
    R = T[:, :3, :3]
    err = np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2)) if len(T) else np.zeros(0)
    rigid = (err < 1e-3) & (np.abs(T[:, 3] - (0, 0, 0, 1)).max(axis=1) < 1e-6)
    if len(T) and not rigid.all():
        i = int(np.flatnonzero(~rigid)[0])
        raise InputError(
            path, f"poseTransforms[{i}] is not a rigid transform (row-major world<-camera expected): {T[i].tolist()}"
        )
    return T


def map_frames(path: Path, info: video.VideoInfo, t_json: np.ndarray, *, tol_s: float) -> FrameMap:
    """Match each decoded frame to its JSON entry by presentation time (relative to the first frame).

    The app appends a time even when ``AVAssetWriterInput`` drops the frame, so a video may hold fewer frames
    than its list; more frames than entries, or frames matching no entry, are errors."""
    n_json = int(t_json.shape[0])
    if info.n_frames > n_json:
        raise InputError(path, f"video has {info.n_frames} frames but the JSON lists {n_json} times")
    if info.n_frames == n_json:
        rel_v = info.pts_s - info.pts_s[0]
        rel_j = t_json - t_json[0]
        worst = float(np.abs(rel_v - rel_j).max())
        if worst <= tol_s:
            return FrameMap(np.arange(n_json, dtype=np.int64), n_json)
        i = int(np.argmax(np.abs(rel_v - rel_j)))
        raise InputError(
            path,
            f"frame {i}'s presentation time is {rel_v[i]:.4f} s after the first, its JSON time {rel_j[i]:.4f} s "
            f"(differ by {worst * 1e3:.1f} ms > {tol_s * 1e3:.1f} ms: clock jump or reordered frames)",
        )
    # fewer frames: the first frame opens the writer's session, so it is the first JSON entry
    rel_v = info.pts_s - info.pts_s[0] + t_json[0]
    idx = np.clip(np.searchsorted(t_json, rel_v), 1, n_json - 1)
    left = t_json[idx - 1]
    right = t_json[idx]
    idx = np.where(np.abs(rel_v - left) <= np.abs(right - rel_v), idx - 1, idx)
    idx[0] = 0
    resid = np.abs(t_json[idx] - rel_v)
    if np.any(resid > tol_s) or np.any(np.diff(idx) <= 0):
        k = int(np.argmax(resid))
        raise InputError(
            path,
            f"{info.n_frames} frames for {n_json} JSON times, and frame {k} matches no time within "
            f"{tol_s * 1e3:.1f} ms (off by {resid[k] * 1e3:.1f} ms)",
        )
    return FrameMap(idx.astype(np.int64), n_json)


def refine_times(t_json: np.ndarray, info: video.VideoInfo, fmap: FrameMap) -> tuple[np.ndarray, dict]:
    """Absolute times at the video's 0.1 ms resolution: ``t = pts + c`` with one constant ``c`` per recording
    (the app stamps both from the same ``ARFrame.timestamp``), fitted to the millisecond JSON strings; entries
    without a frame keep their JSON time."""
    tj = t_json[fmap.json_index]
    c = float(np.mean(tj - info.pts_s))
    resid = tj - (info.pts_s + c)
    out = t_json.copy()
    out[fmap.json_index] = info.pts_s + c
    return out, {"pts_refined": True, "resid_ms_max": float(np.abs(resid).max() * 1e3)}


def read_side(
    json_path: str | Path,
    *,
    need_rgb: bool,
    need_ultrawide: bool,
    need_depth: bool,
    max_gap_s: float = 0.5,
    frame_tol_s: float = 0.004,
    rgb_video: video.VideoInfo | None = None,
) -> SideRecording:
    """Read and check one recording. ``need_*``: the stream must be there (a missing one is an error).
    ``rgb_video``: the main video's ``video.probe``, when the caller has already probed it (the ingest's
    parent does, for its speculative tasks: each probe of a 1920x1440 video costs ~110 CPU-ms of FFmpeg's
    probing decode); checked like a probe made here."""
    json_path = Path(json_path)
    name = RecordingName.parse(json_path.name[: -len(".json")])
    if name is None:
        raise InputError(json_path, "name does not follow <time>_<rand>_<session>_<kind>_<side>")
    m = _load_json(json_path)
    if m.side != name.side:
        raise InputError(json_path, f"JSON says side {m.side!r} but the file name says {name.side!r}")
    files = recording_files(json_path)
    pose_t = _times(json_path, m.poseTimes, "poseTimes", max_gap_s=max_gap_s)
    T = _poses(json_path, m)
    if len(T) != len(pose_t):
        raise InputError(json_path, f"{len(T)} poseTransforms but {len(pose_t)} poseTimes")
    if name.kind == "demonstration":
        if len(pose_t) == 0:
            raise InputError(json_path, "demonstration has no poses")
        if m.frameCount != len(pose_t):
            raise InputError(json_path, f"frameCount {m.frameCount} but {len(pose_t)} poses")
    rgb_t = _times(json_path, m.rgbTimes, "rgbTimes", max_gap_s=max_gap_s) if m.rgbTimes else np.zeros(0)
    depth_t = _times(json_path, m.depthTimes, "depthTimes", max_gap_s=max_gap_s) if m.depthTimes else np.zeros(0)
    uw_strings = [s for s in m.ultrawideRGBTimes if s]
    uw_t = (
        _times(json_path, uw_strings, "ultrawideRGBTimes (non-empty)", max_gap_s=max_gap_s)
        if uw_strings
        else np.zeros(0)
    )
    rep = np.asarray(m.depthFrameIsRepeat if m.depthFrameIsRepeat is not None else [False] * len(depth_t), dtype=bool)
    if len(rep) != len(depth_t):
        raise InputError(json_path, f"{len(rep)} depthFrameIsRepeat flags for {len(depth_t)} depthTimes")
    rec = SideRecording(
        json_path,
        name,
        m,
        files,
        pose_t,
        T,
        rgb_t,
        depth_t,
        rep,
        uw_t,
        _matrix3(json_path, m.mainCameraIntrinsics, "mainCameraIntrinsics"),
        _matrix3(json_path, m.ultrawideCameraIntrinsics, "ultrawideCameraIntrinsics"),
    )
    if name.kind == "demonstration" and m.hasRGB and len(rgb_t) != len(pose_t):
        raise InputError(json_path, f"{len(rgb_t)} rgbTimes but {len(pose_t)} poses (one per ARFrame expected)")

    if need_rgb:
        if not m.hasRGB or len(rgb_t) == 0:
            raise InputError(json_path, "has no main RGB video (hasRGB false or no rgbTimes)")
        if rgb_video is not None and Path(rgb_video.path) != Path(files["rgb"]):
            raise ValueError(f"{json_path}: the given main video probe is of {rgb_video.path}, not {files['rgb']}")
        rec.rgb = rgb_video if rgb_video is not None else video.probe(files["rgb"])
        rec.rgb_map = map_frames(files["rgb"], rec.rgb, rgb_t, tol_s=frame_tol_s)
        _check_principal_point(files["rgb"], rec.K_main, rec.rgb)
        if name.kind == "demonstration" and len(rgb_t) == len(pose_t) and np.allclose(rgb_t, pose_t):
            rec.pose_t, rec.time_refinement = refine_times(pose_t, rec.rgb, rec.rgb_map)
            rec.rgb_t = rec.pose_t
    if need_ultrawide:
        if not m.hasUltrawideRGB or len(uw_t) == 0:
            raise InputError(json_path, "has no ultrawide video (hasUltrawideRGB false or no ultrawideRGBTimes)")
        rec.uw = video.probe(files["ultrawide"])
        rec.uw_map = map_frames(files["ultrawide"], rec.uw, uw_t, tol_s=frame_tol_s)
        _check_principal_point(files["ultrawide"], rec.K_uw, rec.uw)
    if need_depth:
        if not m.hasDepth or len(depth_t) == 0:
            raise InputError(json_path, "has no depth (hasDepth false or no depthTimes: a phone without LiDAR?)")
        rec.depth_hw = depth_shape(files["depth"], len(depth_t), rec.rgb)
    return rec


def _check_principal_point(path: Path, K: np.ndarray, info: video.VideoInfo) -> None:
    if not (0 < K[0, 2] < info.width and 0 < K[1, 2] < info.height):
        raise InputError(
            path,
            f"intrinsics principal point ({K[0, 2]:.1f}, {K[1, 2]:.1f}) lies outside the {info.width}x{info.height} "
            "video (intrinsics for another resolution?)",
        )


def depth_shape(path: Path, n_listed: int, main: video.VideoInfo | None) -> tuple[int, int]:
    """(H, W) of the headerless depth frames: the file must hold exactly ``n_listed`` frames, and a frame's pixel
    count with the main video's aspect ratio gives the resolution (256x192 on an iPhone 15 Pro; never assumed)."""
    if not path.is_file():
        raise InputError(path, "depth file is missing")
    size = path.stat().st_size
    if size == 0 or size % (n_listed * DEPTH_BYTES):
        raise InputError(
            path,
            f"is {size} bytes: not a whole number of float16 frames for the JSON's {n_listed} depthTimes "
            "(truncated file, or a depth/pose count mismatch)",
        )
    px = size // (n_listed * DEPTH_BYTES)
    aw, ah = (main.width, main.height) if main is not None else (4, 3)
    w = round(np.sqrt(px * aw / ah))
    h = px // w if w else 0
    if w * h != px or abs(w / h - aw / ah) > 0.01:
        raise InputError(path, f"{px} pixels per frame do not form a {aw}:{ah} image (truncated file?)")
    return h, w


__all__ = ["FrameMap", "SideRecording", "depth_shape", "map_frames", "read_side", "refine_times"]
