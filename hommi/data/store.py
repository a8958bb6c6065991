"""The on-disk dataset: a zarr (format 2) replay buffer in the UMI / HoMMI layout, written atomically.

Layout (``DatasetWriter``; a directory ``*.zarr`` or a single file ``*.zarr.zip``)::

    .zattrs                 {"format": "hommi-replay-buffer", "format_version": 1, "step_rate_hz": 60.0,
                             "n_episodes": E, "n_steps": N, "keys": {...}, "episodes": [EpisodeMeta...]}
    data/timestamp_ns       (N,)        int64
    data/tcp_left_pose7     (N, 7)      float64  x y z qw qx qy qz (``common.geometry`` pose7), robot TCP axes
    data/tcp_right_pose7    (N, 7)      float64
    data/head_camera_pose7  (N, 7)      float64  head camera optical frame
    data/head_pose7         (N, 7)      float64  optional: the head link (``Steps.T_head``)
    data/gripper_widths     (N, 2)      float64  [left, right] (m)
    data/look_at            (N, 3)      float64  optional: world frame (m)
    data/rgb_<camera>       (N,H,W,3)   uint8    chunks (1,H,W,3), JPEG (imagecodecs ``imagecodecs_jpeg``)
    data/pointmap_head      (N,h,w,3)   float16  chunks (1,h,w,3), Blosc zstd-5 bitshuffle, camera frame
    meta/episode_ends       (E,)        int64    cumulative step counts (UMI's ReplayBuffer convention)

**Commit point.** The root ``.zattrs`` (one file, replaced atomically by zarr's DirectoryStore) is the only
record of what is committed: ``n_steps``, ``n_episodes``, the keys and the episode metadata. Arrays may be
longer than ``n_steps`` while a writer is appending or after it died; readers only ever see ``[0, n_steps)``,
and the next writer truncates the rest. A ``.zarr.zip`` is staged in a directory beside it and replaces the
old file with ``os.replace`` at ``commit()``. So an interrupted or failed write leaves the dataset as it was.
One writer at a time (``<path>.lock``, ``fcntl.flock``).

**Step rate.** A dataset has one step rate (``step_rate_hz``; human demos 60, robot runs 20). The loader
derives its stride from it (``stride = step_rate_hz / policy rate``, an integer). Each episode's median step
interval must match it within 5 %.

**Image codec.** JPEG q95 by default (``ImageCodec``): ~0.2 ms to encode a 224^2 frame against ~15 ms for the
authors' JPEG-XL q99 (notes-data.md section 9), which is what keeps the ingest near the video-decode rate; JPEG
also decodes ~5x faster in the loader. JPEG-XL (lossy, ``numthreads=1``) is available for writing and is
always readable (the authors' files). **zarr 2.18** (not 3): the authors' format, and measured here 1.5-2.4x
faster random frame reads (224^2 JPEG 0.46 vs 1.1 ms, 512^2 f16 Blosc 1.6 vs 2.9 ms, low-dim row 0.04 vs 0.22
ms); zarr 3 reads and writes the same v2 files (round trip tested), so a later move is a reader change.

``Dataset`` reads both this layout and the authors' ``dataset.zarr.zip`` (``hommi.data.layouts``), validates
keys, shapes, dtypes and finiteness on open (naming the episode and key), keeps the low-dim arrays in memory
and reads frames lazily; it opens its store once per process, so forked loader workers never share a zip
handle (the ``Bad CRC-32`` trap).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import uuid
import zipfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numcodecs
import numpy as np
import zarr
from imagecodecs.numcodecs import Jpeg, Jpegxl, register_codecs

from common.code_version import code_version
from common.geometry import T_to_pose7
from hommi.data.episode import DatasetError, Episode, EpisodeMeta, Steps, check_steps

register_codecs()  # the authors' imagecodecs_jpegxl and our imagecodecs_jpeg must be known before any read

FORMAT = "hommi-replay-buffer"
FORMAT_VERSION = 1
STEP_RATE_TOLERANCE = 0.05
LOWDIM_CHUNK_BYTES = 1 << 20

#: Low-dim keys: on-disk name -> (Steps field, trailing shape, dtype, required)
LOWDIM: dict[str, tuple[str, tuple[int, ...], str, bool]] = {
    "timestamp_ns": ("timestamps_ns", (), "int64", True),
    "tcp_left_pose7": ("T_left", (7,), "float64", True),
    "tcp_right_pose7": ("T_right", (7,), "float64", True),
    "head_camera_pose7": ("T_head_camera", (7,), "float64", True),
    "gripper_widths": ("widths", (2,), "float64", True),
    "head_pose7": ("T_head", (7,), "float64", False),
    "look_at": ("look_at", (3,), "float64", False),
}
POSE7_KEYS = ("tcp_left_pose7", "tcp_right_pose7", "head_camera_pose7", "head_pose7")
RGB_PREFIX = "rgb_"
POINTMAP_PREFIX = "pointmap_"


@dataclass(frozen=True)
class ImageCodec:
    """How RGB frames are compressed when written (reading accepts any registered codec)."""

    kind: Literal["jpeg", "jpegxl"] = "jpeg"
    quality: int = 95

    def make(self) -> numcodecs.abc.Codec:
        if self.kind == "jpeg":
            return Jpeg(level=self.quality)
        return Jpegxl(level=self.quality, lossless=False, numthreads=1)


POINTMAP_CODEC = numcodecs.Blosc(cname="zstd", clevel=5, shuffle=numcodecs.Blosc.BITSHUFFLE)


def is_zip(path: str | Path) -> bool:
    return str(path).endswith(".zip")


# --------------------------------------------------------------------------------------------- writing


def _pose7(T: np.ndarray) -> np.ndarray:
    return np.asarray(T_to_pose7(np.asarray(T, dtype=np.float64)), dtype=np.float64)


def steps_to_columns(s: Steps) -> dict[str, np.ndarray]:
    """The on-disk arrays of ``s`` (key -> array with N rows)."""
    cols: dict[str, np.ndarray] = {
        "timestamp_ns": np.asarray(s.timestamps_ns, dtype=np.int64),
        "tcp_left_pose7": _pose7(s.T_left),
        "tcp_right_pose7": _pose7(s.T_right),
        "head_camera_pose7": _pose7(s.T_head_camera),
        "gripper_widths": np.asarray(s.widths, dtype=np.float64),
    }
    if s.T_head is not None:
        cols["head_pose7"] = _pose7(s.T_head)
    if s.look_at is not None:
        cols["look_at"] = np.asarray(s.look_at, dtype=np.float64)
    for cam, img in s.rgb.items():
        cols[RGB_PREFIX + cam] = np.asarray(img, dtype=np.uint8)
    for cam, pm in s.pointmaps.items():
        cols[POINTMAP_PREFIX + cam] = np.asarray(pm, dtype=np.float16)
    return cols


def _key_spec(key: str, a: np.ndarray) -> dict[str, Any]:
    return {"shape": list(a.shape[1:]), "dtype": str(a.dtype)}


class _Lock:
    def __init__(self, path: Path) -> None:
        self.path = path
        self._fd: int | None = None

    def acquire(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise DatasetError(f"dataset {str(self.path)[:-5]!r} is being written by another process") from None
        self._fd = fd

    def release(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None


class EpisodeAppender:
    """Streams one episode's steps into the writer (``DatasetWriter.open_episode``); nothing is visible to
    readers before ``DatasetWriter.commit()``. Use as a context manager: an exception discards the episode."""

    def __init__(self, writer: DatasetWriter, meta: EpisodeMeta) -> None:
        self.writer = writer
        self.meta = meta
        self.n = 0
        self._last_ts: int | None = None
        self._closed = False

    def append(self, steps: Steps) -> None:
        if self._closed:
            raise DatasetError(f"episode {self.meta.name!r}: append after close")
        check_steps(steps, self.meta.name)
        if len(steps) == 0:
            return
        ts = np.asarray(steps.timestamps_ns, dtype=np.int64)
        if self._last_ts is not None and ts[0] <= self._last_ts:
            raise DatasetError(
                f"episode {self.meta.name!r}, key 'timestamps_ns': chunk starts at or before the last step"
            )
        self.writer._append_columns(self.meta.name, steps_to_columns(steps))
        self._last_ts = int(ts[-1])
        self.n += len(steps)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self.writer._finish_episode(self)

    def discard(self) -> None:
        self._closed = True
        self.writer._discard_episode(self)

    def __enter__(self) -> EpisodeAppender:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.discard()


class DatasetWriter:
    """Appends episodes to a dataset (created if absent); ``commit()`` makes them visible atomically.

    ``step_rate_hz`` is required to create a dataset and must equal the existing one otherwise. The first
    committed episode fixes the keys (cameras, optional fields) and frame shapes; later episodes must match.
    Use as a context manager: ``commit()`` on a clean exit, ``abort()`` on an exception.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        step_rate_hz: float | None = None,
        image_codec: ImageCodec | None = None,
        overwrite: bool = False,
        dataset_info: Mapping[str, Any] | None = None,
    ) -> None:
        self.path = Path(path)
        self.codec = image_codec or ImageCodec()
        self._lock = _Lock(Path(str(self.path) + ".lock"))
        self._lock.acquire()
        try:
            self._open(step_rate_hz, overwrite, dict(dataset_info or {}))
        except BaseException:
            self._lock.release()
            raise

    # ------------------------------------------------------------------------------------------ setup

    def _open(self, step_rate_hz: float | None, overwrite: bool, info: dict[str, Any]) -> None:
        if overwrite and self.path.exists():
            if self.path.is_dir():
                shutil.rmtree(self.path)
            else:
                self.path.unlink()
        if is_zip(self.path):
            self._stage = self.path.parent / f".{self.path.name}.staging-{uuid.uuid4().hex[:8]}"
            for old in self.path.parent.glob(f".{self.path.name}.staging-*"):
                shutil.rmtree(old, ignore_errors=True)  # a dead writer's stage (we hold the lock)
            store_dir = self._stage
            if self.path.exists():
                Dataset(self.path)  # refuse to extend a broken file
                with zipfile.ZipFile(self.path) as zf:
                    zf.extractall(store_dir)
        else:
            self._stage = None
            store_dir = self.path
        self.store = zarr.DirectoryStore(str(store_dir))
        self.root = zarr.open_group(store=self.store, mode="a")
        attrs = dict(self.root.attrs.asdict())
        if not attrs:
            if step_rate_hz is None:
                raise DatasetError(f"dataset {str(self.path)!r} does not exist: step_rate_hz is needed to create it")
            attrs = {
                "format": FORMAT,
                "format_version": FORMAT_VERSION,
                "step_rate_hz": float(step_rate_hz),
                "n_episodes": 0,
                "n_steps": 0,
                "keys": {},
                "episodes": [],
                "info": info,
            }
            self.root.require_group("data")
            self.root.require_group("meta")
            self.root.attrs.put(attrs)
        elif attrs.get("format") != FORMAT or attrs.get("format_version") != FORMAT_VERSION:
            raise DatasetError(
                f"dataset {str(self.path)!r} has format {attrs.get('format')!r} v{attrs.get('format_version')!r}; "
                f"only {FORMAT!r} v{FORMAT_VERSION} can be appended to"
            )
        elif step_rate_hz is not None and abs(float(attrs["step_rate_hz"]) - float(step_rate_hz)) > 1e-9:
            raise DatasetError(
                f"dataset {str(self.path)!r} has step_rate_hz {attrs['step_rate_hz']}, writer asked for {step_rate_hz}"
            )
        self._attrs = attrs
        self.step_rate_hz = float(attrs["step_rate_hz"])
        self._committed_steps = int(attrs["n_steps"])
        self._keys: dict[str, dict[str, Any]] = dict(attrs["keys"])
        self._episodes: list[dict[str, Any]] = list(attrs["episodes"])
        self._ends: list[int] = (
            [int(e) for e in self.root["meta/episode_ends"][: int(attrs["n_episodes"])]]
            if "meta/episode_ends" in self.root
            else []
        )
        self._truncate(self._committed_steps)
        self._n = self._committed_steps  # steps written (committed + staged)
        self._staged: list[tuple[dict[str, Any], int]] = []
        self._staged_keys: dict[str, dict[str, Any]] = {}
        self._current: EpisodeAppender | None = None
        self._current_start = self._n
        self._names = {e["name"] for e in self._episodes}

    def _truncate(self, n: int) -> None:
        data = self.root["data"]
        for key in list(data.array_keys()):
            arr = data[key]
            if key not in self._keys:
                del data[key]  # created by a writer that never committed
            elif arr.shape[0] != n:
                arr.resize((n, *arr.shape[1:]))

    # ------------------------------------------------------------------------------------------ episodes

    def add_episode(self, episode: Episode) -> None:
        """Stage a whole in-memory episode (validated first)."""
        episode.validate()
        with self.open_episode(episode.meta) as app:
            app.append(episode.steps)

    def open_episode(self, meta: EpisodeMeta) -> EpisodeAppender:
        """Start streaming an episode (``append`` chunks of ``Steps``, then ``close``)."""
        if self._current is not None:
            raise DatasetError(f"episode {self._current.meta.name!r} is still open; close it first")
        if meta.name in self._names:
            raise DatasetError(f"episode {meta.name!r}: the dataset already has an episode of that name")
        self._current = EpisodeAppender(self, meta)
        self._current_start = self._n
        return self._current

    def _array_for(self, episode: str, key: str, a: np.ndarray) -> zarr.Array:
        data = self.root["data"]
        spec = _key_spec(key, a)
        want = self._spec().get(key)
        if want is not None and want != spec:
            raise DatasetError(
                f"episode {episode!r}, key {key!r}: shape {spec['shape']} {spec['dtype']}, the dataset stores "
                f"{want['shape']} {want['dtype']}"
            )
        if key in data:
            return data[key]
        tail = tuple(a.shape[1:])
        if key.startswith(RGB_PREFIX):
            chunks, comp = (1, *tail), self.codec.make()
        elif key.startswith(POINTMAP_PREFIX):
            chunks, comp = (1, *tail), POINTMAP_CODEC
        else:
            row = max(1, int(np.prod(tail, dtype=np.int64)) * a.dtype.itemsize)
            chunks, comp = (max(1, LOWDIM_CHUNK_BYTES // row), *tail), None
        return data.create(key, shape=(self._n, *tail), chunks=chunks, dtype=a.dtype, compressor=comp)

    def _spec(self) -> dict[str, dict[str, Any]]:
        """The keys every episode must have: the committed ones, else those of the first staged chunk."""
        return self._keys or self._staged_keys

    def _append_columns(self, episode: str, cols: dict[str, np.ndarray]) -> None:
        n = next(iter(cols.values())).shape[0]
        spec = self._spec()
        if spec and set(cols) != set(spec):
            missing, extra = sorted(set(spec) - set(cols)), sorted(set(cols) - set(spec))
            raise DatasetError(
                f"episode {episode!r}: keys differ from the dataset's (missing {missing}, extra {extra})"
            )
        arrays = {k: self._array_for(episode, k, a) for k, a in cols.items()}
        for k, a in cols.items():
            arr = arrays[k]
            if arr.shape[0] != self._n:
                arr.resize((self._n, *arr.shape[1:]))
            arr.append(a, axis=0)
        if not spec:
            self._staged_keys = {k: _key_spec(k, a) for k, a in cols.items()}
        self._n += n

    def _finish_episode(self, app: EpisodeAppender) -> None:
        self._current = None
        if app.n == 0:
            raise DatasetError(f"episode {app.meta.name!r}: has no steps")
        ts = self.root["data/timestamp_ns"][self._current_start : self._n]
        if ts.shape[0] > 1:
            dt = float(np.median(np.diff(ts))) * 1e-9
            rate = 1.0 / dt
            if abs(rate - self.step_rate_hz) > STEP_RATE_TOLERANCE * self.step_rate_hz:
                self._drop_current()
                raise DatasetError(
                    f"episode {app.meta.name!r}, key 'timestamps_ns': median step rate {rate:.3f} Hz, the dataset "
                    f"stores {self.step_rate_hz} Hz"
                )
        meta = app.meta.model_dump(mode="json")
        if not meta["code_version"]:
            meta["code_version"] = code_version()
        self._staged.append((meta, self._n))
        self._names.add(app.meta.name)

    def _drop_current(self) -> None:
        self._n = self._current_start
        if not self._staged and not self._keys:
            self._staged_keys = {}
        self._truncate_staged()

    def _discard_episode(self, app: EpisodeAppender) -> None:
        self._current = None
        self._drop_current()

    def _truncate_staged(self) -> None:
        data = self.root["data"]
        for key in list(data.array_keys()):
            arr = data[key]
            if arr.shape[0] > self._n:
                arr.resize((self._n, *arr.shape[1:]))

    # ------------------------------------------------------------------------------------------ commit

    def commit(self) -> None:
        """Make every closed episode visible (atomically); an open episode stays staged."""
        if self._current is not None:
            raise DatasetError(f"episode {self._current.meta.name!r} is still open; close it before commit()")
        if not self._staged:
            if self._stage is not None and not self.path.exists():
                self._write_zip()
            return
        end = self._staged[-1][1]
        keys = self._spec()
        for meta, e in self._staged:
            self._episodes.append(meta)
            self._ends.append(e)
        meta_group = self.root["meta"]
        ends = np.asarray(self._ends, dtype=np.int64)
        if "episode_ends" in meta_group:
            arr = meta_group["episode_ends"]
            arr.resize(ends.shape)
            arr[:] = ends
        else:
            meta_group.array("episode_ends", ends, chunks=(max(1, ends.shape[0]),), compressor=None)
        self._truncate_staged()
        attrs = dict(self._attrs)
        attrs.update(n_episodes=len(self._ends), n_steps=int(end), keys=keys, episodes=self._episodes)
        self.root.attrs.put(attrs)  # the commit point (directory store: one atomic file replace)
        self._attrs = attrs
        self._keys = dict(keys)
        self._committed_steps = int(end)
        self._staged = []
        if self._stage is not None:
            self._write_zip()

    def _write_zip(self) -> None:
        tmp = self.path.parent / f".{self.path.name}.tmp-{uuid.uuid4().hex[:8]}"
        try:
            with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_STORED, allowZip64=True) as zf:
                assert self._stage is not None
                for f in sorted(self._stage.rglob("*")):
                    if f.is_file():
                        zf.write(f, f.relative_to(self._stage).as_posix())
            with open(tmp, "rb") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, self.path)
        finally:
            tmp.unlink(missing_ok=True)

    def abort(self) -> None:
        """Drop everything staged since the last commit."""
        self._current = None
        self._staged = []
        self._staged_keys = {}
        self._n = self._committed_steps
        self._truncate(self._committed_steps)

    def close(self) -> None:
        if self._stage is not None:
            shutil.rmtree(self._stage, ignore_errors=True)
        self._lock.release()

    def __enter__(self) -> DatasetWriter:
        return self

    def __exit__(self, exc_type: object, *_: object) -> None:
        try:
            if exc_type is None:
                self.commit()
            else:
                self.abort()
        finally:
            self.close()

    @property
    def n_episodes(self) -> int:
        return len(self._ends)


