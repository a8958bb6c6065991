"""The on-disk dataset: a zarr (format 2) replay buffer in the UMI / HoMMI layout, written atomically.

Layout, format version 2 (``DatasetWriter``; a directory ``*.zarr`` or a single file ``*.zarr.zip``)::

    .zattrs                 {"format": "hommi-replay-buffer", "format_version": 2, "step_rate_hz": 60.0,
                             "n_rows": R, "frame_rows": {"rgb_head": F, ...}, "keys": {...},
                             "n_episodes": E, "episodes": [EpisodeMeta...], "ranges": [[start, end], ...],
                             "pointmap_codec": {"id": "blosc", "cname": "zstd", "clevel": 2, ...}}
    data/timestamp_ns       (R,)        int64
    data/tcp_left_pose7     (R, 7)      float64  x y z qw qx qy qz (``common.geometry`` pose7), robot TCP axes
    data/tcp_right_pose7    (R, 7)      float64
    data/head_camera_pose7  (R, 7)      float64  head camera optical frame
    data/head_pose7         (R, 7)      float64  optional: the head link (``Steps.T_head``)
    data/gripper_widths     (R, 2)      float64  [left, right] (m)
    data/look_at            (R, 3)      float64  optional: world frame (m)
    data/rgb_<camera>       (F,H,W,3)   uint8    stored frames, chunks (1,H,W,3), JPEG (``imagecodecs_jpeg``)
    data/pointmap_head      (F,h,w,3)   float16  chunks (1,h,w,3), Blosc zstd (its level) bitshuffle, camera frame
    index/<frame key>       (R,)        int64    row of ``data/<frame key>`` shown at each step

Episode ``e`` is the step rows ``ranges[e]``; its frames are ``data/<key>[index/<key>[start:end]]``. Rows and
frames are only ever appended: replacing an episode appends the new one and points its list entry (same name,
same position) at the new rows; deleting one drops its entry. The rows they leave behind are unreferenced
("dead": ``Dataset.n_rows - len(Dataset)``) until the dataset is copied into a new one. The
frame index is the authors' ``upsample_index`` made general: a 20 Hz camera in a 60 Hz robot run stores each
frame once and its index repeats it over three steps (the sampler and the loader see 60 Hz steps either way).
Format version 1 (the first writers: ``n_steps``, ``meta/episode_ends``, one frame per step, no index) is read
as contiguous ranges with the identity index; appending to it writes version 2.

**Commit point.** The root ``.zattrs`` (one file, replaced atomically by zarr's DirectoryStore) is the only
record of what is committed: the row and frame counts, the keys, the episodes and their ranges; so an append,
a replace and a delete become visible together, or not at all. Arrays may be
longer than their committed counts while a writer is appending or after it died; readers only ever see the
committed rows, and the next writer truncates the rest. A ``.zarr.zip`` is staged in a directory beside it
and replaces the old file with ``os.replace`` at ``commit()``. So an interrupted or failed write leaves the
dataset as it was. One writer at a time (``<path>.lock``, ``fcntl.flock``).

**Step rate.** A dataset has one step rate (``step_rate_hz``; human demos and robot runs 60 Hz). The loader
derives its stride from it (``stride = step_rate_hz / policy rate``, an integer). Each episode's median step
interval must match it within 5 %.

**Image codec.** JPEG q95 by default (``frame_codec.ImageCodec``): ~0.2 ms to encode a 224^2 frame against
~15 ms for the authors' JPEG-XL q99 (notes-data.md section 9), which is what keeps the ingest near the
video-decode rate; JPEG also decodes ~5x faster in the loader. JPEG-XL (lossy, ``numthreads=1``) is available
for writing and is always readable (the authors' files).

**Pointmap codec.** Blosc zstd bitshuffle at one level per dataset, recorded in the root attribute
``pointmap_codec`` when the dataset is created (``DatasetWriter(pointmap_codec=...)``; default
``frame_codec.POINTMAP_CLEVEL``). A dataset written before the attribute existed stores zstd-5 (its pointmap
arrays say so; the attribute is added at its next commit). A writer that names no codec uses the dataset's;
one that names another fails on open (one zarr array has one codec; mixing levels would need a copy into a
new dataset). Reading never depends on it: each array's metadata names its codec.

**zarr 2.18** (not 3): the authors' format, and measured here 1.5-2.4x faster random frame reads (224^2 JPEG
0.46 vs 1.1 ms, 512^2 f16 Blosc 1.6 vs 2.9 ms, low-dim row 0.04 vs 0.22 ms); zarr 3 reads and writes the same
v2 files (round trip tested), so a later move is a reader change.

``Dataset`` reads both this layout and the authors' ``dataset.zarr.zip`` (``hommi.data.layouts``), validates
keys, shapes, dtypes, finiteness and the frame index on open (naming the episode and key), keeps the low-dim
arrays and the index in memory and reads frames lazily; it opens its store once per process, so forked loader
workers never share a zip handle (the ``Bad CRC-32`` trap).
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

from common.code_version import code_version
from common.geometry import T_to_pose7
from hommi.data.episode import DatasetError, Episode, EpisodeMeta, Steps, check_steps
from hommi.data.frame_codec import (
    POINTMAP_CODEC,
    EncodedFrames,
    FrameCodecError,
    ImageCodec,
    decode_chunk,
    encode_frames,
)

FORMAT = "hommi-replay-buffer"
FORMAT_VERSION = 2
READABLE_VERSIONS = (1, 2)
STEP_RATE_TOLERANCE = 0.05
LOWDIM_CHUNK_BYTES = 1 << 20
INDEX_GROUP = "index"
POINTMAP_CODEC_ATTR = "pointmap_codec"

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


def is_zip(path: str | Path) -> bool:
    return str(path).endswith(".zip")


def is_frame_key(key: str) -> bool:
    return key.startswith((RGB_PREFIX, POINTMAP_PREFIX))


def frame_key(steps_key: str) -> str:
    """``Steps.frame_index`` key ('rgb/head', 'pointmap/head') -> on-disk key ('rgb_head', 'pointmap_head')."""
    kind, cam = steps_key.split("/", 1)
    return (RGB_PREFIX if kind == "rgb" else POINTMAP_PREFIX) + cam


# --------------------------------------------------------------------------------------------- writing


def _pose7(T: np.ndarray) -> np.ndarray:
    return np.asarray(T_to_pose7(np.asarray(T, dtype=np.float64)), dtype=np.float64)


Column = np.ndarray | EncodedFrames


def steps_to_columns(s: Steps) -> tuple[dict[str, Column], dict[str, np.ndarray]]:
    """(the on-disk arrays of ``s``: key -> array, N rows for low-dim keys and one row per given frame;
    the given frame indices: frame key -> (N,) episode-local frame numbers)."""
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
        cols[RGB_PREFIX + cam] = img if isinstance(img, EncodedFrames) else np.asarray(img, dtype=np.uint8)
    for cam, pm in s.pointmaps.items():
        cols[POINTMAP_PREFIX + cam] = pm if isinstance(pm, EncodedFrames) else np.asarray(pm, dtype=np.float16)
    index = {frame_key(k): np.asarray(v, dtype=np.int64) for k, v in s.frame_index.items()}
    return cols, index


def _tail(a: Column) -> tuple[tuple[int, ...], np.dtype]:
    """(shape of one row / frame, dtype) of a column."""
    if isinstance(a, EncodedFrames):
        return tuple(a.frame_shape), np.dtype(a.dtype)
    return tuple(a.shape[1:]), a.dtype


def _rows(a: Column) -> int:
    return len(a) if isinstance(a, EncodedFrames) else int(a.shape[0])


def _key_spec(a: Column) -> dict[str, Any]:
    tail, dtype = _tail(a)
    return {"shape": list(tail), "dtype": str(dtype)}


@dataclass
class _Entry:
    """One episode of the list the next commit writes: its metadata (JSON) and step rows [start, end)."""

    meta: dict[str, Any]
    start: int
    end: int

    @property
    def name(self) -> str:
        return str(self.meta["name"])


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
    readers before ``DatasetWriter.commit()``. Use as a context manager: an exception discards the episode.

    A chunk's frames are one per step, or, for the keys in ``Steps.frame_index``, only the chunk's new frames
    (appended to the episode's frames of that key) with each step's episode-local frame number: a frame an
    earlier chunk stored can be shown again without storing it again."""

    def __init__(self, writer: DatasetWriter, meta: EpisodeMeta) -> None:
        self.writer = writer
        self.meta = meta
        self.n = 0
        self.frames: dict[str, int] = {}  # frame key -> frames stored for this episode so far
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
        cols, index = steps_to_columns(steps)
        self.writer._append_columns(self, cols, index)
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
    ``pointmap_codec``: the pointmaps' codec of a new dataset (default ``POINTMAP_CODEC``); an existing
    dataset keeps its own (``dataset_pointmap_codec``), and naming another is a ``DatasetError``.
    Use as a context manager: ``commit()`` on a clean exit, ``abort()`` on an exception.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        step_rate_hz: float | None = None,
        image_codec: ImageCodec | None = None,
        pointmap_codec: numcodecs.abc.Codec | None = None,
        overwrite: bool = False,
        dataset_info: Mapping[str, Any] | None = None,
    ) -> None:
        self.path = Path(path)
        self.codec = image_codec or ImageCodec()
        self.pointmap_codec: numcodecs.abc.Codec = POINTMAP_CODEC
        self._lock = _Lock(Path(str(self.path) + ".lock"))
        self._lock.acquire()
        try:
            self._open(step_rate_hz, overwrite, dict(dataset_info or {}), pointmap_codec)
        except BaseException:
            self._lock.release()
            raise

    # ------------------------------------------------------------------------------------------ setup

    def _open(
        self, step_rate_hz: float | None, overwrite: bool, info: dict[str, Any], pointmap: numcodecs.abc.Codec | None
    ) -> None:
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
                attrs = read_json_attrs(self.path)
                if int(attrs.get("n_episodes", 0)):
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
                "n_rows": 0,
                "frame_rows": {},
                "keys": {},
                "n_episodes": 0,
                "episodes": [],
                "ranges": [],
                "info": info,
                POINTMAP_CODEC_ATTR: dict((pointmap or POINTMAP_CODEC).get_config()),
            }
            self.root.require_group("data")
            self.root.require_group("meta")
            self.root.attrs.put(attrs)
        elif attrs.get("format") != FORMAT or attrs.get("format_version") not in READABLE_VERSIONS:
            raise DatasetError(
                f"dataset {str(self.path)!r} has format {attrs.get('format')!r} v{attrs.get('format_version')!r}; "
                f"only {FORMAT!r} v{'/'.join(map(str, READABLE_VERSIONS))} can be appended to"
            )
        elif step_rate_hz is not None and abs(float(attrs["step_rate_hz"]) - float(step_rate_hz)) > 1e-9:
            raise DatasetError(
                f"dataset {str(self.path)!r} has step_rate_hz {attrs['step_rate_hz']}, writer asked for {step_rate_hz}"
            )
        self.root.require_group(INDEX_GROUP)
        self.pointmap_codec = self._pointmap_codec(attrs, pointmap)
        self.step_rate_hz = float(attrs["step_rate_hz"])
        self._keys: dict[str, dict[str, Any]] = dict(attrs["keys"])
        if attrs["format_version"] == 1:
            self._open_v1(attrs)
        else:
            self._committed_rows = int(attrs["n_rows"])
            self._committed_frames = {k: int(v) for k, v in attrs["frame_rows"].items()}
            self._committed = [
                _Entry(dict(m), int(a), int(b)) for m, (a, b) in zip(attrs["episodes"], attrs["ranges"], strict=True)
            ]
        self._attrs = attrs
        self._truncate(self._committed_rows, self._committed_frames)
        self._n = self._committed_rows  # step rows written (committed + staged)
        self._nf = dict(self._committed_frames)  # frame rows written per frame key
        self._live = list(self._committed)  # the episode list the next commit writes
        self._dirty = False
        self._staged_keys: dict[str, dict[str, Any]] = {}
        self._current: EpisodeAppender | None = None
        self._current_start = self._n
        self._current_frames = dict(self._nf)

    def _pointmap_codec(self, attrs: dict[str, Any], asked: numcodecs.abc.Codec | None) -> numcodecs.abc.Codec:
        """The dataset's pointmap codec (recorded in ``attrs`` for the next commit), ``asked`` when it has
        none yet; a ``DatasetError`` when ``asked`` differs from the dataset's."""
        have = stored_pointmap_codec(self.root, attrs)
        if have is None:
            codec = asked or POINTMAP_CODEC
        else:
            if asked is not None and dict(asked.get_config()) != have:
                raise DatasetError(
                    f"dataset {str(self.path)!r} stores its pointmaps as {describe_codec(have)}, the writer was asked "
                    f"for {describe_codec(asked.get_config())}: a dataset has one pointmap codec (append with its "
                    "own, or write a new dataset)"
                )
            codec = numcodecs.get_codec(dict(have))
        attrs[POINTMAP_CODEC_ATTR] = dict(codec.get_config())
        return codec

    def _open_v1(self, attrs: dict[str, Any]) -> None:
        """A version-1 dataset: contiguous episodes, one frame per step. Its index arrays (the identity) are
        written now, invisible to readers until a commit makes the dataset version 2."""
        n, n_ep = int(attrs["n_steps"]), int(attrs["n_episodes"])
        ends = [int(e) for e in self.root["meta/episode_ends"][:n_ep]] if "meta/episode_ends" in self.root else []
        starts = [0, *ends[:-1]]
        self._committed_rows = n
        self._committed_frames = {k: n for k in self._keys if is_frame_key(k)}
        self._committed = [
            _Entry(dict(m), a, b) for m, a, b in zip(attrs["episodes"][:n_ep], starts, ends, strict=True)
        ]
        index = self.root[INDEX_GROUP]
        for key in self._committed_frames:
            if key in index:
                del index[key]
            self._create_index(key, np.arange(n, dtype=np.int64))

    def _create_index(self, key: str, rows: np.ndarray) -> zarr.Array:
        chunk = max(1, LOWDIM_CHUNK_BYTES // 8)
        return self.root[INDEX_GROUP].array(key, rows, chunks=(chunk,), dtype=np.int64, compressor=None)

    def _truncate(self, rows: int, frames: Mapping[str, int]) -> None:
        """Drop what no commit refers to: arrays of uncommitted keys, rows past the committed counts."""
        for group in ("data", INDEX_GROUP):
            g = self.root[group]
            for key in list(g.array_keys()):
                arr = g[key]
                if key not in self._keys or (group == INDEX_GROUP and not is_frame_key(key)):
                    del g[key]  # created by a writer that never committed
                    continue
                want = frames[key] if group == "data" and is_frame_key(key) else rows
                if arr.shape[0] != want:
                    arr.resize((want, *arr.shape[1:]))

    # ------------------------------------------------------------------------------------------ episodes

    @property
    def episode_names(self) -> list[str]:
        """The episodes the next commit writes, in order."""
        return [e.name for e in self._live]

    def add_episode(self, episode: Episode, *, replace: bool = False) -> None:
        """Stage a whole in-memory episode (validated first); ``replace``: see ``open_episode``."""
        episode.validate()
        with self.open_episode(episode.meta, replace=replace) as app:
            app.append(episode.steps)

    def open_episode(self, meta: EpisodeMeta, *, replace: bool = False) -> EpisodeAppender:
        """Start streaming an episode (``append`` chunks of ``Steps``, then ``close``). ``replace=True``: the
        dataset has an episode of this name, which the new one replaces at ``commit()`` (same position in the
        episode list; the old rows become dead)."""
        if self._current is not None:
            raise DatasetError(f"episode {self._current.meta.name!r} is still open; close it first")
        have = meta.name in self.episode_names
        if have and not replace:
            raise DatasetError(
                f"episode {meta.name!r}: the dataset already has an episode of that name (replace=True replaces it)"
            )
        if replace and not have:
            raise DatasetError(f"episode {meta.name!r}: the dataset has no episode of that name to replace")
        self._current = EpisodeAppender(self, meta)
        self._current_start = self._n
        self._current_frames = dict(self._nf)
        return self._current

    def delete_episode(self, name: str) -> None:
        """Remove episode ``name`` at the next ``commit()`` (its rows become dead)."""
        if self._current is not None:
            raise DatasetError(f"episode {self._current.meta.name!r} is still open; close it first")
        names = self.episode_names
        if name not in names:
            raise DatasetError(f"episode {name!r}: the dataset has no episode of that name to delete")
        del self._live[names.index(name)]
        self._dirty = True

    def _spec(self) -> dict[str, dict[str, Any]]:
        """The keys every episode must have: the committed ones, else those of the first staged chunk."""
        return self._keys or self._staged_keys

    def _array_for(self, episode: str, key: str, a: Column) -> zarr.Array:
        data = self.root["data"]
        spec = _key_spec(a)
        want = self._spec().get(key)
        if want is not None and want != spec:
            raise DatasetError(
                f"episode {episode!r}, key {key!r}: shape {spec['shape']} {spec['dtype']}, the dataset stores "
                f"{want['shape']} {want['dtype']}"
            )
        if key in data:
            return data[key]
        tail, dtype = _tail(a)
        if key.startswith(RGB_PREFIX):
            chunks, comp = (1, *tail), self.codec.make()
        elif key.startswith(POINTMAP_PREFIX):
            chunks, comp = (1, *tail), self.pointmap_codec
        else:
            row = max(1, int(np.prod(tail, dtype=np.int64)) * dtype.itemsize)
            chunks, comp = (max(1, LOWDIM_CHUNK_BYTES // row), *tail), None
        rows = self._nf.get(key, 0) if is_frame_key(key) else self._n
        if is_frame_key(key):
            self._nf.setdefault(key, rows)
            self._current_frames.setdefault(key, rows)
            if key not in self.root[INDEX_GROUP]:
                self._create_index(key, np.zeros(self._n, dtype=np.int64))
        return data.create(key, shape=(rows, *tail), chunks=chunks, dtype=dtype, compressor=comp)

    def _encoded(self, episode: str, key: str, a: Column, arr: zarr.Array) -> EncodedFrames:
        """The frames as the chunks to store: arrays compressed here; frames compressed by the caller checked
        (the array's codec and settings, and the first frame decodes to the stored shape)."""
        kind = "rgb" if key.startswith(RGB_PREFIX) else "pointmap"
        try:
            if not isinstance(a, EncodedFrames):
                return encode_frames(a, kind, arr.compressor)
            want = arr.compressor.get_config()
            if dict(a.codec) != want:
                raise DatasetError(
                    f"episode {episode!r}, key {key!r}: frames encoded with {dict(a.codec)}, the dataset stores {want}"
                )
            if len(a):
                decode_chunk(arr.compressor, a.chunks[0], arr.shape[1:], arr.dtype)
            return a
        except FrameCodecError as e:
            raise DatasetError(f"episode {episode!r}, key {key!r}: {e}") from None

    def _append_columns(self, app: EpisodeAppender, cols: dict[str, Column], index: dict[str, np.ndarray]) -> None:
        episode = app.meta.name
        n = _rows(cols["timestamp_ns"])
        spec = self._spec()
        if spec and set(cols) != set(spec):
            missing, extra = sorted(set(spec) - set(cols)), sorted(set(cols) - set(spec))
            raise DatasetError(
                f"episode {episode!r}: keys differ from the dataset's (missing {missing}, extra {extra})"
            )
        # validate everything before writing anything
        arrays = {k: self._array_for(episode, k, a) for k, a in cols.items()}
        rows_of: dict[str, np.ndarray] = {}
        encoded: dict[str, EncodedFrames] = {}
        for k, a in cols.items():
            if not is_frame_key(k):
                continue
            before, m = app.frames.get(k, 0), _rows(a)
            local = index.get(k)
            if local is None:
                local = before + np.arange(n, dtype=np.int64)
            elif local.size and (local.min() < 0 or local.max() >= before + m):
                raise DatasetError(
                    f"episode {episode!r}, key {k!r}: frame index values in [{int(local.min())}, {int(local.max())}], "
                    f"the episode has {before + m} frames so far"
                )
            rows_of[k] = self._current_frames[k] + local
            encoded[k] = self._encoded(episode, k, a, arrays[k])
        for k, a in cols.items():
            arr = arrays[k]
            if is_frame_key(k):
                base, enc = self._nf[k], encoded[k]
                if arr.shape[0] != base:
                    arr.resize((base, *arr.shape[1:]))
                for j, raw in enumerate(enc.chunks):  # the chunk (1, H, W, 3) of row base + j
                    self.store[f"{arr.path}/{base + j}{'.0' * (arr.ndim - 1)}"] = raw
                arr.resize((base + len(enc), *arr.shape[1:]))
                self._nf[k] += len(enc)
                app.frames[k] = app.frames.get(k, 0) + len(enc)
                idx = self.root[INDEX_GROUP][k]
                if idx.shape[0] != self._n:
                    idx.resize((self._n,))
                idx.append(rows_of[k])
            else:
                if arr.shape[0] != self._n:
                    arr.resize((self._n, *arr.shape[1:]))
                arr.append(a, axis=0)
        if not spec:
            self._staged_keys = {k: _key_spec(a) for k, a in cols.items()}
        self._n += n

    def _finish_episode(self, app: EpisodeAppender) -> None:
        self._current = None
        if app.n == 0:
            self._drop_current()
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
        entry = _Entry(meta, self._current_start, self._n)
        names = self.episode_names
        if app.meta.name in names:  # opened with replace=True
            self._live[names.index(app.meta.name)] = entry
        else:
            self._live.append(entry)
        self._dirty = True

    def _drop_current(self) -> None:
        self._n = self._current_start
        self._nf = dict(self._current_frames)
        if not self._keys and not self._live:
            self._staged_keys = {}
            self._nf = {}
        self._truncate_staged()

    def _discard_episode(self, app: EpisodeAppender) -> None:
        self._current = None
        self._drop_current()

    def _truncate_staged(self) -> None:
        """Cut every array back to what has been written (committed + closed episodes)."""
        keys = self._keys or self._staged_keys
        for group in ("data", INDEX_GROUP):
            g = self.root[group]
            for key in list(g.array_keys()):
                if key not in keys:
                    del g[key]
                    continue
                arr = g[key]
                want = self._nf.get(key, 0) if group == "data" and is_frame_key(key) else self._n
                if arr.shape[0] > want:
                    arr.resize((want, *arr.shape[1:]))

    # ------------------------------------------------------------------------------------------ commit

    def commit(self) -> None:
        """Make every closed episode visible (atomically); an open episode stays staged."""
        if self._current is not None:
            raise DatasetError(f"episode {self._current.meta.name!r} is still open; close it before commit()")
        if not self._dirty:
            if self._stage is not None and not self.path.exists():
                self._write_zip()
            return
        keys = dict(self._spec())
        self._truncate_staged()
        attrs = {k: v for k, v in self._attrs.items() if k not in ("n_steps",)}
        attrs.update(
            format_version=FORMAT_VERSION,
            n_rows=int(self._n),
            frame_rows={k: int(self._nf[k]) for k in keys if is_frame_key(k)},
            keys=keys,
            n_episodes=len(self._live),
            episodes=[e.meta for e in self._live],
            ranges=[[e.start, e.end] for e in self._live],
        )
        self.root.attrs.put(attrs)  # the commit point (directory store: one atomic file replace)
        if "episode_ends" in self.root["meta"]:
            del self.root["meta/episode_ends"]  # version 1's episode list, superseded by the ranges above
        self._attrs = attrs
        self._keys = keys
        self._committed_rows = self._n
        self._committed_frames = dict(attrs["frame_rows"])
        self._committed = list(self._live)
        self._dirty = False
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
        self._live = list(self._committed)
        self._dirty = False
        self._staged_keys = {}
        self._n = self._committed_rows
        self._nf = dict(self._committed_frames)
        self._truncate(self._committed_rows, self._committed_frames)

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
        return len(self._live)

    @property
    def dead_rows(self) -> int:
        """Step rows written (committed or staged) that no episode of the list refers to."""
        return self._n - sum(e.end - e.start for e in self._live)


# --------------------------------------------------------------------------------------------- reading


@dataclass(frozen=True)
class EpisodeInfo:
    index: int
    start: int  # first step row
    end: int  # one past the last step row
    meta: EpisodeMeta

    def __len__(self) -> int:
        return self.end - self.start


class Dataset:
    """A read-only dataset (this layout or the authors'); validated on open.

    ``low_dim`` holds every low-dim field as ``Steps`` arrays over all step rows (poses as 4x4); episode ``e``
    is the rows ``episodes[e].start .. end``. Frames are read per step row with ``frame(kind, camera, row)``
    (through the frame index). ``steps(i0, i1)`` / ``episode(e)`` load whole ranges (small data, tests, tools).
    """

    def __init__(self, path: str | Path, *, authors_step_rate_hz: float = 60.0) -> None:
        from hommi.data.layouts import open_layout

        self.path = Path(path)
        self._pid = -1
        self._root: zarr.Group | None = None
        self.layout = open_layout(self.path, self._open_root(), authors_step_rate_hz=authors_step_rate_hz)
        self.step_rate_hz = self.layout.step_rate_hz
        lay = self.layout
        self.episodes = [
            EpisodeInfo(i, int(s), int(e), m)
            for i, (s, e, m) in enumerate(zip(lay.episode_starts, lay.episode_ends, lay.episode_meta, strict=True))
        ]
        self._by_start = np.argsort(lay.episode_starts, kind="stable")
        self._starts_sorted = lay.episode_starts[self._by_start]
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
        """Steps in episodes (the rows of deleted or replaced episodes do not count)."""
        return int(sum(len(e) for e in self.episodes))

    @property
    def n_rows(self) -> int:
        """Step rows stored (``len(self)`` plus the rows of deleted or replaced episodes)."""
        return self.layout.n_rows

    @property
    def dead_rows(self) -> int:
        """Step rows of deleted or replaced episodes (space a copy into a new dataset would reclaim)."""
        return self.n_rows - len(self)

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

    def n_frames(self, kind: Literal["rgb", "pointmap"], camera: str) -> int:
        """Distinct frames the episodes show (a 20 Hz camera in a 60 Hz episode: a third of its steps)."""
        index = self.layout.frame_index.get(self._key(kind, camera))
        if index is None:
            return len(self)
        return int(sum(np.unique(index[e.start : e.end]).size for e in self.episodes))

    def episode_of(self, row: int) -> EpisodeInfo:
        """The episode holding step row ``row``."""
        k = int(np.searchsorted(self._starts_sorted, row, side="right")) - 1
        if k >= 0:
            ep = self.episodes[int(self._by_start[k])]
            if ep.start <= row < ep.end:
                return ep
        raise DatasetError(f"dataset {str(self.path)!r}: step row {row} belongs to no episode")

    def _key(self, kind: Literal["rgb", "pointmap"], camera: str) -> str:
        keys = self.layout.rgb_keys if kind == "rgb" else self.layout.pointmap_keys
        if camera not in keys:
            raise DatasetError(f"dataset {str(self.path)!r} has no {kind} for camera {camera!r}; has {sorted(keys)}")
        return keys[camera]

    def _array(self, kind: Literal["rgb", "pointmap"], camera: str) -> zarr.Array:
        return self._open_root()["data"][self._key(kind, camera)]

    def frame_row(self, kind: Literal["rgb", "pointmap"], camera: str, row: int) -> int:
        """The stored frame shown at step row ``row``."""
        index = self.layout.frame_index.get(self._key(kind, camera))
        return int(row) if index is None else int(index[row])

    def frame(self, kind: Literal["rgb", "pointmap"], camera: str, row: int) -> np.ndarray:
        """The decoded frame (H, W, 3) at step row ``row``: uint8 RGB, or float32 pointmap (camera frame)."""
        arr = self._array(kind, camera)
        try:
            out = _read_row(arr, self.frame_row(kind, camera, row))
        except DatasetError as e:
            ep = self.episode_of(row)
            raise DatasetError(f"episode {ep.meta.name!r}, key {arr.path!r}, step {row - ep.start}: {e}") from None
        return out if kind == "rgb" else out.astype(np.float32)

    def frames(self, kind: Literal["rgb", "pointmap"], camera: str, rows: Sequence[int]) -> np.ndarray:
        return np.stack([self.frame(kind, camera, i) for i in rows])

    def steps(self, i0: int, i1: int, *, cameras: Sequence[str] | None = None) -> Steps:
        """Step rows [i0, i1) with their frames, one per step (``cameras``: RGB cameras to load; None = all)."""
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
        """Decode every stored frame an episode shows (slow; ``Dataset(...)`` already checks everything else)."""
        for cams, kind in ((self.cameras, "rgb"), (self.pointmap_cameras, "pointmap")):
            for cam in cams:
                for ep in self.episodes:
                    seen: set[int] = set()
                    for i in range(ep.start, ep.end):
                        r = self.frame_row(kind, cam, i)  # type: ignore[arg-type]
                        if r in seen:
                            continue
                        seen.add(r)
                        f = self.frame(kind, cam, i)  # type: ignore[arg-type]
                        if kind == "pointmap" and not np.isfinite(f).all():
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
        return decode_chunk(arr.compressor, raw, arr.shape[1:], arr.dtype)
    except FrameCodecError as e:
        raise DatasetError(str(e)) from None


def zlib_error() -> type[Exception]:
    import zlib

    return zlib.error


def describe_codec(config: Mapping[str, Any]) -> str:
    """'Blosc zstd-5 (bitshuffle)' for a Blosc config, else the config."""
    if config.get("id") == "blosc":
        shuffle = {0: "no shuffle", 1: "shuffle", 2: "bitshuffle"}.get(int(config.get("shuffle", 0)), "?")
        return f"Blosc {config.get('cname')}-{config.get('clevel')} ({shuffle})"
    return json.dumps(dict(config), sort_keys=True)


def stored_pointmap_codec(root: zarr.Group, attrs: Mapping[str, Any]) -> dict[str, Any] | None:
    """The codec config a dataset's pointmaps are stored with: its ``pointmap_codec`` attribute, else (a
    dataset written before the attribute) the committed pointmap arrays' codec (the writers of then: zstd-5);
    None when it has neither (no pointmaps yet: the next writer chooses)."""
    if POINTMAP_CODEC_ATTR in attrs:
        return dict(attrs[POINTMAP_CODEC_ATTR])
    found: dict[str, dict[str, Any]] = {}
    data = root.get("data", None)
    for key in attrs.get("keys", {}):
        if key.startswith(POINTMAP_PREFIX) and data is not None and key in data:
            comp = data[key].compressor
            found[key] = dict(comp.get_config()) if comp is not None else {"id": None}
    if len({json.dumps(v, sort_keys=True) for v in found.values()}) > 1:
        raise DatasetError(f"the pointmap arrays use different codecs: {found}")
    return next(iter(found.values()), None)


def dataset_frame_codecs(path: str | Path, prefix: str) -> dict[str, dict[str, Any]]:
    """key -> codec config of the dataset's committed frame arrays whose key starts with ``prefix`` (e.g.
    ``RGB_PREFIX``), read-only; {} when there is no dataset yet. What a writer appending frames to those keys
    stores them with, whatever it was asked for: a caller checks its own codec against it before any work."""
    ds_path = Path(path)
    if not ds_path.exists():
        return {}
    store: Any = zarr.ZipStore(str(ds_path), mode="r") if is_zip(ds_path) else zarr.DirectoryStore(str(ds_path))
    try:
        root = zarr.open_group(store=store, mode="r")
        data = root.get("data", None)
        out: dict[str, dict[str, Any]] = {}
        for key in dict(root.attrs.asdict()).get("keys", {}):
            if key.startswith(prefix) and data is not None and key in data:
                comp = data[key].compressor
                out[key] = dict(comp.get_config()) if comp is not None else {"id": None}
        return out
    except zarr.errors.GroupNotFoundError:  # type: ignore[attr-defined]
        return {}
    finally:
        store.close()


def dataset_pointmap_codec(path: str | Path) -> dict[str, Any] | None:
    """``stored_pointmap_codec`` of the dataset at ``path`` (None when there is none yet), read-only, without
    validating it: what a writer appending to it will use."""
    ds_path = Path(path)
    if not ds_path.exists():
        return None
    store: Any = zarr.ZipStore(str(ds_path), mode="r") if is_zip(ds_path) else zarr.DirectoryStore(str(ds_path))
    try:
        root = zarr.open_group(store=store, mode="r")
        return stored_pointmap_codec(root, dict(root.attrs.asdict()))
    except zarr.errors.GroupNotFoundError:  # type: ignore[attr-defined]
        return None
    finally:
        store.close()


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
    "INDEX_GROUP",
    "LOWDIM",
    "POINTMAP_CODEC_ATTR",
    "Dataset",
    "DatasetWriter",
    "EpisodeAppender",
    "EpisodeInfo",
    "dataset_frame_codecs",
    "dataset_pointmap_codec",
    "describe_codec",
    "frame_key",
    "is_frame_key",
    "read_json_attrs",
    "steps_to_columns",
    "stored_pointmap_codec",
]
