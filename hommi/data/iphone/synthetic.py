"""A synthetic three-phone iPhUMI session with known ground truth (test fixtures and the ingest benchmark).

The scene (our world, z up, converted to the ARKit world on writing): a floor, a table top at ``TABLE_Z`` and a box
on it. The head camera looks at a point that moves over the table (the ground-truth look-at point is where its
optical axis hits the scene); both grippers move in front of the body; all three devices share a body sway during
the first ``shared_motion_s`` seconds (what the clock-offset estimate uses). Each gripper phone's ultrawide video
shows its two 16 mm finger tags rendered (2x supersampled, perspective warp with the JSON's ultrawide intrinsics)
at the true opening; each gripper also gets a gripper-calibration recording that sweeps its full range.

Every phone stamps its JSON with its own clock offset and millisecond strings, like the app. Ground truth (true
times, our-TCP poses, head camera poses, widths, look-at points) comes back in ``SessionTruth``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Literal

import cv2
import numpy as np

from common.geometry import look_at_rotation
from hommi.data import conventions as cv
from hommi.data.iphone import tags as tagmod
from hommi.data.iphone.layout import RecordingName, depth_intrinsics
from hommi.data.iphone.writer import RecordingWriter

TABLE_Z = 0.75
BOX_MIN = np.array([0.75, -0.05, TABLE_Z])
BOX_MAX = np.array([0.95, 0.15, TABLE_Z + 0.12])
WALL_X = 3.0
#: finger tag centre: distance from the finger's inner face along the opening axis, and its image-down offset (m)
TAG_OUTSET_M = 0.012
TAG_DOWN_M = 0.03
#: ultrawide optical centre in the gripper's opening axis (x, m): the gripper centre is off the camera (HM: 0.0192)
UW_X_OFFSET_M = -0.0192
MAX_OPENING_M = 0.085


def main_intrinsics(w: int, h: int) -> np.ndarray:
    """An iPhone 15 Pro-like main camera (fx = 1303 px at 1920 wide), scaled to ``w`` x ``h``."""
    s = w / 1920.0
    return np.array([[1303.15 * s, 0, 953.19 * s], [0, 1303.15 * s, 723.92 * h / 1440.0], [0, 0, 1.0]])


def ultrawide_intrinsics(w: int = 640, h: int = 480) -> np.ndarray:
    s = w / 640.0
    return np.array([[257.51 * s, 0, 318.71 * s], [0, 257.51 * s, 239.93 * h / 480.0], [0, 0, 1.0]])


# ------------------------------------------------------------------------------------------ scene


def raycast(origin: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance along each ray (..., 3) (unit-free: ``p = origin + s * dir``) to the scene, and a surface id
    (0 floor, 1 table, 2 box, 3 wall)."""
    s = np.full(dirs.shape[:-1], np.inf)
    sid = np.zeros(dirs.shape[:-1], dtype=np.int8)
    dz = dirs[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        for z0, k in ((0.0, 0), (TABLE_Z, 1)):
            t = (z0 - origin[2]) / dz
            p = origin + t[..., None] * dirs
            ok = (t > 0) & np.isfinite(t)
            if k == 1:
                ok &= (p[..., 0] > 0.3) & (p[..., 0] < 1.5) & (np.abs(p[..., 1]) < 0.8)
            m = ok & (t < s)
            s[m], sid[m] = t[m], k
        t = (WALL_X - origin[0]) / dirs[..., 0]
        m = (t > 0) & (t < s)
        s[m], sid[m] = t[m], 3
        inv = 1.0 / dirs
        t1 = (BOX_MIN - origin) * inv
        t2 = (BOX_MAX - origin) * inv
        tn = np.nanmax(np.minimum(t1, t2), axis=-1)
        tf = np.nanmin(np.maximum(t1, t2), axis=-1)
        m = (tf >= tn) & (tn > 0) & (tn < s)
        s[m], sid[m] = tn[m], 2
    return s, sid


def render_head(T_O_C: np.ndarray, K: np.ndarray, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """(depth (h, w) float32 z-depth in m, rgb (h, w, 3) uint8) of the scene from a head camera pose."""
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    d_c = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], axis=-1)
    dirs = d_c @ T_O_C[:3, :3].T
    s, sid = raycast(T_O_C[:3, 3], dirs)
    depth = s.astype(np.float32)  # d_c.z = 1: the ray parameter is the z-depth
    p = T_O_C[:3, 3] + s[..., None] * dirs
    checker = ((np.floor(p[..., 0] / 0.1) + np.floor(p[..., 1] / 0.1)) % 2).astype(np.uint8)
    palette = np.array([[90, 90, 90], [200, 170, 120], [30, 60, 220], [180, 200, 190]], dtype=np.uint8)
    rgb = palette[sid].astype(np.int16)
    rgb += (checker[..., None] * 25).astype(np.int16) * (sid != 2)[..., None]
    return depth, np.clip(rgb, 0, 255).astype(np.uint8)