# --------------------------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class EpisodeInfo:
    index: int
    start: int
    end: int
    meta: EpisodeMeta

    def __len__(self) -> int:
        return self.end - self.start


class Dataset:
    """A read-only dataset (this layout or the authors'); validated on open.

    ``low_dim`` holds every low-dim field as ``Steps`` arrays over all N steps (poses as 4x4); frames are read
    per step with ``frames(key, index)``. ``steps(i0, i1)`` / ``episode(e)`` load whole ranges (small data,
    tests, tools).
    """

    def __init__(self, path: str | Path, *, authors_step_rate_hz: float = 60.0) -> None:
        from hommi.data.layouts import open_layout

        self.path = Path(path)
        self._pid = -1
        self._root: zarr.Group | None = None
        self.layout = open_layout(self.path, self._open_root(), authors_step_rate_hz=authors_step_rate_hz)
        self.step_rate_hz = self.layout.step_rate_hz
        self.episode_ends = self.layout.episode_ends
        self.episodes = [
            EpisodeInfo(i, int(s), int(e), m)
            for i, (s, e, m) in enumerate(
                zip(np.r_[0, self.episode_ends[:-1]], self.episode_ends, self.layout.episode_meta, strict=True)
            )
        ]
        self.low_dim: Steps = self.layout.low_dim

    # ------------------------------------------------------------------------------------------ store

    def _open_root(self) -> zarr.Group:
        """The zarr root of this process (re-opened after a fork: a zip handle must not be shared)."""
        if self._root is not None and self._pid == os.getpid():
            return self._root
        if not self.path.exists():
            raise DatasetError(f"dataset {str(self.path)!r} does not exist")
        try:
            store: Any = (
                zarr.ZipStore(str(self.path), mode="r") if is_zip(self.path) else zarr.DirectoryStore(str(self.path))
            )
            root = zarr.open_group(store=store, mode="r")
        except (zipfile.BadZipFile, OSError, ValueError, KeyError) as e:
            raise DatasetError(
                f"dataset {str(self.path)!r} cannot be opened (truncated or not a zarr store): {e}"
            ) from e
        except zarr.errors.GroupNotFoundError as e:  # type: ignore[attr-defined]
            raise DatasetError(f"dataset {str(self.path)!r} has no zarr root group") from e
        self._root, self._pid = root, os.getpid()
        return root

    def __getstate__(self) -> dict[str, Any]:  # worker processes (spawn) re-open the store themselves
        state = dict(self.__dict__)
        state["_root"], state["_pid"] = None, -1
        return state

    # ------------------------------------------------------------------------------------------ access

    def __len__(self) -> int:
        return int(self.episode_ends[-1]) if len(self.episode_ends) else 0

    @property
    def n_episodes(self) -> int:
        return len(self.episodes)

    @property
    def cameras(self) -> tuple[str, ...]:
        return tuple(self.layout.rgb_keys)

    @property
    def pointmap_cameras(self) -> tuple[str, ...]:
        return tuple(self.layout.pointmap_keys)

    def frame_shape(self, kind: Literal["rgb", "pointmap"], camera: str) -> tuple[int, ...]:
        return tuple(self._array(kind, camera).shape[1:])

    def episode_of(self, index: int) -> EpisodeInfo:
        return self.episodes[int(np.searchsorted(self.episode_ends, index, side="right"))]

    def _array(self, kind: Literal["rgb", "pointmap"], camera: str) -> zarr.Array:
        keys = self.layout.rgb_keys if kind == "rgb" else self.layout.pointmap_keys
        if camera not in keys:
            raise DatasetError(f"dataset {str(self.path)!r} has no {kind} for camera {camera!r}; has {sorted(keys)}")
        return self._open_root()["data"][keys[camera]]

    def frame(self, kind: Literal["rgb", "pointmap"], camera: str, index: int) -> np.ndarray:
        """One decoded frame (H, W, 3): uint8 RGB, or float32 pointmap (camera frame)."""
        arr = self._array(kind, camera)
        try:
            out = _read_row(arr, int(index))
        except DatasetError as e:
            ep = self.episode_of(index)
            raise DatasetError(f"episode {ep.meta.name!r}, key {arr.path!r}, step {index - ep.start}: {e}") from None
        return out if kind == "rgb" else out.astype(np.float32)

    def frames(self, kind: Literal["rgb", "pointmap"], camera: str, indices: Sequence[int]) -> np.ndarray:
        return np.stack([self.frame(kind, camera, i) for i in indices])

    def steps(self, i0: int, i1: int, *, cameras: Sequence[str] | None = None) -> Steps:
        """Steps [i0, i1) with their frames (``cameras``: RGB cameras to load; None = all)."""
        idx = range(i0, i1)
        ld = self.low_dim
        cams = self.cameras if cameras is None else tuple(cameras)
        return Steps(
            timestamps_ns=ld.timestamps_ns[i0:i1].copy(),
            T_left=ld.T_left[i0:i1].copy(),
            T_right=ld.T_right[i0:i1].copy(),
            T_head_camera=ld.T_head_camera[i0:i1].copy(),
            widths=ld.widths[i0:i1].copy(),
            look_at=None if ld.look_at is None else ld.look_at[i0:i1].copy(),
            T_head=None if ld.T_head is None else ld.T_head[i0:i1].copy(),
            rgb={c: self.frames("rgb", c, idx) for c in cams},
            pointmaps={c: self.frames("pointmap", c, idx) for c in self.pointmap_cameras},
        )

    def episode(self, e: int) -> Episode:
        info = self.episodes[e]
        return Episode(meta=info.meta, steps=self.steps(info.start, info.end))

    def iter_episodes(self) -> Iterator[Episode]:
        for e in range(self.n_episodes):
            yield self.episode(e)

    def validate_frames(self) -> None:
        """Decode every frame of every camera (slow; ``Dataset(...)`` already checks everything else)."""
        for cams, kind in ((self.cameras, "rgb"), (self.pointmap_cameras, "pointmap")):
            for cam in cams:
                for i in range(len(self)):
                    f = self.frame(kind, cam, i)  # type: ignore[arg-type]
                    if kind == "pointmap" and not np.isfinite(f).all():
                        ep = self.episode_of(i)
                        raise DatasetError(
                            f"episode {ep.meta.name!r}, key 'pointmap/{cam}', step {i - ep.start}: NaN or inf"
                        )


