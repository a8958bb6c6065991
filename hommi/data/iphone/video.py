"""Reading the phones' H.264 / QuickTime videos with PyAV: a demux-only probe (frame count and presentation times,
no decoding) and a decoder that resizes in libswscale (``to_ndarray(width=, height=, interpolation='AREA')``,
~2x cheaper than decoding at full size and resizing with OpenCV, notes-data.md section 9).

Any container or stream problem (missing moov atom, truncated mdat, no video stream, a decode error) becomes an
``InputError`` naming the file.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np

from hommi.data.input_error import InputError

#: libswscale threads per conversion (``to_ndarray(threads=)``). PyAV's default 0 means automatic: a thread
#: pool per converting thread, as many threads as CPUs, whose hand-offs cost CPU on a machine whose cores the
#: pool's workers already fill (a 1920x1440 H.264 video, 240 frames, 1 decoder thread, alternated runs on the
#: shared 2-core VM: decode + AREA resize + pad + JPEG 5.60-6.91 CPU-s with 0 vs 5.39-5.95 with 1, 1-15 % less,
#: the same bytes). One thread: the pool's workers, not swscale, use the cores.
SCALE_THREADS = 1

#: Options for reopening a probed video (``decoded_range``). Opening an H.264 stream runs FFmpeg's
#: ``avformat_find_stream_info``, which decodes its first 7 frames, single-threaded, to guess the decoder's
#: reorder depth (``has_b_frames``): ~110 CPU-ms for 1920x1440, at every open, i.e. every pool task. With
#: ``skip_frame=nonkey`` (an option of that probing decoder only; the caller's decoder is a fresh context) it
#: decodes nothing (~1 ms), and the depth ``probe`` measured is set on the decoder instead
#: (``VideoInfo.reorder_depth``): what the probing would have handed it, so the frames are the same.
REOPEN_OPTIONS = {"skip_frame": "nonkey"}


@dataclass(frozen=True)
class VideoInfo:
    path: str
    width: int
    height: int
    codec: str
    container: str
    #: presentation times of every frame in presentation order (s, the stream's own clock)
    pts_s: np.ndarray
    #: the same in stream ticks, and the ticks of the keyframes (seek points)
    pts: np.ndarray
    key_pts: np.ndarray
    time_base: float
    #: the decoder's reorder depth FFmpeg's stream probing found (``has_b_frames``; ``REOPEN_OPTIONS``)
    reorder_depth: int = 0

    @property
    def n_frames(self) -> int:
        return int(self.pts_s.shape[0])


def probe(path: str | Path) -> VideoInfo:
    """Demux every packet (no decoding): the frame count and presentation times; and the reorder depth FFmpeg's
    probing decode at the open found (the one open per video that pays it: ``REOPEN_OPTIONS``)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "video file is missing")
    try:
        with av.open(str(path)) as c:
            if not c.streams.video:
                raise InputError(path, "has no video stream")
            s = c.streams.video[0]
            tb = float(s.time_base) if s.time_base is not None else None
            pts: list[int] = []
            keys: list[int] = []
            for p in c.demux(s):
                if p.size == 0:  # flush packet
                    continue
                if p.pts is None:
                    raise InputError(path, f"packet {len(pts)} has no presentation time")
                pts.append(int(p.pts))
                if p.is_keyframe:
                    keys.append(int(p.pts))
            ticks = np.sort(np.asarray(pts, dtype=np.int64))
            info = VideoInfo(
                str(path),
                int(s.codec_context.width),
                int(s.codec_context.height),
                str(s.codec_context.name),
                str(c.format.name),
                ticks.astype(np.float64) * (tb or 0.0),
                ticks,
                np.sort(np.asarray(keys, dtype=np.int64)),
                float(tb or 0.0),
                int(s.codec_context.reorder_depth),
            )
    except InputError:
        raise
    except (av.error.FFmpegError, OSError, ValueError) as e:
        raise InputError(path, f"cannot be read as a video (truncated or not QuickTime/MP4?): {e}") from e
    if tb is None:
        raise InputError(path, "video stream has no time base")
    if info.n_frames == 0:
        raise InputError(path, "video has no frames")
    if np.any(np.diff(info.pts_s) <= 0):
        raise InputError(path, "video has duplicated presentation times")
    return info


