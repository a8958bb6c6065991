"""The two on-disk layouts ``Dataset`` reads, turned into one in-memory view (numpy).

- ``hommi``: ours (``hommi.data.store`` module docstring), format versions 1 and 2.
- ``authors``: the HoMMI authors' / UMI ``ReplayBuffer`` (``dataset.zarr.zip``; notes-data.md section 3): no
  format attribute; ``data/gripper_{left,right,head}_eef_pos`` + ``_eef_rot_axis_angle`` (rotation vectors, UMI
  TCP axes, converted by ``conventions.umi_tcp_to_robot``; the head pose is already the camera optical
  frame), ``gripper_{left,right}_gripper_width`` (N, 1), ``camera_head_lookatpoint`` (N, 3) in the head
  camera frame (moved to the world with the same step's head pose), ``camera_{left,right,head}_main_rgb``
  (-> ``wrist_left``, ``wrist_right``, ``head``), ``camera_head_pointmap``. No timestamps: steps are placed at
  ``authors_step_rate_hz`` (60 Hz, their grid). Episode names from ``meta/episode_names`` when present.

Both are checked on open: required keys, row counts, dtypes, finite low-dim values and rigid poses; every
error names the episode (by name) and the key.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zarr

from common.geometry import pose7_to_T
from hommi.data.conventions import umi_tcp_to_robot
from hommi.data.episode import DatasetError, EpisodeMeta, Steps, check_steps

AUTHORS_CAMERAS = {
    "camera_left_main_rgb": "wrist_left",
    "camera_right_main_rgb": "wrist_right",
    "camera_head_main_rgb": "head",
}
AUTHORS_POINTMAPS = {"camera_head_pointmap": "head"}


@dataclass
class LayoutView:
    name: str
    step_rate_hz: float
    episode_starts: np.ndarray  # (E,) first step row of each episode
    episode_ends: np.ndarray  # (E,) one past its last
    episode_meta: list[EpisodeMeta]
    low_dim: Steps  # every stored step row
    rgb_keys: dict[str, str]  # camera -> data/<key>
    pointmap_keys: dict[str, str]
    n_rows: int = 0
    frame_index: dict[str, np.ndarray] = field(default_factory=dict)  # data/<key> -> (n_rows,) stored frame row


class _Rows:
    """Step row -> (episode name, step within it), for error messages."""

    def __init__(self, starts: np.ndarray, ends: np.ndarray, names: list[str]) -> None:
        self.order = np.argsort(starts, kind="stable")
        self.starts, self.ends, self.names = starts, ends, names

    def fail(self, row: int, key: str, what: str) -> DatasetError:
        """``episode '<name>', key '<key>': <what> at step <i>`` (or the row, outside every episode)."""
        k = int(np.searchsorted(self.starts[self.order], row, side="right")) - 1
        if k >= 0:
            e = int(self.order[k])
            if row < int(self.ends[e]):
                return DatasetError(
                    f"episode {self.names[e]!r}, key {key!r}: {what} at step {row - int(self.starts[e])}"
                )
        return DatasetError(f"key {key!r}: {what} at step row {row} (of a deleted or replaced episode)")


def _rotvec_to_mat(rv: np.ndarray) -> np.ndarray:
    rv = np.asarray(rv, dtype=np.float64)
    theta = np.linalg.norm(rv, axis=-1, keepdims=True)
    small = theta < 1e-12
    k = np.where(small, 0.0, rv / np.where(small, 1.0, theta))
    K = np.zeros((*rv.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    s, c = np.sin(theta)[..., None], np.cos(theta)[..., None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def pose_from_pos_rotvec(pos: np.ndarray, rotvec: np.ndarray) -> np.ndarray:
    """(N, 3) + (N, 3) rotation vectors -> (N, 4, 4)."""
    T = np.zeros((pos.shape[0], 4, 4))
    T[:, :3, :3] = _rotvec_to_mat(rotvec)
    T[:, :3, 3] = pos
    T[:, 3, 3] = 1.0
    return T


def _episode_names(ends: np.ndarray, root: zarr.Group) -> list[str]:
    if "meta/episode_names" in root:
        names = [str(n) for n in root["meta/episode_names"][:]]
        if len(names) == len(ends):
            return names
    return [f"episode_{i:05d}" for i in range(len(ends))]


def _check_ends(path: Path, ends: np.ndarray, names: list[str], n_rows: int | None) -> None:
    if ends.ndim != 1 or ends.dtype.kind not in "iu":
        raise DatasetError(f"dataset {str(path)!r}, key 'meta/episode_ends': shape {ends.shape} dtype {ends.dtype}")
    if ends.size == 0:
        raise DatasetError(f"dataset {str(path)!r}, key 'meta/episode_ends': the dataset has no episodes")
    lens = np.diff(np.r_[0, ends])
    if np.any(lens <= 0):
        i = int(np.flatnonzero(lens <= 0)[0])
        raise DatasetError(
            f"episode {names[i]!r}, key 'meta/episode_ends': the episode is empty ({int(lens[i])} steps)"
        )
    if n_rows is not None and int(ends[-1]) > n_rows:
        raise DatasetError(
            f"dataset {str(path)!r}, key 'meta/episode_ends': episodes end at step {int(ends[-1])}, "
            f"arrays have {n_rows}"
        )


def _lowdim(root: zarr.Group, key: str, n: int, path: Path, width: int | None, rows: _Rows) -> np.ndarray:
    if key not in root["data"]:
        raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': missing")
    arr = root["data"][key]
    if arr.shape[0] < n:
        raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': {arr.shape[0]} rows, expected {n}")
    if width is not None and tuple(arr.shape[1:]) != ((width,) if width else ()):
        raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': shape {arr.shape}, expected (N, {width})")
    if arr.dtype.kind not in "fiu":
        raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': dtype {arr.dtype} is not numeric")
    try:
        a = np.asarray(arr[:n])
    except Exception as e:  # a damaged chunk
        raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': cannot be read ({type(e).__name__}: {e})") from e
    if a.dtype.kind == "f":
        bad = ~np.isfinite(a.reshape(n, -1)).all(axis=1)
        if bad.any():
            raise rows.fail(int(np.flatnonzero(bad)[0]), f"data/{key}", "NaN or inf")
    return a


def _check_frames(root: zarr.Group, keys: dict[str, str], rows: Mapping[str, int], path: Path, kind: str) -> None:
    for key in keys.values():
        if key not in root["data"]:
            raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': missing")
        arr = root["data"][key]
        n = rows[key]
        if arr.ndim != 4 or arr.shape[-1] != 3 or arr.shape[0] < n:
            raise DatasetError(
                f"dataset {str(path)!r}, key 'data/{key}': shape {arr.shape}, expected (N>={n}, H, W, 3)"
            )
        if kind == "rgb" and arr.dtype != np.uint8:
            raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': dtype {arr.dtype}, expected uint8")
        if kind == "pointmap" and arr.dtype.kind != "f":
            raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': dtype {arr.dtype}, expected float")


def _check_poses(steps: Steps, rows: _Rows, keys: dict[str, str]) -> None:
    """Per-episode ``check_steps`` so an error names the episode (and the on-disk key)."""
    for name, start, end in zip(rows.names, rows.starts, rows.ends, strict=True):
        sl = slice(int(start), int(end))
        part = Steps(
            timestamps_ns=steps.timestamps_ns[sl],
            T_left=steps.T_left[sl],
            T_right=steps.T_right[sl],
            T_head_camera=steps.T_head_camera[sl],
            widths=steps.widths[sl],
            look_at=None if steps.look_at is None else steps.look_at[sl],
            T_head=None if steps.T_head is None else steps.T_head[sl],
        )
        try:
            check_steps(part, name)
        except DatasetError as e:
            msg = str(e)
            for field_name, disk in keys.items():
                msg = msg.replace(f"key {field_name!r}", f"key 'data/{disk}'")
            raise DatasetError(msg) from None


def _hommi_ranges(
    path: Path, root: zarr.Group, attrs: dict[str, Any], names: list[str]
) -> tuple[np.ndarray, np.ndarray, int]:
    """(starts, ends, stored step rows): version 2's ranges, or version 1's contiguous ``meta/episode_ends``."""
    n_ep = len(names)
    if attrs["format_version"] == 1:
        if "meta/episode_ends" not in root:
            raise DatasetError(f"dataset {str(path)!r}, key 'meta/episode_ends': missing")
        ends = np.asarray(root["meta/episode_ends"][:n_ep])
        if len(ends) != n_ep:
            raise DatasetError(f"dataset {str(path)!r}, key 'meta/episode_ends': {len(ends)} ends for {n_ep} episodes")
        _check_ends(path, ends, names, None)
        n = int(attrs["n_steps"])
        if int(ends[-1]) != n:
            raise DatasetError(
                f"dataset {str(path)!r}, key 'meta/episode_ends': last end {int(ends[-1])} != n_steps {n}"
            )
        return np.r_[0, ends[:-1]].astype(np.int64), ends.astype(np.int64), n
    ranges = np.asarray(attrs.get("ranges", []), dtype=np.int64).reshape(-1, 2)
    n = int(attrs["n_rows"])
    if ranges.shape[0] != n_ep:
        raise DatasetError(f"dataset {str(path)!r}: {ranges.shape[0]} ranges for {n_ep} episodes")
    starts, ends = ranges[:, 0], ranges[:, 1]
    for name, a, b in zip(names, starts, ends, strict=True):
        if not 0 <= a < b <= n:
            raise DatasetError(f"episode {name!r}: step rows [{a}, {b}) are empty or outside the {n} stored rows")
    order = np.argsort(starts)
    if np.any(starts[order][1:] < ends[order][:-1]):
        k = int(np.flatnonzero(starts[order][1:] < ends[order][:-1])[0])
        raise DatasetError(f"episodes {names[order[k]]!r} and {names[order[k + 1]]!r} share step rows")
    return starts, ends, n


def _frame_index(root: zarr.Group, key: str, n: int, frames: int, path: Path, rows: _Rows) -> np.ndarray:
    """Version 2's ``index/<key>``: one stored frame row per step row, each inside ``[0, frames)``."""
    from hommi.data.store import INDEX_GROUP

    where = f"{INDEX_GROUP}/{key}"
    if where not in root:
        raise DatasetError(f"dataset {str(path)!r}, key {where!r}: missing")
    arr = root[where]
    if arr.ndim != 1 or arr.shape[0] < n or arr.dtype.kind not in "iu":
        raise DatasetError(f"dataset {str(path)!r}, key {where!r}: shape {arr.shape} {arr.dtype}, expected ({n},) int")
    try:
        idx = np.asarray(arr[:n], dtype=np.int64)
    except Exception as e:
        raise DatasetError(f"dataset {str(path)!r}, key {where!r}: cannot be read ({type(e).__name__}: {e})") from e
    live = np.zeros(n, dtype=bool)
    for a, b in zip(rows.starts, rows.ends, strict=True):
        live[int(a) : int(b)] = True
    bad = live & ((idx < 0) | (idx >= frames))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise rows.fail(i, where, f"frame row {int(idx[i])} outside the {frames} stored frames")
    return idx


