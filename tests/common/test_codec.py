"""Round trip of every message type and rejection of each kind of bad input, error text checked."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest
from pydantic import BaseModel

from common import codec
from common.errors import DecodeError
from common.schemas import ALL_MESSAGES, CameraFrame, RobotCommand, RobotState
from tests.messages import examples


def _equal(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and a.shape == b.shape and np.array_equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))  # type: ignore[arg-type]
    if isinstance(a, BaseModel):
        return type(a) is type(b) and all(_equal(getattr(a, k), getattr(b, k)) for k in type(a).model_fields)
    return a == b


@pytest.mark.parametrize("name", sorted(examples()))
def test_round_trip(name: str) -> None:
    msg = examples()[name]
    out = codec.decode(codec.encode(msg), type(msg))
    assert _equal(msg, out)
    assert _equal(msg, codec.decode_any(codec.encode(msg)))


def test_every_message_type_has_an_example() -> None:
    covered = {type(m) for m in examples().values()}
    assert covered == set(ALL_MESSAGES)


def test_decoded_arrays_are_zero_copy_read_only_views() -> None:
    msg = examples()["CameraFrame"]
    payload = codec.encode(msg)
    out = codec.decode(payload, CameraFrame)
    assert not out.data.flags.writeable
    assert not out.data.flags.owndata  # a view on the received buffer, not a copy


def _body(name: str) -> tuple[dict, bytes]:
    payload = codec.encode(examples()[name])
    return msgpack.unpackb(payload, raw=False), payload


def _repack(env: dict) -> bytes:
    return msgpack.packb(env, use_bin_type=True)


def _nd(a: np.ndarray) -> dict:
    return {"__nd__": a.dtype.str, "shape": list(a.shape), "data": a.tobytes()}


def test_rejects_nan_with_field_name() -> None:
    env, _ = _body("RobotState")
    env["msg"]["q"] = _nd(np.full(22, np.nan))
    with pytest.raises(DecodeError, match=r"^q: contains NaN or inf"):
        codec.decode(_repack(env), RobotState)


def test_rejects_inf_in_nested_pose() -> None:
    env, _ = _body("RobotState")
    env["msg"]["ee_left"] = _nd(np.array([np.inf, 0, 0, 1, 0, 0, 0.0]))
    with pytest.raises(DecodeError, match=r"^ee_left: contains NaN or inf"):
        codec.decode(_repack(env), RobotState)


def test_rejects_wrong_shape() -> None:
    env, _ = _body("RobotCommand")
    env["msg"]["base_velocity"] = _nd(np.zeros(4))
    with pytest.raises(DecodeError, match=r"^base_velocity: expected shape \(3\), got \(4,\)"):
        codec.decode(_repack(env), RobotCommand)


def test_rejects_length_mismatch_against_joint_names() -> None:
    env, _ = _body("RobotCommand")
    env["msg"]["q"] = _nd(np.zeros(5))
    with pytest.raises(DecodeError, match=r"q: expected 22 values for 22 joint names"):
        codec.decode(_repack(env), RobotCommand)


def test_rejects_wrong_dtype_on_the_wire() -> None:
    env, _ = _body("RobotState")
    env["msg"]["q"] = _nd(np.zeros(22, np.float32))
    with pytest.raises(DecodeError, match=r"^q: expected dtype float64, got float32"):
        codec.decode(_repack(env), RobotState)


def test_rejects_payload_not_matching_encoding() -> None:
    env, _ = _body("CameraFrame")
    env["msg"]["data"] = _nd(np.zeros((6, 8, 3), np.float32))
    with pytest.raises(DecodeError, match=r"encoding 'rgb8' needs uint8"):
        codec.decode(_repack(env), CameraFrame)


def test_rejects_unknown_schema_version() -> None:
    env, _ = _body("RobotState")
    env["v"] = 99
    with pytest.raises(DecodeError, match=r"^v: unknown schema version 99 for 'RobotState' \(this build speaks v1\)"):
        codec.decode(_repack(env), RobotState)


def test_rejects_other_schema() -> None:
    _, payload = _body("RobotCommand")
    with pytest.raises(DecodeError, match=r"^schema: expected schema 'RobotState', got 'RobotCommand'"):
        codec.decode(payload, RobotState)


def test_rejects_unknown_schema_name() -> None:
    env, _ = _body("Clock")
    env["schema"] = "Nope"
    with pytest.raises(DecodeError, match=r"unknown schema 'Nope'"):
        codec.decode_any(_repack(env))


@pytest.mark.parametrize("cut", [1, 10, 100, 500])
def test_rejects_truncated_payload(cut: int) -> None:
    _, payload = _body("CameraFrame")
    with pytest.raises(DecodeError, match=r"truncated"):
        codec.decode(payload[:-cut], CameraFrame)


def test_rejects_array_with_too_few_bytes() -> None:
    env, _ = _body("RobotState")
    env["msg"]["q"] = {"__nd__": "<f8", "shape": [22], "data": b"\x00" * 100}
    with pytest.raises(DecodeError, match=r"truncated array: shape \(22,\) float64 needs 176 bytes, got 100"):
        codec.decode(_repack(env), RobotState)


def test_rejects_object_and_big_endian_dtypes() -> None:
    env, _ = _body("RobotState")
    env["msg"]["q"] = {"__nd__": "|O", "shape": [1], "data": b"\x00" * 8}
    with pytest.raises(DecodeError, match=r"not allowed on the wire"):
        codec.decode(_repack(env), RobotState)
    env["msg"]["q"] = {"__nd__": ">f8", "shape": [22], "data": b"\x00" * 176}
    with pytest.raises(DecodeError, match=r"not allowed on the wire"):
        codec.decode(_repack(env), RobotState)


@pytest.mark.parametrize(
    ("header", "error"),
    [
        ({"shape": [-1, 2], "data": b""}, r"invalid array shape"),
        ({"shape": [1] * 9, "data": b"\x00" * 8}, r"invalid array shape"),
        ({"shape": [2, 2], "data": b"\x00" * 24}, r"truncated array: shape \(2, 2\) float64 needs 32 bytes, got 24"),
        ({"shape": [2, 2], "data": [0, 1]}, r"array data must be binary"),
        ({"shape": "22", "data": b"\x00" * 16}, r"truncated array"),
        ({"shape": [None], "data": b"\x00" * 8}, r"malformed array header"),
        ({"data": b"\x00" * 8}, r"malformed array header"),
        ({"shape": [1]}, r"malformed array header"),
    ],
)
def test_rejects_bad_array_headers_with_a_cached_dtype(header: dict, error: str) -> None:
    """A dtype seen before takes the decoder's fast path; every bad header still gets its error."""
    codec.decode(codec.encode(examples()["RobotState"]), RobotState)  # '<f8' is now cached
    assert "<f8" in codec._DTYPES
    with pytest.raises(DecodeError, match=error):
        codec._object_hook({"__nd__": "<f8", **header})


