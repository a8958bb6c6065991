"""Compact storage of recorded payloads: the file holds less, the reader gives back the original bytes exactly.

A compact message is the original payload with some array buffers cut out ("holes") and a recipe to rebuild each
one; everything else (envelope, field names, scalars, small arrays) stays as it was, so restoring is splicing
and the result is byte-identical by construction. Forms (format ``compact/1``):

- ``d4``: a float32 buffer (depth, or a pointmap that is not its own depth's back-projection) as the byte planes
  of its row-wise differences of the 32-bit words: lossless, and what the chunk compressor then squeezes ~10x
  (sim depth: 11x with zstd, vs 2.2x for the raw floats).
- ``pmz``: a pointmap that is exactly ``common.pointmap.depth_to_pointmap(z, K)`` of its own z plane (what the sim
  and a depth camera publish) as that z plane only, ``d4``-coded, or as a reference to the depth frame of the same
  camera with the same seq and identical bytes. Checked bit for bit at record time; otherwise ``d4``.
- ``ref``: an RGB step of an ObservationWindow or a streamed PolicyFrame (policy inputs) that is a camera frame
  recorded shortly before,
  as it is (``id``) or resized with ``cv2.INTER_AREA`` (``area``): a reference to that frame by topic and
  ordinal (its index among the messages of its topic in file order). ``id`` is checked byte for byte at record
  time; ``area`` too, and a CRC-32 stored with it is checked again on restore (a different OpenCV resizing
  differently raises ``CompactError`` instead of returning other bytes). A window names frames among the last
  ``REF_FRAMES`` messages of each camera topic, which is exactly what the reader keeps.

The ``Compactor`` (recorder side) turns a payload into stored bytes or leaves it raw (``None``); the
``Restorer`` (reader side) sees every message in file order and rebuilds compact ones. Both count the messages of
every topic the same way, so ordinals agree.
"""

from __future__ import annotations

import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import cv2
import msgpack
import numpy as np

from common import codec
from common.errors import DecodeError, HommiError
from common.pointmap import depth_to_pointmap
from common.schemas import Intrinsics

FORMAT = "compact/1"
MESSAGE_ENCODING = "x-hommi-compact"  # an MCAP channel whose messages are compact (see the module docstring)
REF_FRAMES = 16  # per camera topic: how many recent messages a window may reference (and the reader keeps)
AREA_CANDIDATES = 6  # resized window images: the newest frames of the camera tried (each costs one resize)
_CAMERA = "CameraFrame"
_WINDOW = "ObservationWindow"
_POLICY_FRAME = "PolicyFrame"
#: the schemas a ``Compactor`` may store compactly (it needs their arrays decoded); others it keeps raw
SCHEMAS = frozenset({_CAMERA, _WINDOW, _POLICY_FRAME})


class CompactError(HommiError):
    """A compact message cannot be restored (corrupt, unknown form, or a reference the file does not hold)."""


# ---------------------------------------------------------------------------------------------- d4 coding
def d4_encode(words: np.ndarray) -> bytes:
    """(rows, cols) 32-bit words -> 4 byte planes of their row-wise differences (mod 2^32)."""
    block = _D4(words)
    out = bytearray(block.nbytes)
    block.write(memoryview(out))
    return bytes(out)


class _D4:
    """The ``d4_encode`` block of ``words``, written by ``_pack`` straight into the stored message: the row-wise
    differences go to ``scratch`` (a reused buffer of the words' shape) and the byte planes to their place in the
    message, with no intermediate arrays or bytes (a 512x512 depth frame: 0.8 instead of 1.2-4 ms, the rest was
    allocation; the recorder's CPU, issue 17)."""

    __slots__ = ("_scratch", "_words")

    def __init__(self, words: np.ndarray, scratch: np.ndarray | None = None) -> None:
        self._words = np.ascontiguousarray(words).view(np.uint32)
        if scratch is None or scratch.shape != self._words.shape or scratch.dtype != np.uint32:
            scratch = np.empty_like(self._words)
        self._scratch: np.ndarray = scratch

    @property
    def nbytes(self) -> int:
        return 4 * self._words.size

    def write(self, out: memoryview) -> None:
        """The 4 planes into ``out`` (a writable buffer of exactly ``nbytes``)."""
        u, d = self._words, self._scratch
        d[:, 0] = u[:, 0]
        np.subtract(u[:, 1:], u[:, :-1], out=d[:, 1:])
        rows, cols = u.shape
        planes = np.frombuffer(out, np.uint8).reshape(4, rows, cols)
        src = d.view(np.uint8).reshape(rows, cols, 4)
        # OpenCV's channel split writes into the planes (0.43 ms per 512x512 frame, numpy's strided copy 0.69 ms);
        # a build that hands back other arrays gets them copied in
        got = cv2.split(src, list(planes))
        if not all(np.shares_memory(g, p) for g, p in zip(got, planes, strict=True)):
            np.copyto(planes, src.transpose(2, 0, 1))