def open_hommi(path: Path, root: zarr.Group, attrs: dict[str, Any]) -> LayoutView:
    from hommi.data.store import LOWDIM, POINTMAP_PREFIX, POSE7_KEYS, RGB_PREFIX

    n_ep = int(attrs["n_episodes"])
    try:
        metas = [EpisodeMeta.model_validate(m) for m in attrs["episodes"][:n_ep]]
    except Exception as e:
        raise DatasetError(f"dataset {str(path)!r}: invalid episode metadata: {e}") from e
    names = [m.name for m in metas]
    if len(metas) != n_ep:
        raise DatasetError(f"dataset {str(path)!r}: {len(metas)} episode records for {n_ep} episodes")
    starts, ends, n = _hommi_ranges(path, root, attrs, names)
    rows = _Rows(starts, ends, names)
    stored = dict(attrs["keys"])
    fields: dict[str, Any] = {}
    disk_of: dict[str, str] = {}
    for key, (field_name, tail, dtype, required) in LOWDIM.items():
        if key not in stored:
            if required:
                raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': missing")
            continue
        a = _lowdim(root, key, n, path, tail[0] if tail else 0, rows)
        if np.dtype(dtype).kind != a.dtype.kind:
            raise DatasetError(f"dataset {str(path)!r}, key 'data/{key}': dtype {a.dtype}, expected {dtype}")
        if key in POSE7_KEYS:
            q = np.linalg.norm(a[:, 3:7], axis=1)
            if np.any(np.abs(q - 1) > 1e-3):
                i = int(np.flatnonzero(np.abs(q - 1) > 1e-3)[0])
                raise rows.fail(i, f"data/{key}", f"quaternion of norm {q[i]:.4f}")
            a = pose7_to_T(a)
        fields[field_name] = a
        disk_of[field_name] = key
    rgb = {k[len(RGB_PREFIX) :]: k for k in stored if k.startswith(RGB_PREFIX)}
    pms = {k[len(POINTMAP_PREFIX) :]: k for k in stored if k.startswith(POINTMAP_PREFIX)}
    frame_keys = [*rgb.values(), *pms.values()]
    if attrs["format_version"] == 1:
        frame_rows = dict.fromkeys(frame_keys, n)
        index: dict[str, np.ndarray] = {}
    else:
        frame_rows = {k: int(attrs["frame_rows"].get(k, -1)) for k in frame_keys}
        index = {k: _frame_index(root, k, n, frame_rows[k], path, rows) for k in frame_keys}
    _check_frames(root, rgb, frame_rows, path, "rgb")
    _check_frames(root, pms, frame_rows, path, "pointmap")
    steps = Steps(**fields)
    _check_poses(steps, rows, disk_of)
    return LayoutView("hommi", float(attrs["step_rate_hz"]), starts, ends, metas, steps, rgb, pms, n, index)