def test_fast_and_slow_array_paths_agree() -> None:
    """Shapes the fast path takes (0-d, empty, multi-dim; bools in the shape go the slow way) decode as before."""
    codec.decode(codec.encode(examples()["RobotState"]), RobotState)
    for shape in ([], [0], [7], [True], [3, 0, 2], [2, 3], [True, 2]):
        n = 8 * int(np.prod(shape, dtype=np.int64))
        for data in (bytes(i % 251 for i in range(n)), memoryview(bytes(n))):
            d = {"__nd__": "<f8", "shape": shape, "data": data}
            fast, slow = codec._object_hook(d), codec._array_slow(d)
            assert fast.shape == slow.shape == tuple(int(s) for s in shape)
            assert fast.dtype == slow.dtype and fast.tobytes() == slow.tobytes() and not fast.flags.writeable
    # a null dtype name takes the slow path, as it always did
    d = {"__nd__": None, "shape": [1], "data": bytes(8)}
    assert codec._object_hook(d).tobytes() == codec._array_slow(d).tobytes()
    assert codec._object_hook({"x": 1}) == {"x": 1}


def test_rejects_extra_and_missing_fields() -> None:
    env, _ = _body("Clock")
    env["msg"]["bogus"] = 1
    with pytest.raises(DecodeError, match=r"^bogus: Extra inputs are not permitted"):
        codec.decode_any(_repack(env))
    env, _ = _body("Clock")
    del env["msg"]["t_ns"]
    with pytest.raises(DecodeError, match=r"^t_ns: Field required"):
        codec.decode_any(_repack(env))


def test_rejects_non_unit_quaternion() -> None:
    env, _ = _body("RobotState")
    env["msg"]["base_pose"] = _nd(np.array([0, 0, 0, 2.0, 0, 0, 0]))
    with pytest.raises(DecodeError, match=r"^base_pose: quaternion .* must have unit norm"):
        codec.decode(_repack(env), RobotState)


def test_rejects_garbage_and_non_envelopes() -> None:
    with pytest.raises(DecodeError):
        codec.decode(b"\xc1\xff\x00garbage", RobotState)
    with pytest.raises(DecodeError, match="not a HoMMI envelope"):
        codec.decode(msgpack.packb([1, 2, 3]), RobotState)


def test_encoder_refuses_object_arrays() -> None:
    with pytest.raises(TypeError, match="cannot go on the wire"):
        codec.msgpack.packb(np.array([object()]), default=codec._default)


def test_empty_arrays_round_trip() -> None:
    from common.schemas import ActionChunk

    msg = ActionChunk(
        client_id="b",
        request_id=1,
        model_id="m",
        anchor_ns=1,
        dt_ns=1,
        actions=np.zeros((0, 23)),
        status="error",
        error="boom",
    )
    out = codec.decode(codec.encode(msg), ActionChunk)
    assert out.actions.shape == (0, 23) and out.status == "error" and out.error == "boom"