def d4_decode(data: bytes | memoryview, rows: int, cols: int) -> np.ndarray:
    """Inverse of ``d4_encode``: (rows, cols) uint32."""
    n = rows * cols
    if len(data) != 4 * n:
        raise CompactError(f"d4 block of {len(data)} bytes cannot hold {rows}x{cols} words")
    planes = np.frombuffer(data, np.uint8).reshape(4, n)
    d = np.ascontiguousarray(planes.T).view(np.uint32).reshape(rows, cols)
    return np.cumsum(d, axis=1, dtype=np.uint32)


def _intrinsics(body: dict[str, Any]) -> Intrinsics | None:
    try:
        return Intrinsics.model_validate(body["intrinsics"])
    except (KeyError, TypeError, ValueError):
        return None


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal shape, dtype and bytes (NaN payloads and -0.0 included)."""
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    ra, rb = np.ascontiguousarray(a).reshape(-1).view(np.uint8), np.ascontiguousarray(b).reshape(-1).view(np.uint8)
    if ra.size % 8 == 0:  # compare 8 bytes at a time
        ra, rb = ra.view(np.uint64), rb.view(np.uint64)
    return bool(np.array_equal(ra, rb))


# ---------------------------------------------------------------------------------------------- writer side
@dataclass
class _Frame:
    ordinal: int
    topic: str
    seq: int
    capture_ns: int
    data: np.ndarray  # read-only view into the payload
    resized: dict[tuple[int, int], np.ndarray] = field(default_factory=dict)


@dataclass
class CompactStats:
    """What compaction did (recorder summary)."""

    depth_d4: int = 0
    pointmap_pmz: int = 0
    pointmap_pmz_ref: int = 0
    pointmap_d4: int = 0
    input_refs: int = 0
    input_inline: int = 0
    saved_bytes: int = 0  # bytes cut out of payloads (before chunk compression)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class Compactor:
    """Decides, per recorded message in file order, its stored form (``store``)."""

    def __init__(self) -> None:
        self._ordinal: dict[str, int] = {}
        self._rgb: dict[str, deque[_Frame]] = {}  # camera id -> recent rgb8 frames (any topic)
        self._depth: dict[str, _Frame] = {}  # camera id -> the newest depth frame
        self._offset: dict[str, int] = {}  # camera id -> window frame time - capture time at the last match
        self._scratch: dict[tuple[int, ...], np.ndarray] = {}  # d4 differences, one buffer per shape
        self.stats = CompactStats()

    def _d4(self, words: np.ndarray) -> _D4:
        scratch = self._scratch.get(words.shape)
        if scratch is None:
            scratch = self._scratch[words.shape] = np.empty(words.shape, np.uint32)
        return _D4(words, scratch)

    def store(self, topic: str, schema: str, body: dict[str, Any], payload: bytes) -> bytearray | None:
        """The stored bytes of ``payload`` (a decoded envelope ``body`` of ``schema``), or None to keep it raw."""
        ordinal = self._ordinal.get(topic, 0)
        self._ordinal[topic] = ordinal + 1
        try:
            if schema == _CAMERA:
                return self._camera(topic, ordinal, body, payload)
            if schema == _WINDOW:
                return self._window(body, payload)
            if schema == _POLICY_FRAME:
                return self._policy_frame(body, payload)
        except (DecodeError, KeyError, TypeError, ValueError, AttributeError):
            return None  # not what a valid message looks like: stored as received
        return None

    # CameraFrame ---------------------------------------------------------------------------------------------
    def _camera(self, topic: str, ordinal: int, body: dict[str, Any], payload: bytes) -> bytearray | None:
        enc, cam, data = body.get("encoding"), body.get("camera_id"), body.get("data")
        if not isinstance(data, np.ndarray) or not isinstance(cam, str):
            return None
        frame = _Frame(ordinal, topic, int(body.get("seq", -1)), int(body.get("capture_ns", 0)), data)
        if enc == "rgb8" and data.dtype == np.uint8:
            q = self._rgb.setdefault(cam, deque())
            q.append(frame)
            # a window may only name one of its topic's last REF_FRAMES messages (what the reader keeps)
            while q and self._ordinal[q[0].topic] - q[0].ordinal > REF_FRAMES:
                q.popleft()
            return None
        if data.dtype != np.float32 or data.ndim not in (2, 3) or data.size == 0:
            return None
        span = _data_span(payload, data)
        if enc == "depth32f" and data.ndim == 2:
            self._depth[cam] = frame
            self.stats.depth_d4 += 1
            return _pack(payload, [(span, ["d4", data.shape[0], data.shape[1], self._d4(data)])], self.stats)
        if enc == "xyz32f" and data.ndim == 3 and data.shape[2] == 3:
            h, w = data.shape[:2]
            K = _intrinsics(body)
            if K is not None:
                k = [K.fx, K.fy, K.cx, K.cy]
                dep = self._depth.get(cam)
                if (
                    dep is not None
                    and dep.seq == frame.seq
                    and dep.data.shape == (h, w)
                    and self._ordinal[dep.topic] - dep.ordinal <= REF_FRAMES
                    and _same_bits(depth_to_pointmap(dep.data, K), data)
                ):
                    self.stats.pointmap_pmz_ref += 1
                    return _pack(payload, [(span, ["pmz", h, w, k, dep.topic, dep.ordinal])], self.stats)
                z = np.ascontiguousarray(data[..., 2])
                if _same_bits(depth_to_pointmap(z, K), data):
                    self.stats.pointmap_pmz += 1
                    return _pack(payload, [(span, ["pmz", h, w, k, self._d4(z)])], self.stats)
            self.stats.pointmap_d4 += 1
            return _pack(payload, [(span, ["d4", h, w * 3, self._d4(data.reshape(h, w * 3))])], self.stats)
        return None

    # ObservationWindow ---------------------------------------------------------------------------------------
    def _window(self, body: dict[str, Any], payload: bytes) -> bytearray | None:
        rgb = body.get("rgb")
        if not isinstance(rgb, dict) or not rgb:
            return None
        spans = {s.path: s for s in codec.array_spans(payload)[1]}
        caps = body.get("capture_ns") if isinstance(body.get("capture_ns"), dict) else {}
        holes: list[tuple[codec.ArraySpan, list[Any]]] = []
        for cam, stack in rgb.items():
            span = spans.get(("rgb", cam))
            if not isinstance(stack, np.ndarray) or span is None or stack.ndim != 4:
                continue
            step_bytes = span.nbytes // max(1, stack.shape[0])
            times = caps.get(cam)
            for j in range(stack.shape[0]):
                t = int(times[j]) if isinstance(times, np.ndarray) and times.shape == (stack.shape[0],) else None
                ref = self._find(cam, stack[j], t)
                sub = codec.ArraySpan(span.path, span.dtype, stack.shape[1:], span.offset + j * step_bytes, step_bytes)
                if ref is None:
                    self.stats.input_inline += 1
                    continue
                holes.append((sub, ref))
                self.stats.input_refs += 1
        return _pack(payload, holes, self.stats) if holes else None

    def _policy_frame(self, body: dict[str, Any], payload: bytes) -> bytearray | None:
        data, name = body.get("data"), body.get("input")
        if body.get("encoding") != "rgb8" or not isinstance(data, np.ndarray) or not isinstance(name, str):
            return None
        t = body.get("t_ns")
        ref = self._find(name.partition("/")[2], data, t if isinstance(t, int) else None)
        if ref is None:
            self.stats.input_inline += 1
            return None
        self.stats.input_refs += 1
        return _pack(payload, [(_data_span(payload, data), ref)], self.stats)

    def _find(self, cam: str, img: np.ndarray, t_ns: int | None) -> list[Any] | None:
        """A reference to the recent frame of ``cam`` that ``img`` is (or is the area-resize of). Candidates are
        tried in order of how well their capture time plus the camera's last matched offset predicts the window
        step's frame time ``t_ns`` (the bridge's latency-corrected time), so the first one is nearly always it."""
        frames = [f for f in self._rgb.get(cam, ()) if self._ordinal[f.topic] - f.ordinal <= REF_FRAMES]
        if not frames:
            return None
        off = self._offset.get(cam)
        if t_ns is not None and off is not None:
            frames.sort(key=lambda f: abs(t_ns - f.capture_ns - off))
        else:
            frames.reverse()
        same = img.shape == frames[0].data.shape
        if not same and img.ndim != 3:
            return None
        hw = (img.shape[0], img.shape[1])
        for f in frames if same else frames[:AREA_CANDIDATES]:
            if same:
                if not _same_bits(f.data, img):
                    continue
                ref = ["ref", f.topic, f.ordinal, "id", 0, 0, 0]
            else:
                r = f.resized.get(hw)
                if r is None:
                    r = cv2.resize(np.ascontiguousarray(f.data), (hw[1], hw[0]), interpolation=cv2.INTER_AREA)
                    f.resized[hw] = r
                if not _same_bits(r, img):
                    continue
                ref = ["ref", f.topic, f.ordinal, "area", hw[0], hw[1], zlib.crc32(r)]
            if t_ns is not None:
                self._offset[cam] = t_ns - f.capture_ns
            return ref
        return None


def _data_span(payload: bytes, data: np.ndarray) -> codec.ArraySpan:
    """Where ``data`` (the decoded frame's array) lies in ``payload``: big payloads decode zero-copy, so the array
    is a view of the payload and its address says it; otherwise the payload is parsed for it."""
    base = np.frombuffer(payload, np.uint8)
    if np.shares_memory(base, data) and data.flags.c_contiguous:
        off = data.__array_interface__["data"][0] - base.__array_interface__["data"][0]
        if off >= 0 and off + data.nbytes <= len(payload):
            return codec.ArraySpan(("data",), data.dtype, data.shape, off, data.nbytes)
    for s in codec.array_spans(payload)[1]:
        if s.path == ("data",):
            return s
    raise DecodeError("CameraFrame without data")


def _pack(payload: bytes, holes: list[tuple[codec.ArraySpan, list[Any]]], stats: CompactStats) -> bytearray:
    """[FORMAT, n, skeleton, [[offset, length, *form]...]]: the payload without the hole bytes, and each hole's
    recipe; exactly ``msgpack.packb`` of that list with each ``_D4`` as its bytes, but built in one buffer: the
    skeleton's slices of the payload and the d4 planes are written into it once (no joins, no packb copy)."""
    holes = sorted(holes, key=lambda h: h[0].offset)
    pk = msgpack.Packer(use_bin_type=True, autoreset=True)
    mv = memoryview(payload)
    skeleton = len(payload) - sum(span.nbytes for span, _ in holes)
    pieces: list[bytes | memoryview | _D4] = [
        pk.pack_array_header(4),
        pk.pack(FORMAT),
        pk.pack(len(payload)),
        codec.bin_header(skeleton),
    ]
    pos = 0
    for span, _ in holes:
        pieces.append(mv[pos : span.offset])
        pos = span.offset + span.nbytes
        stats.saved_bytes += span.nbytes
    pieces.append(mv[pos:])
    pieces.append(pk.pack_array_header(len(holes)))
    for span, form in holes:
        recipe = [span.offset, span.nbytes, *form]
        pieces.append(pk.pack_array_header(len(recipe)))
        for v in recipe:
            if isinstance(v, _D4):
                pieces += [codec.bin_header(v.nbytes), v]
            else:
                pieces.append(pk.pack(v))
    sizes = [p.nbytes if isinstance(p, _D4) else len(p) for p in pieces]
    out = bytearray(sum(sizes))
    view = memoryview(out)
    at = 0
    for p, n in zip(pieces, sizes, strict=True):
        if isinstance(p, _D4):
            p.write(view[at : at + n])
        else:
            view[at : at + n] = p
        at += n
    return out


# ---------------------------------------------------------------------------------------------- reader side
class _Entry:
    """A message of a camera topic as the reader keeps it: stored bytes and a memoised restore."""

    __slots__ = ("_data", "_make")

    def __init__(self, make: Callable[[], bytes]) -> None:
        self._make = make
        self._data: bytes | None = None

    def data(self) -> bytes:
        if self._data is None:
            self._data = self._make()
        return self._data


def _frame_array(payload: bytes) -> np.ndarray:
    _, _, body = codec.unpack_envelope(payload)
    a = body.get("data")
    if not isinstance(a, np.ndarray):
        raise CompactError("referenced message is not a camera frame")
    return a


class Restorer:
    """Sees every recorded message in file order (``add``) and returns a function giving its original bytes."""

    def __init__(self) -> None:
        self._ordinal: dict[str, int] = {}
        self._recent: dict[str, deque[tuple[int, _Entry]]] = {}

    def add(self, topic: str, schema: str, stored: bytes, compact: bool) -> tuple[bytes | Callable[[], bytes], int]:
        """The original bytes of a message (raw ones as they are) or a function that restores them, and their
        length."""
        ordinal = self._ordinal.get(topic, 0)
        self._ordinal[topic] = ordinal + 1
        if not compact and schema != _CAMERA:
            return stored, len(stored)
        make, n = self._restorer(stored) if compact else ((lambda: stored), len(stored))
        if schema == _CAMERA:
            entry = _Entry(make)
            q = self._recent.setdefault(topic, deque(maxlen=REF_FRAMES))
            q.append((ordinal, entry))
            return entry.data, n
        return make, n

    def _lookup(self, topic: str, ordinal: int) -> _Entry:
        for o, e in self._recent.get(topic, ()):
            if o == ordinal:
                return e
        raise CompactError(f"reference to message {ordinal} of {topic!r}, which the file does not hold before it")

    def _resolve(self, r: list[Any]) -> _Entry | None:
        """The message a recipe refers to (``ref``, and ``pmz`` by reference), or None."""
        try:
            if r[2] == "ref":
                return self._lookup(r[3], r[4])
            if r[2] == "pmz" and len(r) == 8:
                return self._lookup(r[6], r[7])
        except (IndexError, TypeError) as e:
            raise CompactError(f"corrupt compact recipe {r[:3]}: {e}") from e
        return None

    def _restorer(self, stored: bytes) -> tuple[Callable[[], bytes], int]:
        try:
            fmt, n, skel, recipes = msgpack.unpackb(stored, raw=False, use_list=True)
        except (ValueError, TypeError, msgpack.UnpackException) as e:
            raise CompactError(f"corrupt compact message: {e}") from e
        if fmt != FORMAT:
            raise CompactError(f"unknown compact format {fmt!r} (this build reads {FORMAT!r})")
        # references are resolved now, while the referenced messages are among the reader's recent ones
        resolved = [(r, self._resolve(r)) for r in recipes]

        def restore() -> bytes:
            out = bytearray(n)
            pos_out = pos_skel = 0
            for r, entry in resolved:
                off, length = r[0], r[1]
                k = off - pos_out
                out[pos_out:off] = skel[pos_skel : pos_skel + k]
                pos_skel += k
                out[off : off + length] = _fill(r, entry)
                pos_out = off + length
            out[pos_out:] = skel[pos_skel:]
            if len(out) != n:
                raise CompactError(f"restored {len(out)} bytes, expected {n}")
            return bytes(out)

        if not isinstance(n, int) or not isinstance(skel, bytes) or not isinstance(recipes, list):
            raise CompactError("corrupt compact message: bad header")
        return restore, n


def _fill(r: list[Any], ref: _Entry | None) -> bytes:
    """The bytes of one hole. Recipes: ``[off, len, "d4", rows, cols, planes]``; ``[off, len, "pmz", h, w,
    [fx, fy, cx, cy], planes | (depth topic, ordinal)]``; ``[off, len, "ref", topic, ordinal, "id" | "area", h, w,
    crc32]``."""
    try:
        off, length, form = r[0], r[1], r[2]
        if form == "d4":
            words: np.ndarray = d4_decode(r[5], r[3], r[4])
        elif form == "pmz":
            h, w, k = r[3], r[4], r[5]
            if ref is not None:
                z = _frame_array(ref.data())
                if z.shape != (h, w) or z.dtype != np.float32:
                    raise CompactError(f"pointmap at {off}: referenced depth is {z.dtype} {z.shape}, not ({h}, {w})")
            else:
                z = d4_decode(r[6], h, w).view(np.float32)
            words = depth_to_pointmap(z, Intrinsics(width=w, height=h, fx=k[0], fy=k[1], cx=k[2], cy=k[3]))
        elif form == "ref" and ref is not None:
            op, h, w, crc = r[5], r[6], r[7], r[8]
            words = _frame_array(ref.data())
            if op == "area":
                words = cv2.resize(np.ascontiguousarray(words), (w, h), interpolation=cv2.INTER_AREA)
                if zlib.crc32(words) != crc:
                    raise CompactError(
                        f"window image at {off}: resizing the referenced frame gave other pixels than recorded "
                        "(a different OpenCV build?)"
                    )
            elif op != "id":
                raise CompactError(f"unknown reference op {op!r}")
        else:
            raise CompactError(f"unknown compact form {form!r}")
    except (IndexError, TypeError, ValueError) as e:
        raise CompactError(f"corrupt compact recipe {r[:3]}: {e}") from e
    b = np.ascontiguousarray(words).tobytes()
    if len(b) != length:
        raise CompactError(f"{form} hole at {off}: rebuilt {len(b)} bytes, expected {length}")
    return b