def look_at_truth(T_O_C: np.ndarray) -> np.ndarray:
    """Where the head camera's optical axis hits the scene (our world)."""
    d = T_O_C[:3, 2]
    s, _ = raycast(T_O_C[:3, 3], d[None])
    return T_O_C[:3, 3] + s[0] * d


# ------------------------------------------------------------------------------------------ motion


@dataclass
class Motion:
    """Ground-truth trajectories as functions of time since the recording start (our world, our TCP)."""

    duration_s: float
    shared_motion_s: float = 1.5
    seed: int = 0
    flip_hands: bool = False
    jump_at_s: float | None = None  # a tracking jump (left phone) at this time

    def body(self, t: np.ndarray) -> np.ndarray:
        """The shared body sway (m), zero after ``shared_motion_s``."""
        a = np.clip(t / self.shared_motion_s, 0, 1)
        env = np.sin(np.pi * a) ** 2
        return (
            np.stack(
                [
                    0.06 * np.sin(2 * np.pi * 1.3 * t),
                    0.05 * np.sin(2 * np.pi * 0.9 * t + 1),
                    0.03 * np.sin(2 * np.pi * 1.7 * t),
                ],
                -1,
            )
            * env[:, None]
        )

    def head(self, t: np.ndarray) -> np.ndarray:
        c = np.stack(
            [0.0 + 0.03 * np.sin(0.7 * t), 0.02 * np.sin(0.5 * t), 1.55 + 0.01 * np.sin(1.1 * t)], -1
        ) + self.body(t)
        tgt = np.stack(
            [0.65 + 0.12 * np.sin(0.6 * t), -0.35 + 0.2 * np.sin(0.45 * t + 0.3), np.full_like(t, TABLE_Z)], -1
        )
        out = np.zeros((len(t), 4, 4))
        for i in range(len(t)):
            fwd = tgt[i] - c[i]
            fwd /= np.linalg.norm(fwd)
            right = np.cross(fwd, [0.0, 0.0, 1.0])
            R0 = np.stack([right / np.linalg.norm(right), np.zeros(3), fwd], 1)
            out[i, :3, :3] = look_at_rotation(c[i], tgt[i], R0)
            out[i, :3, 3] = c[i]
            out[i, 3, 3] = 1
        return out

    def tcp(self, t: np.ndarray, side: str) -> np.ndarray:
        sgn = 1.0 if side == "left" else -1.0
        if self.flip_hands:
            sgn = -sgn
        ph = 0.0 if side == "left" else 1.3
        p = np.stack(
            [
                0.45 + 0.12 * np.sin(0.8 * t + ph),
                sgn * (0.22 + 0.06 * np.sin(0.6 * t + ph)),
                1.0 + 0.08 * np.sin(1.0 * t + ph),
            ],
            -1,
        ) + self.body(t)
        if self.jump_at_s is not None and side == "left":
            p[t >= self.jump_at_s, 0] += 0.4
        out = np.zeros((len(t), 4, 4))
        for i in range(len(t)):
            pitch = 0.6 + 0.25 * np.sin(0.7 * t[i] + ph)  # approach tilted down
            yaw = -sgn * 0.3 + 0.2 * np.sin(0.5 * t[i] + ph)
            roll = 0.25 * np.sin(0.9 * t[i] + ph)
            a = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)])  # approach
            x0 = np.cross(a, [0.0, 0.0, 1.0])  # right of the approach
            x0 /= np.linalg.norm(x0)
            y0 = np.cross(-a, x0)
            x = np.cos(roll) * x0 + np.sin(roll) * y0
            y = np.cross(-a, x)
            out[i, :3, :3] = np.stack([x, y, -a], 1)  # our TCP: approach = -z
            out[i, :3, 3] = p[i]
            out[i, 3, 3] = 1
        return out

    def width(self, t: np.ndarray, side: str) -> np.ndarray:
        ph = 0.0 if side == "left" else 2.0
        return MAX_OPENING_M * (0.5 + 0.45 * np.sin(1.4 * t + ph))