@pytest.mark.parametrize("name", sorted(examples()))
def test_array_spans_locate_every_array_buffer(name: str) -> None:
    msg = examples()[name]
    payload = codec.encode(msg)
    schema, spans = codec.array_spans(payload)
    assert schema == msg.SCHEMA
    for s in spans:
        node: object = msg
        for p in s.path:
            node = node[p] if isinstance(node, (dict, list, tuple)) else getattr(node, str(p))  # type: ignore[index]
        a = np.asarray(node)
        assert (s.dtype, s.shape, s.nbytes) == (a.dtype, a.shape, a.nbytes)
        assert payload[s.offset : s.offset + s.nbytes] == a.tobytes()
    assert [s.offset for s in spans] == sorted(s.offset for s in spans)


def test_array_spans_reject_what_decode_rejects() -> None:
    frame = examples()["CameraFrame"]
    bad = codec.encode(frame).replace(b"|u1", b"|O8")
    with pytest.raises(DecodeError, match="not allowed"):
        codec.array_spans(bad)
    with pytest.raises(DecodeError):
        codec.array_spans(codec.encode(frame)[:-7])
    with pytest.raises(DecodeError, match="envelope"):
        codec.array_spans(msgpack.packb([1, 2]))


@pytest.mark.parametrize("name", sorted(examples()))
def test_envelope_without_arrays_gives_the_same_scalars(name: str) -> None:
    """``unpack_envelope(arrays=False)`` (the recorder's fast path) leaves arrays as their wire maps and gives
    every other field as the full parse does, for small (msgpack) and big (zero-copy reader) payloads."""
    payload = codec.encode(examples()[name])
    schema, v, body = codec.unpack_envelope(payload)
    schema2, v2, raw = codec.unpack_envelope(payload, arrays=False)
    assert (schema2, v2) == (schema, v) and raw.keys() == body.keys()

    def same(a: object, b: object) -> None:
        if isinstance(a, np.ndarray):
            assert isinstance(b, dict) and b["__nd__"] == a.dtype.str and b["shape"] == list(a.shape)
            assert bytes(b["data"]) == a.tobytes()
        elif isinstance(a, dict):
            assert isinstance(b, dict) and a.keys() == b.keys()
            for k in a:
                same(a[k], b[k])
        elif isinstance(a, list):
            assert isinstance(b, list) and len(a) == len(b)
            for x, y in zip(a, b, strict=True):
                same(x, y)
        else:
            assert a == b and type(a) is type(b)

    same(body, raw)
    arrays = codec.decode_arrays(raw)  # and decoded afterwards: what the full parse gives

    def views(a: object, b: object) -> None:
        if isinstance(a, np.ndarray):
            assert (
                isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
            )
            assert not b.flags.writeable
        elif isinstance(a, dict):
            for k in a:
                views(a[k], b[k])  # type: ignore[index]
        elif isinstance(a, list):
            for x, y in zip(a, b, strict=True):  # type: ignore[call-overload]
                views(x, y)

    views(body, arrays)


def test_envelope_without_arrays_of_a_big_payload_and_bad_input() -> None:
    frame = examples()["CameraFrame"].model_copy(update={"data": np.zeros((160, 160, 3), np.uint8)})
    big = codec.encode(frame)
    assert len(big) >= codec._ZERO_COPY_MIN
    _, _, raw = codec.unpack_envelope(big, arrays=False)
    assert isinstance(raw["data"]["data"], memoryview) and len(raw["data"]["data"]) == 160 * 160 * 3
    for bad in (b"\x93\x01\x02", big[:-1], b"\xc1"):
        with pytest.raises(DecodeError):
            codec.unpack_envelope(bad, arrays=False)
    raw["data"]["shape"] = [160, 160, 4]  # an array map that does not hold its shape: what the full parse rejects
    with pytest.raises(DecodeError, match="truncated array"):
        codec.decode_arrays(raw)


def test_deferred_reads_its_fields_on_arrival_and_validates_once_on_use() -> None:
    msg = examples()["RobotState"]
    d = codec.defer(codec.encode(msg), RobotState, ("seq", "capture_ns"))
    assert d.fields == {"seq": msg.seq, "capture_ns": msg.capture_ns}
    got = d.get()
    assert _equal(got, msg) and d.get() is got


@pytest.mark.parametrize(
    ("payload", "fields", "error"),
    [
        (codec.encode, ("seq", "nope"), "nope: expected an int >= 0 or a bool, got NoneType"),
        (lambda m: codec.encode(m.model_copy(update={"seq": -3})), ("seq",), "seq: expected an int >= 0"),
        (lambda m: codec.encode(examples()["RobotCommand"]), ("seq",), "expected schema 'RobotState'"),
        (lambda m: b"\x93\x01\x02\x03", ("seq",), "not a HoMMI envelope"),
    ],
)
def test_defer_rejects_a_bad_envelope_or_field_at_once(payload, fields, error) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(DecodeError, match=error):
        codec.defer(payload(examples()["RobotState"]), RobotState, fields)


def test_deferred_invalid_body_raises_on_every_use_and_reports_once() -> None:
    bad = examples()["RobotState"].model_copy(update={"mode": "flying"})  # model_copy does not validate
    d = codec.defer(codec.encode(bad), RobotState, ("seq",))
    errors: list[str] = []
    d.on_error = errors.append
    for _ in range(2):
        with pytest.raises(DecodeError, match="mode"):
            d.get()
    assert len(errors) == 1 and "mode" in errors[0]
