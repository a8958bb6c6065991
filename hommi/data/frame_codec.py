"""How stored frames are compressed: one chunk per frame, RGB as JPEG (or JPEG-XL), pointmaps float16 Blosc.

The dataset writer compresses arrays itself, or takes frames its callers already compressed with the same
codec (``EncodedFrames``): the ingest's worker processes encode their chunks in parallel, so the single writer
only stores bytes (``hommi.data.ingest``). Either way the bytes of one frame are exactly the zarr chunk
``(1, H, W, 3)`` of that row, so readers cannot tell the two apart.

Numpy + numcodecs/imagecodecs only (no zarr): worker processes import it.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numcodecs
import numcodecs.blosc
import numpy as np
from imagecodecs.numcodecs import Jpeg, Jpegxl, register_codecs

register_codecs()  # the authors' imagecodecs_jpegxl and our imagecodecs_jpeg must be known before any read

FrameKind = Literal["rgb", "pointmap"]
STORED_DTYPE: dict[FrameKind, str] = {"rgb": "uint8", "pointmap": "float16"}


@dataclass(frozen=True)
class ImageCodec:
    """How RGB frames are compressed when written (reading accepts any registered codec)."""

    kind: Literal["jpeg", "jpegxl"] = "jpeg"
    quality: int = 95

    def make(self) -> numcodecs.abc.Codec:
        if self.kind == "jpeg":
            return Jpeg(level=self.quality)
        return Jpegxl(level=self.quality, lossless=False, numthreads=1)


#: Pointmaps: Blosc zstd + bitshuffle, one level per dataset (its ``pointmap_codec`` attribute, ``store``). New
#: datasets get ``POINTMAP_CLEVEL``; datasets written before the setting existed (and the authors') store
#: ``LEGACY_POINTMAP_CLEVEL`` and keep it when appended to. Readers take the codec from each array's metadata,
#: so every level reads the same (the compression is lossless: the decoded float16 maps are identical).
POINTMAP_CLEVEL = 2
LEGACY_POINTMAP_CLEVEL = 5


def pointmap_codec(clevel: int = POINTMAP_CLEVEL) -> numcodecs.Blosc:
    """The pointmap codec at ``clevel`` (1-9: zstd's speed / size trade-off)."""
    if not 1 <= int(clevel) <= 9:
        raise ValueError(f"pointmap Blosc zstd level {clevel} is not in 1..9")
    return numcodecs.Blosc(cname="zstd", clevel=int(clevel), shuffle=numcodecs.Blosc.BITSHUFFLE)


POINTMAP_CODEC = pointmap_codec()  # what a new dataset stores unless asked for another level


def codec_for(
    kind: FrameKind, image_codec: ImageCodec, pointmap: numcodecs.abc.Codec = POINTMAP_CODEC
) -> numcodecs.abc.Codec:
    """The codec a dataset written with ``image_codec`` (and ``pointmap``) uses for frames of ``kind``."""
    return image_codec.make() if kind == "rgb" else pointmap


@dataclass(frozen=True)
class EncodedFrames:
    """Frames compressed one chunk each with ``codec`` (its numcodecs config, ``get_config()``)."""

    codec: Mapping[str, Any]
    frame_shape: tuple[int, ...]  # one frame, (H, W, 3)
    dtype: str  # the stored dtype: uint8 (RGB), float16 (pointmaps)
    chunks: tuple[bytes, ...]

    def __len__(self) -> int:
        return len(self.chunks)

    @property
    def nbytes(self) -> int:
        return sum(len(c) for c in self.chunks)


class FrameCodecError(ValueError):
    """Frames that cannot be encoded (wrong dtype, NaN) or a chunk that does not decode to its frame."""


def encode_frames(frames: np.ndarray, kind: FrameKind, codec: numcodecs.abc.Codec) -> EncodedFrames:
    """Compress (M, H, W, 3) frames: uint8 RGB, or float pointmaps (finite; stored as float16)."""
    a = np.asarray(frames)
    if a.ndim != 4 or a.shape[-1] != 3:
        raise FrameCodecError(f"{kind} frames: shape {a.shape}, expected (M, H, W, 3)")
    if kind == "rgb" and a.dtype != np.uint8:
        raise FrameCodecError(f"rgb frames: dtype {a.dtype}, expected uint8")
    if kind == "pointmap":
        if a.dtype.kind != "f":
            raise FrameCodecError(f"pointmap frames: dtype {a.dtype} is not a float")
        a = a.astype(np.float16, copy=False)
        bad = ~np.isfinite(a).all(axis=(1, 2, 3))
        if bad.any():
            raise FrameCodecError(
                f"pointmap frames: {int(bad.sum())} hold NaN or inf (first {int(np.flatnonzero(bad)[0])})"
            )
    with _deterministic(codec):
        chunks = tuple(bytes(codec.encode(np.ascontiguousarray(f))) for f in a)
    return EncodedFrames(dict(codec.get_config()), tuple(int(x) for x in a.shape[1:]), STORED_DTYPE[kind], chunks)


@contextlib.contextmanager
def _deterministic(codec: numcodecs.abc.Codec) -> Iterator[None]:
    """Blosc through its contextual API (a fresh compression context per call, one thread), not the global
    threaded one: that reuses its zstd contexts across calls, and at zstd levels 1-3 the bytes then depend on
    what the thread compressed before (measured: the same maps compressed in another order give other bytes;
    levels 4-5 happened not to), so the dataset would differ with the task split and the worker count. The
    contextual path is deterministic at every level, and keeps Blosc's threads off the pool's cores.
    ``numcodecs.blosc.use_threads`` is numcodecs' process-wide switch: restored on exit."""
    if not isinstance(codec, numcodecs.Blosc):
        yield
        return
    old = numcodecs.blosc.use_threads
    numcodecs.blosc.use_threads = False
    try:
        yield
    finally:
        numcodecs.blosc.use_threads = old


def encode_rgb_frame(frame: np.ndarray, codec: numcodecs.abc.Codec) -> bytes:
    """One (H, W, 3) uint8 frame -> its chunk: the bytes ``encode_frames`` stores for it (frame-by-frame
    compression where a task decodes one frame at a time)."""
    if frame.ndim != 3 or frame.shape[-1] != 3 or frame.dtype != np.uint8:
        raise FrameCodecError(f"rgb frame: shape {frame.shape} {frame.dtype}, expected (H, W, 3) uint8")
    return bytes(codec.encode(np.ascontiguousarray(frame)))


def decode_chunk(codec: numcodecs.abc.Codec | None, raw: bytes, shape: Sequence[int], dtype: Any) -> np.ndarray:
    """One stored chunk -> its frame ``shape``; ``FrameCodecError`` when it does not decode to that."""
    try:
        dec = codec.decode(raw) if codec is not None else raw
        out = np.frombuffer(dec, dtype=dtype) if not isinstance(dec, np.ndarray) else dec
        if out.size != int(np.prod(shape)):
            raise FrameCodecError(f"decodes to {out.size} values, a frame {tuple(shape)} has {int(np.prod(shape))}")
        if isinstance(dec, np.ndarray) and dec.ndim == len(shape) and tuple(dec.shape) != tuple(shape):
            raise FrameCodecError(f"decodes to shape {dec.shape}, expected {tuple(shape)}")
        return out.reshape(tuple(shape)).astype(dtype, copy=False)
    except FrameCodecError:
        raise
    except Exception as e:  # codecs raise their own error types (imagecodecs.JpegError, RuntimeError, ...)
        raise FrameCodecError(f"cannot decode the chunk ({type(e).__name__}: {e})") from None


__all__ = [
    "LEGACY_POINTMAP_CLEVEL",
    "POINTMAP_CLEVEL",
    "POINTMAP_CODEC",
    "STORED_DTYPE",
    "EncodedFrames",
    "FrameCodecError",
    "FrameKind",
    "ImageCodec",
    "codec_for",
    "decode_chunk",
    "encode_frames",
    "encode_rgb_frame",
    "pointmap_codec",
]