# ------------------------------------------------------------------------------------------ tags


class TagRenderer:
    """Renders a gripper's two finger tags into a gray ultrawide image."""

    def __init__(
        self, K: np.ndarray, size: tuple[int, int], tag_ids: tuple[int, int], nominal_z: float, ss: int = 2
    ) -> None:
        self.K, self.size, self.ids, self.z, self.ss = K, size, tag_ids, nominal_z, ss
        d = cv2.aruco.getPredefinedDictionary(tagmod.TAG_DICT)
        cell = 24
        self.marker_px = 6 * cell
        self.margin = cell
        self.imgs = [
            cv2.copyMakeBorder(
                cv2.aruco.generateImageMarker(d, i, self.marker_px),
                cell,
                cell,
                cell,
                cell,
                cv2.BORDER_CONSTANT,
                value=255,
            )
            for i in tag_ids
        ]
        rng = np.random.default_rng(7)
        self.bg = np.clip(rng.normal(110, 25, (size[1], size[0])), 0, 255).astype(np.uint8)
        self.bg = cv2.GaussianBlur(self.bg, (0, 0), 2)

    def tag_centres(self, width_m: float) -> list[np.ndarray]:
        """Tag centres in the ultrawide optical frame for an opening ``width_m`` (left finger at -x)."""
        h = width_m / 2 + TAG_OUTSET_M
        return [np.array([UW_X_OFFSET_M - h, TAG_DOWN_M, self.z]), np.array([UW_X_OFFSET_M + h, TAG_DOWN_M, self.z])]

    def render(self, width_m: float, visible: tuple[bool, bool] = (True, True)) -> np.ndarray:
        ss = self.ss
        W, H = self.size
        out = cv2.resize(self.bg, (W * ss, H * ss), interpolation=cv2.INTER_LINEAR)
        K = self.K.copy()
        K[:2] *= ss
        K[0, 2] += (ss - 1) / 2
        K[1, 2] += (ss - 1) / 2
        obj = tagmod.tag_object_points(tagmod.TAG_SIZE_M)
        for k, (c, img) in enumerate(zip(self.tag_centres(width_m), self.imgs, strict=True)):
            if not visible[k]:
                continue
            tilt = np.deg2rad(12.0 if k == 0 else -12.0)
            Ry = np.array([[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]])
            R = Ry @ np.diag([1.0, -1.0, -1.0])  # facing the camera, image-up = tag +y
            pts = (obj @ R.T + c) @ K.T
            dst = (pts[:, :2] / pts[:, 2:]).astype(np.float32)
            m, p = self.margin, self.marker_px
            src = np.array([[m, m], [m + p, m], [m + p, m + p], [m, m + p]], dtype=np.float32)
            # corners are pixel corners of the marker image: shift by half a pixel to pixel-centre coordinates
            Hm = cv2.getPerspectiveTransform(src - 0.5, dst)
            warped = cv2.warpPerspective(img, Hm, (W * ss, H * ss), flags=cv2.INTER_LINEAR, borderValue=0)
            mask = cv2.warpPerspective(
                np.full_like(img, 255), Hm, (W * ss, H * ss), flags=cv2.INTER_LINEAR, borderValue=0
            )
            a = mask.astype(np.float32) / 255.0
            out = (out * (1 - a) + warped * a).astype(np.uint8)
        return cv2.resize(out, (W, H), interpolation=cv2.INTER_AREA)


