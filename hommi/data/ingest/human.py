"""One human demonstration (three phones) -> an ``EpisodePlan``: everything but the video frames.

Steps, in order (each failure is an ``InputError`` naming the file, or a QA verdict):
1. read and check every side (``iphone.reader``) and its gripper-calibration recording;
2. finger tags in the ultrawide videos -> gripper range (calibration) and widths (demonstration);
3. per-phone clock offsets from the shared start motion (``clock``), corrected when confident;
4. one grid of absolute times at ``fps`` over the span all phones cover; poses on it (slerp), our frames
   (``conventions``): TCPs in our TCP axes, the head camera optical frame, our z-up world;
5. the latest main-video frame and depth frame at each step; look-at labels from the head depth;
6. QA verdicts.
The frames are decoded later, in chunks (``frames.render_chunk``), from the plan's per-step frame indices.
"""

from __future__ import annotations

import functools
import hashlib
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hommi.data import conventions as cv
from hommi.data.episode import SourceFile
from hommi.data.ingest import align, clock, qa
from hommi.data.ingest.config import IngestConfig
from hommi.data.ingest.head_geometry import intrinsics, look_at_authors, look_at_ray, pointmap_square
from hommi.data.input_error import InputError
from hommi.data.iphone import tags as tagmod
from hommi.data.iphone import video
from hommi.data.iphone.discover import Demonstration
from hommi.data.iphone.layout import SIMULATION_KEY, depth_intrinsics
from hommi.data.iphone.reader import SideRecording, read_side

CAMERAS = {"left": "wrist_left", "right": "wrist_right", "head": "head"}
REQUIRED_SIDES = ("left", "right", "head")


@dataclass
class StreamPlan:
    """What a chunk worker needs to produce one camera's frames."""

    camera: str
    video: video.VideoInfo
    frame_for_step: np.ndarray  # (N,) decoded-frame index shown at each step
    res: int
    depth_path: str | None = None
    depth_hw: tuple[int, int] | None = None
    depth_for_step: np.ndarray | None = None
    K_depth: np.ndarray | None = None


@dataclass
class EpisodePlan:
    name: str
    t: np.ndarray  # (N,) grid times, s, on the reference phone's clock
    T_left: np.ndarray
    T_right: np.ndarray
    T_head_camera: np.ndarray
    widths: np.ndarray  # (N, 2)
    look_at: np.ndarray  # (N, 3) world
    look_at_z: np.ndarray  # (N,) head camera frame depth of the label (m)
    streams: list[StreamPlan]
    pointmap_res: int
    verdicts: list[qa.Verdict]
    clock: list[clock.OffsetEstimate]
    source_files: list[SourceFile]
    fingerprint: str
    info: dict = field(default_factory=dict)
    cpu_s: float = 0.0  # process CPU seconds of planning (reading, tags, clock, alignment, look-at labels)
    # raw things for the report
    width_samples: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    look_at_both: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def accepted(self) -> bool:
        return all(v.passed for v in self.verdicts)

    @property
    def reasons(self) -> list[str]:
        return [f"{v.check}: {v.reason}" for v in self.verdicts if not v.passed]


# --------------------------------------------------------------------------------------------- identity


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(functools.partial(f.read, 1 << 22), b""):
            h.update(block)
    return h.hexdigest()


def input_fingerprint(paths: list[Path], cfg: IngestConfig) -> str:
    """Identity of an episode's inputs and config: JSON contents, every file's size and mtime, the config."""
    h = hashlib.sha256(cfg.fingerprint().encode())
    for p in sorted(paths):
        st = p.stat()
        h.update(f"{p.name}|{st.st_size}|{st.st_mtime_ns}".encode())
        if p.suffix == ".json":
            h.update(p.read_bytes())
    return h.hexdigest()


def demo_inputs(demo: Demonstration) -> list[Path]:
    out: list[Path] = []
    for p in [*demo.sides.values(), *demo.calibrations.values()]:
        stem = p.name[: -len(".json")]
        out += [
            q for q in sorted(p.parent.glob(f"{stem}*")) if q.is_file() and not q.name.endswith("_depthpreview.mp4")
        ]
    return out


