"""MCAP writing and reading without zenoh: channels, times, metadata, and files cut short at any byte."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.records import Message as McapMessage
from mcap.stream_reader import breakup_chunk

from common import codec
from common.schemas import RobotState
from recording.reader import RecordingError, RecordingReader
from tests.replay.synth import KEYS, lockstep_items, write

pytestmark = pytest.mark.replay


class NonSeekable(io.RawIOBase):
    """A pipe-like stream: read only, no seek, no tell (what a non-seeking reader must cope with)."""

    def __init__(self, data: bytes) -> None:
        self._b = io.BytesIO(data)

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return False

    def readinto(self, buf) -> int:  # type: ignore[no-untyped-def, override]
        chunk = self._b.read(len(buf))
        buf[: len(chunk)] = chunk
        return len(chunk)


def test_channels_times_and_metadata_round_trip(tmp_path: Path) -> None:
    items = lockstep_items(20)
    path = write(tmp_path / "a.mcap", items)
    r = RecordingReader(path)
    msgs = r.scan()
    assert r.complete and not r.truncated
    assert [m.data for m in msgs] == [codec.encode(m) for _, m, _ in items]
    assert [m.log_time for m in msgs] == [t for *_, t in items]
    by_topic = {ch.topic: ch for ch in r.channels.values()}
    st = by_topic[KEYS.robot_state]
    assert st.message_encoding == "msgpack" and st.schema == "RobotState" and st.schema_version == 1
    assert st.metadata["zenoh_encoding"] == "application/msgpack"
    frames = [m for m in msgs if m.schema == "CameraFrame"]
    # publish time = capture time (not the delivery time, not the log time)
    assert all(m.publish_time == codec.decode_any(m.data).capture_ns for m in frames)  # type: ignore[attr-defined]
    states = [codec.decode(m.data, RobotState) for m in msgs if m.topic == KEYS.robot_state]
    assert [m.publish_time for m in msgs if m.topic == KEYS.robot_state] == [s.capture_ns for s in states]
    assert r.metadata["hommi"]["robot_id"] == "rby1"
    # the file is a standard indexed MCAP too (the library's seeking reader agrees)
    with open(path, "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) == len(items)


def test_messages_without_an_envelope_are_kept_with_an_empty_schema(tmp_path: Path) -> None:
    path = write(tmp_path / "b.mcap", [("hommi/@v1/rby1/odd", b"\x93\x01\x02\x03", 7)])
    (m,) = RecordingReader(path).scan()
    assert m.schema == "" and m.data == b"\x93\x01\x02\x03" and m.publish_time == 7 == m.log_time


def _chunk_ends(data: bytes) -> list[tuple[int, int]]:
    """(end offset of each chunk record, messages in it), from the file's own index."""
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None
    out = []
    for ci in summary.chunk_indexes:
        body = data[ci.chunk_start_offset + 9 : ci.chunk_start_offset + ci.chunk_length]  # opcode + length first
        chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        n = sum(isinstance(r, McapMessage) for r in breakup_chunk(chunk))
        out.append((ci.chunk_start_offset + ci.chunk_length, n))
    return out