def _read_row(arr: zarr.Array, i: int) -> np.ndarray:
    """Row ``i`` of a (N, ...) array chunked (1, ...): the chunk is read and decoded directly (10x less
    overhead than zarr's indexing), and a missing chunk is an error (zarr would return the fill value)."""
    if not 0 <= i < arr.shape[0]:
        raise DatasetError(f"row {i} outside [0, {arr.shape[0]})")
    if arr.chunks[0] != 1 or arr.chunks[1:] != arr.shape[1:] or arr.filters:
        return np.asarray(arr[i])
    key = f"{arr.path}/{i}" + ".0" * (arr.ndim - 1)
    try:
        raw = arr.chunk_store[key]
    except KeyError:
        raise DatasetError("the chunk is missing (truncated write or damaged store)") from None
    except (zipfile.BadZipFile, OSError, zlib_error()) as e:
        raise DatasetError(f"cannot read the chunk: {e}") from None
    try:
        dec = arr.compressor.decode(raw) if arr.compressor is not None else raw
        out = np.frombuffer(dec, dtype=arr.dtype) if not isinstance(dec, np.ndarray) else dec
        return out.reshape(arr.shape[1:]).astype(arr.dtype, copy=False)
    except Exception as e:  # codecs raise their own error types (imagecodecs.JpegError, RuntimeError, ...)
        raise DatasetError(f"cannot decode the chunk ({type(e).__name__}: {e})") from None


def zlib_error() -> type[Exception]:
    import zlib

    return zlib.error


def read_json_attrs(path: str | Path) -> dict[str, Any]:
    """The root attributes of a dataset, without validating it (tools)."""
    ds_path = Path(path)
    if is_zip(ds_path):
        with zipfile.ZipFile(ds_path) as zf:
            return json.loads(zf.read(".zattrs"))
    return json.loads((ds_path / ".zattrs").read_text())


__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "LOWDIM",
    "POINTMAP_CODEC",
    "Dataset",
    "DatasetWriter",
    "EpisodeAppender",
    "EpisodeInfo",
    "ImageCodec",
    "read_json_attrs",
    "steps_to_columns",
]