# --------------------------------------------------------------------------------------------- tags


@functools.lru_cache(maxsize=32)
def _calibration(
    json_path: str, mtime_ns: int, nominal_z: float, z_tol: float, min_rate: float, max_gap_s: float, tol_s: float
) -> tagmod.GripperRange:
    rec = read_side(
        json_path, need_rgb=False, need_ultrawide=True, need_depth=False, max_gap_s=max_gap_s, frame_tol_s=tol_s
    )
    track = tag_track(rec)
    try:
        return tagmod.calibrate(track, nominal_z=nominal_z, z_tol=z_tol, min_detection_rate=min_rate)
    except tagmod.CalibrationError as e:
        raise InputError(rec.files["ultrawide"], f"gripper calibration failed: {e}") from e


def tag_track(rec: SideRecording, time_offset_s: float = 0.0) -> tagmod.TagTrack:
    """Detect the finger tags in every ultrawide frame (gray decode, ArUco + IPPE square)."""
    if rec.uw is None or rec.uw_map is None:
        raise InputError(rec.json_path, "was read without its ultrawide video")
    det = tagmod.make_detector()
    tags: list[dict[int, np.ndarray]] = []
    for _, img in video.decode(rec.files["ultrawide"], fmt="gray", expect_frames=rec.uw.n_frames):
        tags.append(tagmod.detect_tags(img, det, rec.K_uw))
    if len(tags) != rec.uw.n_frames:
        raise InputError(rec.files["ultrawide"], f"decoded {len(tags)} of {rec.uw.n_frames} frames")
    return tagmod.TagTrack(rec.uw_t[rec.uw_map.json_index] - time_offset_s, tags)


# --------------------------------------------------------------------------------------------- plan