def test_a_file_cut_anywhere_reads_back_every_whole_chunk_with_a_non_seeking_reader(tmp_path: Path) -> None:
    items = lockstep_items(120)  # ~50 KB of small messages, log times strictly increasing per step
    full = write(tmp_path / "full.mcap", items, chunk_bytes=64 * 1024 // 8).read_bytes()
    expected_all = [codec.encode(m) for _, m, _ in items]
    ends = _chunk_ends(full)
    assert len(ends) >= 5, "the test needs several chunks"
    rng = np.random.default_rng(0)
    cuts = {int(c) for c in rng.integers(0, len(full), 60)}
    for end, _ in ends:
        cuts |= {end - 1, end, end + 1}
    cuts |= {0, 1, 7, 8, 9, len(full) - 1}
    for cut in sorted(c for c in cuts if 0 <= c < len(full)):
        data = full[:cut]
        r = RecordingReader(tmp_path / "cut.mcap", opener=lambda d=data: NonSeekable(d))  # type: ignore[misc, arg-type]
        if cut < 8 + 9:  # magic + header record not complete: not an MCAP file yet
            with pytest.raises(RecordingError):
                r.scan()
            continue
        got = [m.data for m in r.scan()]
        whole = sum(n for end, n in ends if end <= cut)
        assert got == expected_all[:whole], f"cut at byte {cut}: {len(got)} messages, expected {whole}"
        assert r.truncated  # (the footer may still have been read when only the closing magic is cut)


def test_not_an_mcap_file_is_a_clear_error(tmp_path: Path) -> None:
    p = tmp_path / "x.mcap"
    p.write_bytes(b"hello world, not mcap at all")
    with pytest.raises(RecordingError, match="not an MCAP file"):
        RecordingReader(p).scan()
    with pytest.raises(RecordingError, match="does not exist"):
        RecordingReader(tmp_path / "missing.mcap")


def _chunks(path: Path) -> list[Chunk]:
    from mcap.stream_reader import StreamReader

    with open(path, "rb") as f:
        return [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]


def test_zstd_chunks_use_the_writers_level_a_chunk_wide_window_and_a_frame_checksum(tmp_path: Path) -> None:
    import zstandard

    from recording.writer import ZSTD_LEVEL, RecordingWriter

    items = lockstep_items(60)
    # raw 600 kB payloads: a 4 MiB chunk holds 7 of them, and its window must span it (zstd's default at level 2
    # is 2 MB, which finds no repeat between two frames of one camera a frame set apart)
    rng = np.random.default_rng(0)
    big = [(KEYS.robot_state, bytes(rng.integers(0, 4, 600_000, dtype=np.uint8)), i) for i in range(8)]
    path = write(tmp_path / "z.mcap", [*items, *big], chunk_bytes=4 << 20, zstd_level=2)
    chunks = _chunks(path)
    assert chunks and all(c.compression == "zstd" for c in chunks)
    for c in chunks:
        p = zstandard.get_frame_parameters(c.data)
        assert p.has_checksum and p.window_size >= min(4 << 20, c.uncompressed_size)
        assert c.uncompressed_crc == 0  # MCAP's CRC is left out: the zstd frame checksum stands in for it
    assert max(c.uncompressed_size for c in chunks) >= 4 << 20
    back = [m.data for m in RecordingReader(path).messages()]
    assert back == [codec.encode(m) for _, m, _ in items] + [b for _, b, _ in big]
    # lz4 and uncompressed chunks keep MCAP's CRC
    plain = write(tmp_path / "n.mcap", items, compression="none")
    assert all(c.uncompressed_crc != 0 for c in _chunks(plain))
    # the level is the writer's own: outside a RecordingWriter's chunk, zstandard.compress is the library's
    import mcap.writer as mw

    data = b"abc" * 1000
    assert mw.zstandard.compress(data) == zstandard.compress(data)
    # the recorder's level is validated by its config, and reaches its writer
    from services.recorder.config import RecorderConfig

    with pytest.raises(ValueError, match="zstd_level"):
        RecorderConfig(zstd_level=99)
    assert RecorderConfig().zstd_level == -10 == ZSTD_LEVEL
    RecordingWriter(tmp_path / "fast.mcap", zstd_level=-3).close()
    RecordingWriter(tmp_path / "faster.mcap", zstd_level=-50).close()


def test_a_flipped_byte_in_a_zstd_chunk_is_reported_never_returned_as_other_bytes(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    payloads = [bytes(rng.integers(0, 4, 20_000, dtype=np.uint8)) for _ in range(40)]
    from recording.writer import Received, RecordingWriter

    w = RecordingWriter(tmp_path / "a.mcap", chunk_bytes=64 * 1024)
    for i, b in enumerate(payloads):
        w.add(Received("k", b, i))
    w.close()
    data = (tmp_path / "a.mcap").read_bytes()
    c = _chunks(tmp_path / "a.mcap")[1]
    at = data.index(c.data) + len(c.data) // 2
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(data[:at] + bytes([data[at] ^ 0x40]) + data[at + 1 :])
    r = RecordingReader(bad)
    back = [m.data for m in r.messages()]
    assert r.truncated and "corrupt" in r.error
    assert back == payloads[: len(back)] and len(back) < len(payloads)


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_the_writers_chunk_builder_writes_the_librarys_bytes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, compression: str
) -> None:
    """recording.writer builds chunks itself (one buffer, one pack per message); the file is byte for byte what
    mcap's own ChunkBuilder writes, chunk boundaries, indexes and summary included."""
    from recording import writer

    items = lockstep_items(60)
    ours = write(tmp_path / "ours.mcap", items, compression=compression, chunk_bytes=64 * 1024)
    seen: list[object] = []
    monkeypatch.setattr(writer, "_install_chunk_builder", lambda w, capacity: seen.append(w))
    lib = write(tmp_path / "lib.mcap", items, compression=compression, chunk_bytes=64 * 1024)
    assert seen  # the library's builder wrote lib.mcap
    a, b = ours.read_bytes(), lib.read_bytes()
    assert RecordingReader(ours).scan() and a == b
    assert sum(1 for rec in make_reader(io.BytesIO(a)).iter_messages()) == len(items)


def test_the_chunk_builder_grows_past_its_capacity_and_is_reused_after_a_chunk() -> None:
    from mcap._chunk_builder import ChunkBuilder

    from recording.writer import _ChunkBuilder

    ours, lib = _ChunkBuilder(16), ChunkBuilder()  # 16 bytes: the first message already outgrows it
    msgs = [
        McapMessage(channel_id=1 + i % 2, log_time=100 - i % 7, data=bytes([i]) * (i * 7), publish_time=i, sequence=i)
        for i in range(14)
    ]
    for part in (msgs[:6], msgs[6:]):  # two chunks: the second reuses the buffer
        for m in part:
            ours.add_message(m)
            lib.add_message(m)
        assert ours.count == lib.count and ours.num_messages == lib.num_messages == len(part)
        assert (ours.message_start_time, ours.message_end_time) == (lib.message_start_time, lib.message_end_time)
        assert {k: v.records for k, v in ours.message_indices.items()} == {
            k: v.records for k, v in lib.message_indices.items()
        }
        assert bytes(ours.end()) == lib.end()
        ours.reset()
        lib.reset()
