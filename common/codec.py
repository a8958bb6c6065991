"""msgpack codec for ``common.schemas`` messages; no pickle anywhere.

Envelope: a msgpack map ``{"schema": str, "v": int, "msg": {...fields}}``. A numpy array is a map
``{"__nd__": dtype_str, "shape": [..], "data": <bin raw little-endian buffer>}``; decoding wraps the received
bytes with ``np.frombuffer`` (no copy), so **decoded arrays are read-only** views: copy before mutating.
Only bool, integer and float dtypes are accepted (no object, void or complex).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import msgpack
import numpy as np
from pydantic import BaseModel, ValidationError

from common.errors import DecodeError
from common.schemas import SCHEMAS, Message

M = TypeVar("M", bound=Message)
_ND = "__nd__"
_KINDS = frozenset("biuf")
MAX_DIMS = 8


def _to_wire(obj: Any) -> Any:
    if isinstance(obj, BaseModel):
        return {k: _to_wire(getattr(obj, k)) for k in type(obj).model_fields}
    if isinstance(obj, dict):
        return {k: _to_wire(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_wire(v) for v in obj]
    return obj


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in _KINDS:
            raise TypeError(f"dtype {obj.dtype} cannot go on the wire (only bool/int/uint/float)")
        a = (
            obj
            if obj.dtype.byteorder in "=|<" and obj.flags.c_contiguous
            else np.ascontiguousarray(obj, obj.dtype.newbyteorder("<"))
        )
        data = memoryview(a).cast("B") if a.size else b""
        return {_ND: a.dtype.str, "shape": list(a.shape), "data": data}
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__}")


_DTYPES: dict[str, np.dtype[Any]] = {}  # parsed dtype strings of accepted arrays (a few: '<f8', '|u1', ...)


def _dtype(name: Any) -> np.dtype[Any]:
    if isinstance(name, str):
        dt = _DTYPES.get(name)
        if dt is not None:
            return dt
    dt = np.dtype(name)
    if isinstance(name, str) and len(_DTYPES) < 64 and dt.kind in _KINDS and dt.byteorder != ">":
        _DTYPES[name] = dt
    return dt


def _object_hook(d: dict[str, Any]) -> Any:
    name = d.get(_ND)
    if name is None:
        return _array_slow(d) if _ND in d else d
    # the common case first: a cached (accepted) dtype string and a list of non-negative ints (1-D without a loop)
    shape = d.get("shape")
    dtype = _DTYPES.get(name) if type(name) is str else None
    data = d.get("data")
    if (
        dtype is not None
        and type(shape) is list
        and len(shape) <= MAX_DIMS
        and (
            (type(shape[0]) is int and shape[0] >= 0)
            if len(shape) == 1
            else all(type(s) is int and s >= 0 for s in shape)
        )
        and isinstance(data, (bytes, memoryview))
        and len(data) == dtype.itemsize * math.prod(shape)
    ):
        return np.ndarray(shape, dtype, data)  # a read-only view of the payload (np.frombuffer + reshape in one)
    return _array_slow(d)


def _array_slow(d: dict[str, Any]) -> Any:
    try:
        dtype = _dtype(d[_ND])
        shape = tuple(int(s) for s in d["shape"])
        data = d["data"]
    except (KeyError, TypeError, ValueError) as e:
        raise DecodeError(f"malformed array header: {e}") from e
    if dtype.kind not in _KINDS or dtype.byteorder == ">":
        raise DecodeError(f"array dtype {dtype} is not allowed on the wire")
    if len(shape) > MAX_DIMS or any(s < 0 for s in shape):
        raise DecodeError(f"invalid array shape {shape}")
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise DecodeError("array data must be binary")
    n = dtype.itemsize
    for s in shape:
        n *= s
    if len(data) != n:
        raise DecodeError(f"truncated array: shape {shape} {dtype} needs {n} bytes, got {len(data)}")
    return np.frombuffer(data, dtype=dtype).reshape(shape)


_PACKER = msgpack.Packer(use_bin_type=True, autoreset=True)
_ND_KEY = _PACKER.pack(_ND)
_SHAPE_KEY = _PACKER.pack("shape")
_DATA_KEY = _PACKER.pack("data")
_MAP3 = _PACKER.pack_map_header(3)


def bin_header(n: int) -> bytes:
    """The msgpack ``bin`` header of an ``n``-byte value (for writers that place the bytes themselves)."""
    if n < 1 << 8:
        return b"\xc4" + n.to_bytes(1, "big")
    if n < 1 << 16:
        return b"\xc5" + n.to_bytes(2, "big")
    if n < 1 << 32:
        return b"\xc6" + n.to_bytes(4, "big")
    raise ValueError(f"array of {n} bytes is too large for msgpack bin32")


_SCALARS = frozenset({int, float, str, bool, type(None), bytes})  # packed as they are (exact types: np.float64 is not)
_FIELD_KEYS: dict[type[BaseModel], tuple[bytes, tuple[tuple[str, bytes], ...]]] = {}  # map header, packed names
_HEADS: dict[tuple[str, tuple[int, ...]], bytes] = {}  # packed array headers by (dtype, shape): a few per service
_SMALL_BIN = 512  # an array buffer up to this size is joined to its header (fewer pieces; the copy is trivial)


def _field_keys(cls: type[BaseModel]) -> tuple[bytes, tuple[tuple[str, bytes], ...]]:
    keys = _FIELD_KEYS.get(cls)
    if keys is None:
        fields = cls.model_fields
        keys = _FIELD_KEYS[cls] = (_PACKER.pack_map_header(len(fields)), tuple((k, _PACKER.pack(k)) for k in fields))
    return keys


def _write(obj: Any, out: list[Any], packer: msgpack.Packer) -> None:
    """Append the msgpack encoding of ``obj`` to ``out``; array buffers are appended without copying (those of
    up to ``_SMALL_BIN`` bytes joined to their header)."""
    t = type(obj)
    if t in _SCALARS:
        out.append(packer.pack(obj))
    elif isinstance(obj, BaseModel):
        header, keys = _field_keys(t)
        out.append(header)
        for k, key in keys:
            out.append(key)
            v = getattr(obj, k)
            if type(v) in _SCALARS:
                out.append(packer.pack(v))
            else:
                _write(v, out, packer)
    elif isinstance(obj, dict):
        out.append(packer.pack_map_header(len(obj)))
        for k, v in obj.items():
            out.append(packer.pack(k))
            if type(v) in _SCALARS:
                out.append(packer.pack(v))
            else:
                _write(v, out, packer)
    elif isinstance(obj, (list, tuple)):
        out.append(packer.pack_array_header(len(obj)))
        for v in obj:
            _write(v, out, packer)
    elif isinstance(obj, np.ndarray):
        a = obj
        if a.dtype.kind not in _KINDS:
            _default(a)  # raises the TypeError that names the dtype
        if a.dtype.byteorder not in "=|<" or not a.flags.c_contiguous:
            a = np.ascontiguousarray(a, a.dtype.newbyteorder("<"))
        key = (a.dtype.str, a.shape)
        head = _HEADS.get(key)
        data = memoryview(a).cast("B") if a.size else b""
        n = len(data)
        if head is None:
            head = b"".join(
                (_MAP3, _ND_KEY, packer.pack(key[0]), _SHAPE_KEY, packer.pack(list(a.shape)), _DATA_KEY, bin_header(n))
            )
            if len(_HEADS) < 1024:
                _HEADS[key] = head
        if n <= _SMALL_BIN:
            out.append(head + data)
        else:
            out += [head, data]
    elif isinstance(obj, np.generic):
        out.append(packer.pack(obj.item()))
    else:
        out.append(packer.pack(obj))


def encode(msg: Message) -> bytes:
    """Serialise a message with its schema envelope (standard msgpack; the big buffers are copied once)."""
    packer = msgpack.Packer(use_bin_type=True, autoreset=True)
    out: list[Any] = [
        packer.pack_map_header(3),
        packer.pack("schema"),
        packer.pack(msg.SCHEMA),
        packer.pack("v"),
        packer.pack(msg.VERSION),
        packer.pack("msg"),
    ]
    _write(msg, out, packer)
    return b"".join(out)


_ZERO_COPY_MIN = 64 * 1024  # above this, bins are sliced out of the payload instead of copied


class _Reader:
    """A small msgpack reader over a memoryview whose ``bin`` values are zero-copy slices (for big payloads;
    msgpack's C unpacker copies every bin). Supports the subset ``encode`` produces plus all scalar types."""

    __slots__ = ("arrays", "buf", "pos")

    def __init__(self, buf: memoryview, arrays: bool = True) -> None:
        self.buf = buf
        self.pos = 0
        self.arrays = arrays

    def _take(self, n: int) -> memoryview:
        p = self.pos
        if p + n > len(self.buf):
            raise DecodeError(f"truncated or malformed msgpack: needs {n} bytes at offset {p}")
        self.pos = p + n
        return self.buf[p : p + n]

    def _uint(self, n: int) -> int:
        return int.from_bytes(self._take(n), "big")

    def _bin(self, n: int) -> Any:
        return self._take(n)

    def read(self, depth: int = 0) -> Any:
        if depth > 32:
            raise DecodeError("malformed msgpack: nesting too deep")
        b = self._take(1)[0]
        if b <= 0x7F:
            return b
        if b >= 0xE0:
            return b - 0x100
        if 0x80 <= b <= 0x8F:
            return self._map(b & 0x0F, depth)
        if 0x90 <= b <= 0x9F:
            return [self.read(depth + 1) for _ in range(b & 0x0F)]
        if 0xA0 <= b <= 0xBF:
            return self._str(b & 0x1F)
        if b == 0xC0:
            return None
        if b in (0xC2, 0xC3):
            return b == 0xC3
        if b in (0xC4, 0xC5, 0xC6):
            return self._bin(self._uint(1 << (b - 0xC4)))
        if b in (0xCA, 0xCB):
            return struct.unpack(">f" if b == 0xCA else ">d", self._take(4 if b == 0xCA else 8))[0]
        if 0xCC <= b <= 0xCF:
            return self._uint(1 << (b - 0xCC))
        if 0xD0 <= b <= 0xD3:
            n = 1 << (b - 0xD0)
            return int.from_bytes(self._take(n), "big", signed=True)
        if b in (0xD9, 0xDA, 0xDB):
            return self._str(self._uint(1 << (b - 0xD9)))
        if b in (0xDC, 0xDD):
            return [self.read(depth + 1) for _ in range(self._uint(2 if b == 0xDC else 4))]
        if b in (0xDE, 0xDF):
            return self._map(self._uint(2 if b == 0xDE else 4), depth)
        raise DecodeError(f"truncated or malformed msgpack: unsupported type byte 0x{b:02x} at {self.pos - 1}")

    def _str(self, n: int) -> str:
        try:
            return str(self._take(n), "utf-8")
        except UnicodeDecodeError as e:
            raise DecodeError(f"malformed msgpack: invalid utf-8 string: {e}") from e

    def _map(self, n: int, depth: int) -> Any:
        d: dict[Any, Any] = {}
        for _ in range(n):
            k = self.read(depth + 1)
            if not isinstance(k, (str, int)):
                raise DecodeError("malformed msgpack: map keys must be str or int")
            d[k] = self.read(depth + 1)
        return _object_hook(d) if self.arrays else d


@dataclass(frozen=True)
class ArraySpan:
    """Where one array's raw buffer lies inside an encoded message: ``path`` of field names from the message
    body (``("rgb", "head")``), dtype, shape, and the byte range ``[offset, offset + nbytes)`` of the payload."""

    path: tuple[str | int, ...]
    dtype: np.dtype[Any]
    shape: tuple[int, ...]
    offset: int
    nbytes: int


class _Bin:
    __slots__ = ("n", "offset")

    def __init__(self, offset: int, n: int) -> None:
        self.offset = offset
        self.n = n


class _SpanReader(_Reader):
    """Parses like ``_Reader`` but returns bins as positions and array maps as ``ArraySpan`` (path filled later)."""

    __slots__ = ()

    def _bin(self, n: int) -> Any:
        off = self.pos
        self._take(n)
        return _Bin(off, n)

    def _map(self, n: int, depth: int) -> Any:
        d: dict[Any, Any] = {}
        for _ in range(n):
            k = self.read(depth + 1)
            if not isinstance(k, (str, int)):
                raise DecodeError("malformed msgpack: map keys must be str or int")
            d[k] = self.read(depth + 1)
        if _ND not in d:
            return d
        data = d.get("data")
        if not isinstance(data, _Bin):
            raise DecodeError("array data must be binary")
        return _span_of(d, data)


def _span_of(d: dict[str, Any], data: _Bin) -> ArraySpan:
    try:
        dtype = np.dtype(d[_ND])
        shape = tuple(int(s) for s in d["shape"])
    except (KeyError, TypeError, ValueError) as e:
        raise DecodeError(f"malformed array header: {e}") from e
    if dtype.kind not in _KINDS or dtype.byteorder == ">":
        raise DecodeError(f"array dtype {dtype} is not allowed on the wire")
    if int(np.prod(shape, dtype=np.int64)) * dtype.itemsize != data.n:
        raise DecodeError(f"truncated array: shape {shape} {dtype} does not fill {data.n} bytes")
    return ArraySpan((), dtype, shape, data.offset, data.n)


def array_spans(payload: bytes | bytearray | memoryview) -> tuple[str, list[ArraySpan]]:
    """The schema name of an encoded message and the byte ranges of every array in it, in payload order
    (for storage that treats array buffers apart from the rest, ``recording.compact``)."""
    r = _SpanReader(memoryview(payload).cast("B"))
    env = r.read()
    if not isinstance(env, dict) or not isinstance(env.get("schema"), str) or not isinstance(env.get("msg"), dict):
        raise DecodeError("not a HoMMI envelope (expected keys 'schema', 'v', 'msg')")
    out: list[ArraySpan] = []

    def walk(node: Any, path: tuple[str | int, ...]) -> None:
        if isinstance(node, ArraySpan):
            out.append(ArraySpan(path, node.dtype, node.shape, node.offset, node.nbytes))
        elif isinstance(node, dict):
            for k, v in node.items():
                walk(v, (*path, k))
        elif isinstance(node, list):
            for i, v in enumerate(node):
                walk(v, (*path, i))

    walk(env["msg"], ())
    out.sort(key=lambda s: s.offset)
    return env["schema"], out


def _unpack(payload: bytes | bytearray | memoryview, arrays: bool = True) -> Any:
    if len(payload) < _ZERO_COPY_MIN:
        hook = _object_hook if arrays else None
        return msgpack.unpackb(payload, object_hook=hook, raw=False, strict_map_key=True)
    r = _Reader(memoryview(payload).cast("B") if isinstance(payload, memoryview) else memoryview(payload), arrays)
    out = r.read()
    if r.pos != len(r.buf):
        raise msgpack.ExtraData(out, b"")
    return out


def unpack_envelope(payload: bytes | bytearray | memoryview, *, arrays: bool = True) -> tuple[str, int, dict[str, Any]]:
    """Parse the envelope without validating the message body. ``arrays=False`` leaves every array as its wire
    map (``{"__nd__": dtype, "shape": [..], "data": <bytes or memoryview>}``, unchecked): for a caller that reads
    only scalar fields (the recorder: schema and time stamp), ~2-6x faster on small messages with many arrays."""
    try:
        env = _unpack(payload, arrays)
    except DecodeError:
        raise
    except msgpack.ExtraData as e:
        raise DecodeError("trailing bytes after the message") from e
    except (ValueError, msgpack.UnpackException, TypeError, UnicodeDecodeError) as e:
        raise DecodeError(f"truncated or malformed msgpack: {e}") from e
    if not isinstance(env, dict) or not {"schema", "v", "msg"} <= env.keys():
        raise DecodeError("not a HoMMI envelope (expected keys 'schema', 'v', 'msg')")
    schema, version, body = env["schema"], env["v"], env["msg"]
    if not isinstance(schema, str) or not isinstance(version, int) or not isinstance(body, dict):
        raise DecodeError("malformed envelope field types")
    return schema, version, body


def decode_arrays(node: Any) -> Any:
    """A body (or part of one) from ``unpack_envelope(arrays=False)`` with its arrays decoded exactly as
    ``unpack_envelope`` decodes them (checked, read-only views of the payload's bytes; ``DecodeError`` if not)."""
    if isinstance(node, dict):
        return _object_hook({k: decode_arrays(v) for k, v in node.items()})
    if isinstance(node, list):
        return [decode_arrays(v) for v in node]
    return node


def decode(payload: bytes | bytearray | memoryview, expected: type[M]) -> M:
    """Decode and validate a message of type ``expected``; raises ``DecodeError`` naming the bad field."""
    schema, version, body = unpack_envelope(payload)
    if schema != expected.SCHEMA:
        raise DecodeError(f"expected schema {expected.SCHEMA!r}, got {schema!r}", field="schema")
    return _validate(expected, version, body)


def decode_any(payload: bytes | bytearray | memoryview) -> Message:
    """Decode a message of any known schema."""
    schema, version, body = unpack_envelope(payload)
    cls = SCHEMAS.get(schema)
    if cls is None:
        raise DecodeError(f"unknown schema {schema!r}; known: {sorted(SCHEMAS)}", field="schema")
    return _validate(cls, version, body)


def _validate(cls: type[M], version: int, body: dict[str, Any]) -> M:
    if version != cls.VERSION:
        raise DecodeError(
            f"unknown schema version {version} for {cls.SCHEMA!r} (this build speaks v{cls.VERSION})",
            field="v",
        )
    try:
        return cls.model_validate(body, context={"wire": True})
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or cls.SCHEMA
        raise DecodeError(f"{err['msg']} ({cls.SCHEMA} v{version}, {len(e.errors())} error(s))", field=loc) from e


class Deferred(Generic[M]):
    """A received message of type ``schema`` whose envelope and named scalar fields were checked on arrival
    (``defer``) and whose full decode and validation run on first use (``get``), once: for a stream whose messages
    are mostly never used (the bridge keeps the sim's 100 Hz SceneObjects for requests that use a few of them).

    ``fields`` holds the scalar fields read on arrival, each an ``int`` >= 0 or a ``bool`` (checked, and validated
    again by ``get``): enough to index and route a message, never a value to act on before ``get``. ``on_error``
    is told the error of a payload that fails validation (every ``get`` of it raises that ``DecodeError``)."""

    __slots__ = ("_error", "_msg", "fields", "on_error", "payload", "schema")

    def __init__(
        self,
        payload: bytes,
        schema: type[M],
        fields: dict[str, int | bool],
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        self.payload = payload
        self.schema = schema
        self.fields = fields
        self.on_error = on_error
        self._msg: M | None = None
        self._error: DecodeError | None = None

    def get(self) -> M:
        """The decoded, validated message (``DecodeError`` if it is not valid; ``on_error`` hears of it once)."""
        if self._msg is not None:
            return self._msg
        if self._error is None:
            try:
                self._msg = decode(self.payload, self.schema)
                return self._msg
            except DecodeError as e:
                self._error = e
                if self.on_error is not None:
                    self.on_error(str(e))
        raise self._error


def defer(payload: bytes, expected: type[M], fields: tuple[str, ...]) -> Deferred[M]:
    """Check the envelope (schema, version) and read ``fields`` (each must be an int >= 0 or a bool); the body's
    validation waits for ``Deferred.get``. ``DecodeError`` if the envelope or a field is wrong."""
    schema, version, body = unpack_envelope(payload, arrays=False)
    if schema != expected.SCHEMA:
        raise DecodeError(f"expected schema {expected.SCHEMA!r}, got {schema!r}", field="schema")
    if version != expected.VERSION:
        raise DecodeError(
            f"unknown schema version {version} for {expected.SCHEMA!r} (this build speaks v{expected.VERSION})",
            field="v",
        )
    out: dict[str, int | bool] = {}
    for f in fields:
        v = body.get(f)
        if not (type(v) is bool or (type(v) is int and v >= 0)):
            got = type(v).__name__
            raise DecodeError(f"{f}: expected an int >= 0 or a bool, got {got} ({expected.SCHEMA})", field=f)
        out[f] = v
    return Deferred(payload, expected, out)