def open_authors(path: Path, root: zarr.Group, step_rate_hz: float) -> LayoutView:
    if "meta" not in root or "episode_ends" not in root["meta"]:
        raise DatasetError(f"dataset {str(path)!r}, key 'meta/episode_ends': missing")
    if "data" not in root:
        raise DatasetError(f"dataset {str(path)!r}, key 'data': missing")
    ends = np.asarray(root["meta/episode_ends"][:])
    names = _episode_names(ends, root)
    n_arrays = [root["data"][k].shape[0] for k in root["data"].array_keys()]
    _check_ends(path, ends, names, min(n_arrays) if n_arrays else 0)
    n = int(ends[-1])
    starts = np.r_[0, ends[:-1]].astype(np.int64)
    rows = _Rows(starts, ends.astype(np.int64), names)

    def ld(key: str, width: int) -> np.ndarray:
        return _lowdim(root, key, n, path, width, rows).astype(np.float64)

    fields: dict[str, Any] = {}
    disk_of: dict[str, str] = {}
    for side, field_name in (("left", "T_left"), ("right", "T_right"), ("head", "T_head_camera")):
        pos_key, rot_key = f"gripper_{side}_eef_pos", f"gripper_{side}_eef_rot_axis_angle"
        T = pose_from_pos_rotvec(ld(pos_key, 3), ld(rot_key, 3))
        fields[field_name] = T if side == "head" else umi_tcp_to_robot(T, side)
        disk_of[field_name] = pos_key
    fields["widths"] = np.concatenate(
        [ld("gripper_left_gripper_width", 1), ld("gripper_right_gripper_width", 1)], axis=1
    )
    disk_of["widths"] = "gripper_left_gripper_width"
    if "camera_head_lookatpoint" in root["data"]:
        p = ld("camera_head_lookatpoint", 3)
        H = fields["T_head_camera"]
        fields["look_at"] = np.einsum("nij,nj->ni", H[:, :3, :3], p) + H[:, :3, 3]
        disk_of["look_at"] = "camera_head_lookatpoint"
    step = np.arange(n) - np.repeat(starts, np.diff(np.r_[0, ends]))
    fields["timestamps_ns"] = np.round(step * (1e9 / step_rate_hz)).astype(np.int64)
    rgb = {cam: k for k, cam in AUTHORS_CAMERAS.items() if k in root["data"]}
    pms = {cam: k for k, cam in AUTHORS_POINTMAPS.items() if k in root["data"]}
    _check_frames(root, rgb, dict.fromkeys(rgb.values(), n), path, "rgb")
    _check_frames(root, pms, dict.fromkeys(pms.values(), n), path, "pointmap")
    steps = Steps(**fields)
    _check_poses(steps, rows, disk_of)
    metas = [EpisodeMeta(name=nm, origin="human", extra={"layout": "authors", "source": str(path)}) for nm in names]
    return LayoutView("authors", step_rate_hz, starts, ends.astype(np.int64), metas, steps, rgb, pms, n)


def open_layout(path: Path, root: zarr.Group, *, authors_step_rate_hz: float = 60.0) -> LayoutView:
    from hommi.data.store import FORMAT, READABLE_VERSIONS

    attrs = dict(root.attrs.asdict())
    if attrs.get("format") == FORMAT:
        if attrs.get("format_version") not in READABLE_VERSIONS:
            raise DatasetError(
                f"dataset {str(path)!r}: format version {attrs.get('format_version')!r}, "
                f"this code reads {', '.join(map(str, READABLE_VERSIONS))}"
            )
        if int(attrs.get("n_episodes", 0)) == 0:
            raise DatasetError(f"dataset {str(path)!r} has no committed episodes")
        return open_hommi(path, root, attrs)
    if "format" in attrs:
        raise DatasetError(f"dataset {str(path)!r}: unknown format {attrs['format']!r}")
    return open_authors(path, root, authors_step_rate_hz)


__all__ = ["AUTHORS_CAMERAS", "LayoutView", "open_layout", "pose_from_pos_rotvec"]