def plan_demonstration(
    demo: Demonstration,
    cfg: IngestConfig,
    *,
    root: Path | None = None,
    videos: dict[str, video.VideoInfo] | None = None,
) -> EpisodePlan:
    """Read, check and align one demonstration (``InputError`` on bad input). ``videos``: side -> the main
    video's ``video.probe`` where the caller has made it (``run.probe_main_videos``), not probed again."""
    cpu0 = time.process_time()
    if demo.problems:
        raise InputError(next(iter(demo.sides.values()), demo.prefix), "; ".join(demo.problems))
    missing = [s for s in REQUIRED_SIDES if s not in demo.sides]
    if missing:
        raise InputError(
            next(iter(demo.sides.values())), f"the HoMMI episode needs left, right and head phones; {missing} missing"
        )
    recs: dict[str, SideRecording] = {}
    for side, p in demo.sides.items():
        recs[side] = read_side(
            p,
            need_rgb=True,
            need_ultrawide=side != "head",
            need_depth=side == "head",
            max_gap_s=cfg.max_timestamp_gap_s,
            frame_tol_s=cfg.frame_match_tol_s,
            rgb_video=(videos or {}).get(side),
        )
    info: dict = {"sides": {}}
    verdicts: list[qa.Verdict] = []
    for side, r in recs.items():
        if r.rgb is None or r.rgb_map is None:
            raise InputError(r.json_path, "was read without its main video")
        info["sides"][side] = {
            "device": r.meta.deviceIdentifier,
            "gripper_id": r.meta.gripperID,
            "main_video": f"{r.rgb.width}x{r.rgb.height} {r.rgb.codec} {r.rgb.container}",
            "frames": r.rgb.n_frames,
            "missing_frames": r.rgb_map.n_missing,
            "time_refinement": r.time_refinement,
        }
        verdicts += qa.tracking(side, r.pose_t, r.T_W_I, cfg.qa)
        verdicts.append(qa.missing_frames(side, r.rgb_map.n_missing, r.rgb_map.n_listed, cfg.qa))

    # clock offsets (reference: cfg.clock.reference)
    ref = cfg.clock.reference if cfg.clock.reference in recs else next(iter(recs))
    offsets: dict[str, float] = dict.fromkeys(recs, 0.0)
    estimates: list[clock.OffsetEstimate] = []
    for side, r in recs.items():
        if side == ref:
            continue
        off, corr = clock.estimate_offset(
            recs[ref].pose_t,
            recs[ref].T_W_I[:, :3, 3],
            r.pose_t,
            r.T_W_I[:, :3, 3],
            window_s=cfg.clock.window_s,
            max_lag_s=cfg.clock.max_lag_s,
        )
        confident = corr >= cfg.clock.min_correlation
        applied = cfg.clock.correct and confident
        note = (
            ("corrected" if applied else "not corrected (clock.correct is false)")
            if confident
            else f"not corrected: correlation {corr:.2f} < {cfg.clock.min_correlation}"
        )
        estimates.append(clock.OffsetEstimate(side, off, corr, applied, note))
        if applied:
            offsets[side] = off
            verdicts.append(qa.clock(side, off, cfg.qa))

    # widths (before the grid: the tag times carry the same clock correction)
    width_fn: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    mounts: dict[str, cv.MountCalibration] = {}
    for side in ("left", "right"):
        r = recs[side]
        mount = cfg.mount_for(r.meta.gripperID, r.meta.deviceIdentifier)
        mounts[side] = mount
        cal_path = demo.calibrations[side]
        rng = _calibration(
            str(cal_path),
            cal_path.stat().st_mtime_ns,
            mount.artag_z_m,
            cfg.tag_z_tolerance_m,
            cfg.tag_min_detection_rate,
            cfg.max_timestamp_gap_s,
            cfg.frame_match_tol_s,
        )
        track = tag_track(r, offsets[side])
        ws = tagmod.widths(track, rng, nominal_z=mount.artag_z_m, z_tol=cfg.tag_z_tolerance_m)
        width_fn[side] = (ws.t, ws.width)
        span = (float(r.pose_t[0] - offsets[side]), float(r.pose_t[-1] - offsets[side]))
        verdicts += qa.widths(side, ws.raw, ws.t, ws.n_frames, span, rng.min_width_m, rng.max_width_m, cfg.qa)
        info["sides"][side].update(
            mount=mount.name,
            gripper_range_mm=[round(rng.min_width_m * 1e3, 2), round(rng.max_width_m * 1e3, 2)],
            tags=[rng.left_tag, rng.right_tag],
            width_kinds={
                "both": int((ws.kind == 1).sum()),
                "left_only": int((ws.kind == 2).sum()),
                "right_only": int((ws.kind == 3).sum()),
            },
            calibration=cal_path.name,
        )

    # the grid
    t_pose = {s: r.pose_t - offsets[s] for s, r in recs.items()}
    grid = align.make_grid([(t[0], t[-1]) for t in t_pose.values()], cfg.fps)
    verdicts.append(qa.duration(grid.size, cfg.fps, cfg.qa))
    if grid.size < 2:
        raise InputError(
            demo.sides[ref], f"the phones' recordings do not overlap in time (after clock offsets {offsets})"
        )
    T_I = {s: align.interpolate_poses(t_pose[s], recs[s].T_W_I, grid) for s in recs}
    verdicts += qa.initial_layout(T_I["left"][0], T_I["right"][0], T_I["head"][0], cfg.qa)
    T_left = cv.arkit_world_to_ours(cv.phone_to_tcp(T_I["left"], mounts["left"]))
    T_right = cv.arkit_world_to_ours(cv.phone_to_tcp(T_I["right"], mounts["right"]))
    T_head_cam = cv.arkit_world_to_ours(cv.cap_phone_to_head_camera(T_I["head"]))
    widths = np.stack(
        [align.interpolate_hold(*width_fn["left"], grid), align.interpolate_hold(*width_fn["right"], grid)], axis=-1
    )
    widths = np.nan_to_num(widths, nan=0.0)

    # frames per step
    streams: list[StreamPlan] = []
    for side, r in recs.items():
        if r.rgb is None or r.rgb_map is None:
            raise InputError(r.json_path, "was read without its main video")
        frame_t = r.rgb_t[r.rgb_map.json_index] - offsets[side]
        streams.append(
            StreamPlan(
                CAMERAS[side],
                r.rgb,
                align.latest_index(frame_t, grid),
                cfg.head_res if side == "head" else cfg.wrist_res,
            )
        )
    head = recs["head"]
    if head.depth_hw is None or head.rgb is None:
        raise InputError(head.json_path, "was read without its depth or main video")
    dh, dw = head.depth_hw
    K_d = depth_intrinsics(head.K_main, (head.rgb.width, head.rgb.height), (dw, dh))
    depth_idx = align.latest_index(head.depth_t - offsets["head"], grid)
    hs = streams[-1]
    hs.depth_path, hs.depth_hw, hs.depth_for_step, hs.K_depth = str(head.files["depth"]), head.depth_hw, depth_idx, K_d

    # look-at labels (both rules, the configured one is stored)
    depth = head.depth_frames()
    Kd = intrinsics(K_d, dw, dh)
    uniq = np.unique(depth_idx)
    z_ray = {int(i): look_at_ray(np.asarray(depth[i], dtype=np.float32), Kd) for i in uniq}
    if cfg.look_at_rule == "authors":
        # on the authors' 512^2 pointmap (their top-k counts replicated pixels)
        z_auth = {
            int(i): look_at_authors(pointmap_square(np.asarray(depth[i]), Kd, cfg.head_res), cfg.look_at_top_k)
            for i in uniq
        }
    else:
        z_auth = {}
    z_rule = z_ray if cfg.look_at_rule == "ray" else z_auth
    z = np.array([z_rule[int(i)] for i in depth_idx])
    bad = ~np.isfinite(z) | (z <= 0)
    verdicts += qa.depth(head.depth_repeat, head.depth_t, bad, cfg.qa)
    z_f = np.ones_like(z) if bad.all() else np.interp(grid, grid[~bad], z[~bad])
    look_local = np.stack([np.zeros_like(z_f), np.zeros_like(z_f), z_f], axis=-1)
    look_at = np.einsum("nij,nj->ni", T_head_cam[:, :3, :3], look_local) + T_head_cam[:, :3, 3]
    del depth

    paths = demo_inputs(demo)
    srcs = [SourceFile(path=_rel(p, root), sha256=_sha256(p), size_bytes=p.stat().st_size) for p in paths]
    # task labels: the voice host's, else head > left > right (iPhUMI label stage)
    label_src = next((r for r in recs.values() if r.meta.isVoiceHost), None) or next(
        recs[s] for s in ("head", "left", "right") if s in recs
    )
    info.update(
        tasks=list(dict.fromkeys(label_src.meta.taskNames)),
        clock_reference=ref,
        look_at_rule=cfg.look_at_rule,
        look_at_filled_steps=int(bad.sum()),
        depth_intrinsics=np.round(K_d, 4).tolist(),
        grid_start_unix_s=float(grid[0]),
        duration_s=float(grid[-1] - grid[0]),
        session=demo.session,
    )
    sim = (recs["head"].meta.model_extra or {}).get(SIMULATION_KEY)
    if sim is not None:
        if not isinstance(sim, dict):
            raise InputError(demo.sides["head"], f"{SIMULATION_KEY!r} must be a JSON object, got {type(sim).__name__}")
        info[SIMULATION_KEY] = sim
    return EpisodePlan(
        name=demo.prefix,
        t=grid,
        T_left=T_left,
        T_right=T_right,
        T_head_camera=T_head_cam,
        widths=widths,
        look_at=look_at,
        look_at_z=z_f,
        streams=streams,
        pointmap_res=cfg.pointmap_res,
        verdicts=verdicts,
        clock=estimates,
        source_files=srcs,
        fingerprint=input_fingerprint(paths, cfg),
        info=info,
        width_samples={s: width_fn[s] for s in width_fn},
        look_at_both={"ray": np.array([z_ray[int(i)] for i in depth_idx]), **({"authors": z} if z_auth else {})},
        cpu_s=time.process_time() - cpu0,
    )


def _rel(p: Path, root: Path | None) -> str:
    if root is not None:
        try:
            return str(p.relative_to(root))
        except ValueError:
            pass
    return os.fspath(p)


__all__ = [
    "CAMERAS",
    "EpisodePlan",
    "StreamPlan",
    "demo_inputs",
    "input_fingerprint",
    "plan_demonstration",
    "tag_track",
]
