"""How stored frames are compressed: one chunk per frame, RGB as JPEG (or JPEG-XL), pointmaps float16 Blosc.

The bytes of one frame are exactly the zarr chunk ``(1, H, W, 3)`` of its row.

Numpy + numcodecs/imagecodecs only (no zarr): worker processes import it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numcodecs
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


POINTMAP_CODEC = numcodecs.Blosc(cname="zstd", clevel=5, shuffle=numcodecs.Blosc.BITSHUFFLE)


def codec_for(kind: FrameKind, image_codec: ImageCodec) -> numcodecs.abc.Codec:
    """The codec a dataset written with ``image_codec`` uses for frames of ``kind``."""
    return image_codec.make() if kind == "rgb" else POINTMAP_CODEC


class FrameCodecError(ValueError):
    """A stored chunk that does not decode to its frame."""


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
    "POINTMAP_CODEC",
    "STORED_DTYPE",
    "FrameCodecError",
    "FrameKind",
    "ImageCodec",
    "codec_for",
    "decode_chunk",
]
