"""msgpack codec for ``common.schemas`` messages; no pickle anywhere.

Envelope: a msgpack map ``{"schema": str, "v": int, "msg": {...fields}}``. A numpy array is a map
``{"__nd__": dtype_str, "shape": [..], "data": <bin raw little-endian buffer>}``; decoding wraps the received
bytes with ``np.frombuffer`` (no copy), so **decoded arrays are read-only** views: copy before mutating.
Only bool, integer and float dtypes are accepted (no object, void or complex).
"""

from __future__ import annotations

from typing import Any, TypeVar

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
        a = obj if obj.dtype.byteorder in "=|<" and obj.flags.c_contiguous else np.ascontiguousarray(obj, obj.dtype.newbyteorder("<"))
        data = memoryview(a).cast("B") if a.size else b""
        return {_ND: a.dtype.str, "shape": list(a.shape), "data": data}
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode {type(obj).__name__}")


def _object_hook(d: dict[str, Any]) -> Any:
    if _ND not in d:
        return d
    try:
        dtype = np.dtype(d[_ND])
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
    n = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize
    if len(data) != n:
        raise DecodeError(f"truncated array: shape {shape} {dtype} needs {n} bytes, got {len(data)}")
    return np.frombuffer(data, dtype=dtype).reshape(shape)


def encode(msg: Message) -> bytes:
    """Serialise a message with its schema envelope."""
    return msgpack.packb(
        {"schema": msg.SCHEMA, "v": msg.VERSION, "msg": _to_wire(msg)}, default=_default, use_bin_type=True
    )


def unpack_envelope(payload: bytes | bytearray | memoryview) -> tuple[str, int, dict[str, Any]]:
    """Parse the envelope without validating the message body."""
    try:
        env = msgpack.unpackb(payload, object_hook=_object_hook, raw=False, strict_map_key=True)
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
            f"unknown schema version {version} for {cls.SCHEMA!r} (this build speaks v{cls.VERSION})", field="v"
        )
    try:
        return cls.model_validate(body, context={"wire": True})
    except ValidationError as e:
        err = e.errors()[0]
        loc = ".".join(str(p) for p in err["loc"]) or cls.SCHEMA
        raise DecodeError(f"{err['msg']} ({cls.SCHEMA} v{version}, {len(e.errors())} error(s))", field=loc) from e