# ------------------------------------------------------------------------------------------ session


@dataclass
class DeviceTruth:
    side: str
    t: np.ndarray  # (n,) true times of its ARFrames (s)
    clock_offset_s: float
    T_O_P: np.ndarray | None = None  # our TCP (grippers)
    T_O_C: np.ndarray | None = None  # head camera optical (head)
    width: np.ndarray | None = None
    look_at: np.ndarray | None = None  # head: ground-truth look-at point (our world)
    json_path: Path | None = None


@dataclass
class SessionTruth:
    root: Path
    prefix: str
    devices: dict[str, DeviceTruth] = field(default_factory=dict)
    calibrations: dict[str, Path] = field(default_factory=dict)
    mount: cv.MountCalibration = cv.MOUNT_IPHUMI_15PRO
    max_width_m: float = MAX_OPENING_M


def write_session(
    root: str | Path,
    *,
    duration_s: float = 3.0,
    main_size: tuple[int, int] = (640, 480),
    depth_size: tuple[int, int] = (256, 192),
    sides: tuple[str, ...] = ("left", "right", "head"),
    clock_offsets_s: dict[str, float] | None = None,
    start_delays_s: dict[str, float] | None = None,
    content: Literal["raycast", "texture"] = "raycast",
    session: str = "synthetic",
    start: datetime | None = None,
    rand: int = 12345,
    mount: cv.MountCalibration = cv.MOUNT_IPHUMI_15PRO,
    motion: Motion | None = None,
    drop_rgb_frames: dict[str, list[int]] | None = None,
    hide_tag: dict[str, tuple[int, list[int]]] | None = None,
    depth_repeat_frames: list[int] | None = None,
    calibration: bool = True,
    crf: int = 20,
    preset: str = "veryfast",
    fps: float = 60.0,
    uw_every: int = 6,
) -> SessionTruth:
    """Write one demonstration (one recording per side) and the gripper-calibration recordings under ``root``
    in the export layout; returns the ground truth."""
    root = Path(root)
    start = start or datetime(2026, 4, 30, 0, 41, 19, 500000, tzinfo=UTC)
    t0 = start.timestamp()
    motion = motion or Motion(duration_s)
    offs = {"left": 0.030, "right": -0.020, "head": 0.0} | (clock_offsets_s or {})
    delays = {"left": 0.05, "right": 0.11, "head": 0.0} | (start_delays_s or {})
    drops = drop_rgb_frames or {}
    hide = hide_tag or {}
    K_uw = ultrawide_intrinsics()
    K_main = main_intrinsics(*main_size)
    K_d = depth_intrinsics(K_main, main_size, depth_size)
    tag_ids = {"left": (6, 7), "right": (0, 1)}
    truth = SessionTruth(root, "", mount=mount)

    cal_names: dict[str, str] = {}
    if calibration:
        for side in (s for s in sides if s != "head"):
            name = RecordingName.make(
                datetime.fromtimestamp(t0 - 120, UTC), rand + 1, session, "grippercalibration", side
            )
            w = RecordingWriter(
                root, name, K_main=K_main, K_ultrawide=K_uw, clock_offset_s=offs[side], crf=crf, preset=preset
            )
            rend = TagRenderer(K_uw, (640, 480), tag_ids[side], mount.artag_z_m)
            n = int(3.0 * fps)
            for i in range(n):
                tt = t0 - 120 + i / fps
                uw = None
                if i % uw_every == 0:
                    opening = MAX_OPENING_M * 0.5 * (1 - np.cos(2 * np.pi * i / n * 1.5))
                    uw = rend.render(float(np.clip(opening, 0, MAX_OPENING_M)))
                w.add_frame(tt, ultrawide=uw)
            truth.calibrations[side] = w.close()
            cal_names[side] = name.name

    name0 = RecordingName.make(start, rand, session, "demonstration", "head")
    truth.prefix = name0.prefix
    tex = _texture(main_size) if content == "texture" else None
    for side in sides:
        name = RecordingName.make(start, rand, session, "demonstration", side)  # type: ignore[arg-type]
        n = int((duration_s - delays[side]) * fps)
        tt = delays[side] + np.arange(n) / fps
        dev = DeviceTruth(side, t0 + tt, offs[side])
        w = RecordingWriter(
            root,
            name,
            K_main=K_main,
            K_ultrawide=K_uw,
            main_size=main_size,
            sides_present=list(sides),
            gripper_calibration_run_name=cal_names.get(side, ""),
            clock_offset_s=offs[side],
            arkit_clock_origin_s=500.0 + 100 * len(truth.devices),
            crf=crf,
            preset=preset,
        )
        if side == "head":
            dev.T_O_C = motion.head(tt)
            T_O_I = dev.T_O_C @ _T(cv.R_ARKIT_CAM_OPENCV)
            dev.look_at = np.stack([look_at_truth(T) for T in dev.T_O_C])
        else:
            dev.T_O_P = motion.tcp(tt, side)
            dev.width = motion.width(tt, side)
            T_I_P = mount.matrix() @ _T(cv.R_H_P)
            T_O_I = dev.T_O_P @ np.linalg.inv(T_I_P)
            rend = TagRenderer(K_uw, (640, 480), tag_ids[side], mount.artag_z_m)
        T_W_I = cv.ours_to_arkit_world(T_O_I)
        hidden_tag, hidden_frames = hide.get(side, (0, []))
        hidden = set(hidden_frames)
        for i in range(n):
            depth = None
            if side == "head":
                repeat = depth_repeat_frames is not None and i in depth_repeat_frames and i > 0
                if content == "raycast":
                    _, rgb = render_head(dev.T_O_C[i], K_main, *main_size)
                    d_small, _ = render_head(dev.T_O_C[i], K_d, *depth_size)
                    depth = None if repeat else d_small
                else:
                    rgb = _shifted(tex, i)
                    depth = None if repeat else render_head(dev.T_O_C[i], K_d, *depth_size)[0]
                uw = None if i % uw_every else np.full((480, 640), 100, np.uint8)
            else:
                rgb = _shifted(tex, i) if tex is not None else np.full((main_size[1], main_size[0], 3), 128, np.uint8)
                depth = np.full((depth_size[1], depth_size[0]), 0.5, np.float32)
                uw = None
                if i % uw_every == 0:
                    vis = (True, True)
                    if i in hidden:
                        vis = (hidden_tag != 0, hidden_tag != 1)
                    uw = rend.render(float(dev.width[i]), vis)
            w.add_frame(
                float(t0 + tt[i]), T_W_I[i], rgb=rgb, ultrawide=uw, depth=depth, drop_rgb=i in set(drops.get(side, []))
            )
        dev.json_path = w.close()
        truth.devices[side] = dev
    return truth