def decode(
    path: str | Path,
    *,
    size: tuple[int, int] | None = None,
    fmt: str = "rgb24",
    wanted: np.ndarray | None = None,
    threads: int = 0,
    expect_frames: int | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(frame_index, image)`` in presentation order, resized to ``size = (width, height)`` (AREA) when
    given, for the frame indices in ``wanted`` (all when None). ``threads`` > 0 enables frame+slice threading with
    that many threads (0 = PyAV's default). Raises ``InputError`` if the stream ends before ``expect_frames``
    frames or fails to decode."""
    path = Path(path)
    want = None if wanted is None else np.zeros(int(wanted.max()) + 1 if wanted.size else 0, dtype=bool)
    if want is not None and wanted is not None and wanted.size:
        want[wanted] = True
    n = 0
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            if threads > 0:
                s.thread_type = "AUTO"
                s.thread_count = threads
            kw: dict = {"format": fmt, "threads": SCALE_THREADS}
            if size is not None:
                kw.update(width=int(size[0]), height=int(size[1]), interpolation="AREA")
            for frame in c.decode(s):
                if want is None or (n < want.shape[0] and want[n]):
                    yield n, frame.to_ndarray(**kw)
                n += 1
                if want is not None and n >= want.shape[0]:
                    break
    except (av.error.FFmpegError, OSError) as e:
        raise InputError(path, f"decoding failed at frame {n}: {e}") from e
    if expect_frames is not None and want is None and n < expect_frames:
        raise InputError(path, f"decoded only {n} of {expect_frames} frames (truncated video?)")
    if want is not None and n < want.shape[0]:
        raise InputError(path, f"decoded only {n} frames, needed frame {want.shape[0] - 1} (truncated video?)")


def decode_range(
    info: VideoInfo,
    first: int,
    last: int,
    *,
    size: tuple[int, int] | None = None,
    fmt: str = "rgb24",
    threads: int = 0,
    wanted: np.ndarray | None = None,
) -> Iterator[tuple[int, np.ndarray]]:
    """Yield ``(frame_index, image)`` for frames ``first..last`` (presentation order), seeking to the keyframe at
    or before ``first`` (frames are identified by their presentation time, so reordering is harmless).
    ``wanted``: only these frames (increasing, within ``first..last``) are converted and yielded; the others
    are decoded (the stream needs them) but not resized, ~1-2 CPU-ms each at 224^2."""
    kw: dict = {"format": fmt, "threads": SCALE_THREADS}
    if size is not None:
        kw.update(width=int(size[0]), height=int(size[1]), interpolation="AREA")
    want = None
    if wanted is not None:
        want = np.zeros(last - first + 1, dtype=bool)
        want[np.asarray(wanted, dtype=np.int64) - first] = True
    got = first
    try:
        for i, frame in decoded_range(info, first, last, threads=threads):
            got = i + 1
            if want is None or want[i - first]:
                yield i, frame.to_ndarray(**kw)
    except (av.error.FFmpegError, OSError) as e:  # converting
        raise InputError(info.path, f"decoding failed near frame {got}: {e}") from e


def decoded_range(info: VideoInfo, first: int, last: int, *, threads: int = 0) -> Iterator[tuple[int, av.VideoFrame]]:
    """``decode_range`` without the conversion: the decoder's frames (``make bench-ingest``'s decode-only side
    decodes exactly what the ingest's tasks decode)."""
    path = Path(info.path)
    if not (0 <= first <= last < info.n_frames):
        raise InputError(path, f"frames {first}..{last} requested from a video of {info.n_frames}")
    k = np.searchsorted(info.key_pts, info.pts[first], side="right") - 1
    seek_to = int(info.key_pts[k]) if k >= 0 else int(info.pts[0])
    got = first
    try:
        with av.open(str(path), options=REOPEN_OPTIONS) as c:
            s = c.streams.video[0]
            s.codec_context.reorder_depth = info.reorder_depth  # what the skipped probing decode would have set
            if threads > 0:
                s.thread_type = "AUTO"
                s.thread_count = threads
            if seek_to > info.pts[0]:
                c.seek(seek_to, stream=s, backward=True, any_frame=False)
            for frame in c.decode(s):
                if frame.pts is None:
                    continue
                i = int(np.searchsorted(info.pts, frame.pts))
                if i >= info.n_frames or info.pts[i] != frame.pts or i < first:
                    continue
                if i > last:
                    break
                yield i, frame
                got = i + 1
                if i == last:
                    return
    except (av.error.FFmpegError, OSError) as e:
        raise InputError(path, f"decoding failed near frame {got}: {e}") from e
    raise InputError(path, f"the stream ended at frame {got}, frame {last} was needed (truncated video?)")


def letterbox_geometry(width: int, height: int, out: int) -> tuple[int, int, int, int]:
    """The authors' pad-to-square-then-resize as (content_w, content_h, left, top) in the ``out`` x ``out``
    image (``cv_util.get_image_transform_with_border``: black bars, centred)."""
    size = max(width, height)
    left = (size - width) // 2
    top = (size - height) // 2
    scale = out / size
    return round(width * scale), round(height * scale), round(left * scale), round(top * scale)


def pad_into(img: np.ndarray, out: int, left: int, top: int) -> np.ndarray:
    """Place a resized image into a black ``out`` x ``out`` canvas at (left, top)."""
    canvas = np.zeros((out, out, *img.shape[2:]), dtype=img.dtype)
    canvas[top : top + img.shape[0], left : left + img.shape[1]] = img
    return canvas


__all__ = ["VideoInfo", "decode", "decode_range", "decoded_range", "letterbox_geometry", "pad_into", "probe"]