def _T(R: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    return T


def _texture(size: tuple[int, int]) -> np.ndarray:
    """A detailed image (noise + edges) a little larger than ``size``: shifting it gives realistic H.264 bitrates."""
    w, h = size
    rng = np.random.default_rng(3)
    base = rng.integers(0, 255, (h // 8 + 8, w // 8 + 8, 3), dtype=np.uint8)
    img = cv2.resize(base, (w + 64, h + 64), interpolation=cv2.INTER_CUBIC)
    noise = rng.integers(-12, 12, img.shape, dtype=np.int16)
    return np.clip(img.astype(np.int16) + noise, 0, 255).astype(np.uint8)


def _shifted(tex: np.ndarray | None, i: int) -> np.ndarray:
    if tex is None:
        raise ValueError("texture content needs a texture")
    dx, dy = (i * 3) % 64, (i * 2) % 64
    h, w = tex.shape[0] - 64, tex.shape[1] - 64
    return np.ascontiguousarray(tex[dy : dy + h, dx : dx + w])


__all__ = [
    "DeviceTruth",
    "Motion",
    "SessionTruth",
    "TagRenderer",
    "depth_intrinsics",
    "look_at_truth",
    "main_intrinsics",
    "raycast",
    "render_head",
    "ultrawide_intrinsics",
    "write_session",
]
