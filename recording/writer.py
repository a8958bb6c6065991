"""MCAP writing of recorded samples (no zenoh here): one channel per key, msgpack, chunked and flushed.

- Channel: topic = the zenoh key, message encoding ``msgpack``, ``schema_id`` 0; the channel metadata holds the
  envelope's schema name and version (``schema``, ``schema_version``) and the zenoh encoding. A key whose payloads
  are not HoMMI envelopes gets ``schema`` = "" (the bytes are still recorded). Only the envelope and its scalars
  are parsed (``codec.unpack_envelope(arrays=False)``), and the arrays too for the schemas compaction reads, so an
  envelope whose arrays are malformed is recorded under its schema unless it is one of those. A key that changes
  schema gets one channel per (key, schema, version).
- Message: ``log_time`` = receive time (robot clock of the recording host), ``publish_time`` = the message's own
  capture/stamp time (``recording.stamps``), ``sequence`` = per-channel counter.
- Compact storage (``compact=True``, the default): depth and pointmap buffers delta-coded, observation-window
  images as references to the camera frames recorded just before (``recording.compact``); such messages go to a
  channel of their own with message encoding ``x-hommi-compact`` and metadata ``storage`` = ``compact/1``, and
  ``recording.reader`` gives back the original bytes.
- Chunk compression: zstd at ``zstd_level`` (default -10) with a window as large as a chunk (``chunk_bytes``, at
  most 2^27): consecutive frames of one camera lie a frame set apart in a chunk (head RGB, depth, wrists: ~2 MB),
  beyond zstd's default 2 MB window at levels <= 3, so the large window finds the repeats between them. The
  recorder's CPU, not the file size, is the binding goal (issue 17: <= 20 MB/s at <= 0.3 core), so the default is
  a fast level. Measured on the default deployment's stream mix at its configured rates (2 loaded cores): the
  chunks compressed again (43.7 MB/s in; min of 6) at -3 give 9.7 MB/s for 0.109 core, -7 11.5 MB/s / 0.095,
  -10 12.6 / 0.087, -20 15.0 / 0.073 (the library default, level 3 with its 2 MB window: 7.8 MB/s at ~0.24);
  the live recorder (``record_deployment_live``, 3 alternated rounds, load 3.4-4.4) used 0.30-0.36 core at -3,
  0.275-0.293 at -10 and 0.28 at -20, so -10 is the level that keeps it under 0.3 core. Each zstd frame carries
  its content checksum (XXH64, checked on every decompression), and MCAP's chunk CRC (zlib CRC-32 of the
  uncompressed chunk, 6 % of the recorder's CPU, never checked by ``recording.reader``) is then left out (0 = not
  computed, in the MCAP spec); with ``lz4`` or ``none`` it is written as before.
- Chunks end when they hold ``chunk_bytes`` or are ``chunk_max_s`` old; each one is written and the file flushed
  (optionally fsynced) at once, so a killed recorder loses at most the chunk in progress and a file cut short reads
  back up to its last whole chunk (``recording.reader``).
"""

from __future__ import annotations

import contextlib
import logging
import os
import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Literal

import mcap.writer as mcap_writer
from mcap._chunk_builder import ChunkBuilder
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import Channel, Message, MessageIndex, Schema
from mcap.well_known import MessageEncoding
from mcap.writer import CompressionType, Writer

from common import codec
from common.errors import ConfigError, DecodeError
from recording import stamps
from recording.compact import FORMAT, MESSAGE_ENCODING, Compactor
from recording.compact import SCHEMAS as COMPACT_SCHEMAS

PROFILE = "hommi"
_COMPRESSION = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}
#: MCAP's per-chunk size test is ours (we finalize chunks ourselves): never let the library do it.
_NEVER = 1 << 62
log = logging.getLogger("hommi.recording")
_warned_no_shim: list[bool] = []  # the warning below, once per process
_warned_no_builder: list[bool] = []  # and this one
ZSTD_LEVEL = -10  # the default chunk compression level (module docstring: measured)
_MAX_WINDOW_LOG = 27  # 128 MiB: what zstd decoders accept without a flag (zstd's ZSTD_WINDOWLOG_LIMIT_DEFAULT)


class _ZstdShim:
    """Stands in for the ``zstandard`` module inside ``mcap.writer``, which compresses a chunk with
    ``zstandard.compress(data)`` (level 3, default window, no way to pass parameters): while a ``RecordingWriter``
    finalizes a chunk (``tuned``), its own compressor is used; any other caller gets ``zstandard.compress``."""

    def __init__(self, module: object) -> None:
        self._module = module
        self._local = threading.local()

    def __getattr__(self, name: str) -> object:
        return getattr(self._module, name)

    def compress(self, data: bytes, *args: object, **kw: object) -> bytes:
        c = getattr(self._local, "compressor", None)
        if c is None or args or kw:
            return self._module.compress(data, *args, **kw)  # type: ignore[attr-defined, no-any-return]
        return c.compress(data)  # type: ignore[no-any-return]

    @contextlib.contextmanager
    def tuned(self, compressor: object) -> Iterator[None]:
        prev = getattr(self._local, "compressor", None)
        self._local.compressor = compressor
        try:
            yield
        finally:
            self._local.compressor = prev


def _zstd_shim() -> _ZstdShim | None:
    """The shim installed in ``mcap.writer`` (once), or None where that module has no ``zstandard`` global (another
    mcap version: chunks are then compressed with the library's default parameters)."""
    mod = getattr(mcap_writer, "zstandard", None)
    if mod is None:
        if not _warned_no_shim:
            _warned_no_shim.append(True)
            log.warning(
                "this mcap version compresses chunks without a module-level zstandard: zstd_level and the chunk-wide "
                "window do not apply, chunks use mcap's defaults (level 3, 2 MB window) and its CRC",
                extra={"mcap_writer": getattr(mcap_writer, "__file__", "?")},
            )
        return None
    if not isinstance(mod, _ZstdShim):
        mod = _ZstdShim(mod)
        mcap_writer.zstandard = mod  # type: ignore[attr-defined]
    return mod


_MESSAGE = struct.Struct("<BQHIQQ")  # a Message record's head: opcode, length, channel, sequence, log, publish time


class _ChunkBuilder:
    """Stands in for ``mcap``'s ``ChunkBuilder`` inside its ``Writer`` (the same records, byte for byte): a message
    record is one struct pack and one copy of the payload into a buffer kept from chunk to chunk, and the chunk is
    handed to the compressor as a view of it, where mcap's builder makes seven writes into a ``BytesIO`` per
    message and copies the chunk out of it (~0.03 core of the recorder at the deployment's rates, issue 17)."""

    def __init__(self, capacity: int) -> None:
        self._buf = bytearray(capacity)
        self._pos = 0
        self.message_indices: dict[int, MessageIndex] = {}
        self.message_start_time = 0
        self.message_end_time = 0
        self.num_messages = 0

    @property
    def count(self) -> int:
        return self._pos

    def _append(self, data: bytes | bytearray | memoryview) -> None:
        end = self._pos + len(data)
        if end > len(self._buf):
            grown = bytearray(max(end, 2 * len(self._buf)))
            grown[: self._pos] = memoryview(self._buf)[: self._pos]
            self._buf = grown
        self._buf[self._pos : end] = data
        self._pos = end

    def _record(self, record: Channel | Schema) -> None:
        rb = RecordBuilder()
        record.write(rb)
        self._append(rb.end())

    def add_channel(self, channel: Channel) -> None:
        self._record(channel)

    def add_schema(self, schema: Schema) -> None:
        self._record(schema)

    def add_message(self, message: Message) -> None:
        t = message.log_time
        if self.num_messages == 0:
            self.message_start_time = self.message_end_time = t
        else:
            self.message_start_time = min(self.message_start_time, t)
            self.message_end_time = max(self.message_end_time, t)
        index = self.message_indices.get(message.channel_id)
        if index is None:
            index = self.message_indices[message.channel_id] = MessageIndex(channel_id=message.channel_id, records=[])
        index.records.append((t, self._pos))
        self.num_messages += 1
        data = message.data
        head = _MESSAGE.pack(
            Opcode.MESSAGE, 22 + len(data), message.channel_id, message.sequence, t, message.publish_time
        )
        self._append(head)
        self._append(data)

    def end(self) -> memoryview:
        """The chunk's records: a view, valid until ``reset`` (mcap compresses or writes it before that)."""
        return memoryview(self._buf)[: self._pos]

    def reset(self) -> None:
        self.message_indices = {}
        self.message_start_time = self.message_end_time = 0
        self.num_messages = 0
        self._pos = 0


def _install_chunk_builder(w: Writer, capacity: int) -> None:
    """Our ``_ChunkBuilder`` in place of ``w``'s; where this mcap version keeps its builder elsewhere, the
    library's stays (slower, the same file) and that is warned about once."""
    if isinstance(getattr(w, "_Writer__chunk_builder", None), ChunkBuilder):
        w._Writer__chunk_builder = _ChunkBuilder(capacity)  # type: ignore[attr-defined]
    elif not _warned_no_builder:
        _warned_no_builder.append(True)
        log.warning(
            "this mcap version's Writer keeps no ChunkBuilder where recording.writer expects it: chunks are built "
            "by the library (the same file, more CPU)",
            extra={"mcap_writer": getattr(mcap_writer, "__file__", "?")},
        )


def zstd_compressor(level: int, chunk_bytes: int) -> object:
    """A zstd compressor at ``level`` whose window covers a chunk of ``chunk_bytes``."""
    import zstandard

    wlog = min(_MAX_WINDOW_LOG, max(10, (max(1, chunk_bytes) - 1).bit_length()))
    base = zstandard.ZstdCompressionParameters.from_level(level, source_size=chunk_bytes)
    params = zstandard.ZstdCompressionParameters.from_level(
        level, source_size=chunk_bytes, window_log=max(wlog, base.window_log), write_checksum=1
    )
    return zstandard.ZstdCompressor(compression_params=params)


@dataclass(frozen=True)
class Received:
    """One sample as it came off the wire: key, raw payload, receive time (robot clock), zenoh encoding."""

    key: str
    payload: bytes
    receive_ns: int
    encoding: str = ""


class RecordingWriter:
    """Writes ``Received`` samples to one MCAP file. Not thread-safe: one writer thread owns it."""

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_bytes: int = 4 << 20,
        chunk_max_s: float = 0.5,
        compression: Literal["none", "lz4", "zstd"] = "zstd",
        zstd_level: int = ZSTD_LEVEL,
        compact: bool = True,
        fsync: bool = False,
        library: str = "hommi-recorder",
        now: Callable[[], float] = time.monotonic,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ConfigError(f"compression {compression!r} is not one of 'none', 'lz4', 'zstd'")
        self.path = Path(path)
        self.chunk_bytes = chunk_bytes
        self.chunk_max_s = chunk_max_s
        self.fsync = fsync
        self._now = now
        self._file: BinaryIO = open(self.path, "wb")  # noqa: SIM115 (closed in close())
        try:
            self._w = Writer(
                self._file,
                chunk_size=_NEVER,
                compression=_COMPRESSION[compression],
                enable_crcs=not (compression == "zstd" and _zstd_shim() is not None),
            )
        except Exception as e:  # e.g. zstd without the zstandard package
            self._file.close()
            raise ConfigError(f"compression {compression!r} is unavailable: {e}") from e
        self._zstd: object | None = None
        self._shim: _ZstdShim | None = None
        if compression == "zstd":
            self._shim = _zstd_shim()
            if self._shim is not None:
                try:
                    self._zstd = zstd_compressor(zstd_level, chunk_bytes)
                except Exception as e:  # a level zstd rejects
                    self._file.close()
                    raise ConfigError(f"zstd level {zstd_level} is unavailable: {e}") from e
        _install_chunk_builder(self._w, chunk_bytes + (1 << 20))
        self._w.start(profile=PROFILE, library=library)
        self._flush_file()
        self._channels: dict[tuple[str, str, int, bool], int] = {}
        self._compactor = Compactor() if compact else None
        self._seq: dict[int, int] = {}
        self._pending_bytes = 0
        self._pending_since: float | None = None
        self.messages = 0
        self.payload_bytes = 0
        self.stored_bytes = 0
        self.chunks = 0
        self.by_topic: dict[str, int] = {}
        self.undecodable = 0
        self.closed = False

    # ------------------------------------------------------------------------------------------ records
    def _channel(self, key: str, schema: str, version: int, encoding: str, compact: bool) -> int:
        ck = (key, schema, version, compact)
        cid = self._channels.get(ck)
        if cid is None:
            meta = {"schema": schema, "schema_version": str(version), "zenoh_encoding": encoding}
            if compact:
                meta["storage"] = FORMAT
            cid = self._w.register_channel(key, MESSAGE_ENCODING if compact else MessageEncoding.MessagePack, 0, meta)
            self._channels[ck] = cid
            self._seq[cid] = 0
        return cid

    def add(self, item: Received) -> None:
        """Append one sample to the chunk in progress (ending the chunk if it is full)."""
        try:
            # the schema and the time stamp are scalars: arrays are decoded only where compaction needs them
            schema, version, body = codec.unpack_envelope(item.payload, arrays=False)
            if self._compactor is not None and schema in COMPACT_SCHEMAS:
                body = codec.decode_arrays(body)
        except DecodeError:
            schema, version, body = "", 0, {}
            self.undecodable += 1
        stored = None if self._compactor is None else self._compactor.store(item.key, schema, body, item.payload)
        cid = self._channel(item.key, schema, version, item.encoding, stored is not None)
        seq = self._seq[cid]
        self._seq[cid] = seq + 1
        pub = stamps.publish_time(schema, body, item.receive_ns)
        data = item.payload if stored is None else stored
        self._w.add_message(  # mcap types data as bytes and writes any buffer (a compact message is a bytearray)
            cid,
            log_time=item.receive_ns,
            data=data,  # type: ignore[arg-type]
            publish_time=pub,
            sequence=seq & 0xFFFFFFFF,
        )
        n = len(data)
        self.messages += 1
        self.payload_bytes += len(item.payload)
        self.stored_bytes += n
        self.by_topic[item.key] = self.by_topic.get(item.key, 0) + 1
        self._pending_bytes += n
        if self._pending_since is None:
            self._pending_since = self._now()
        if self._pending_bytes >= self.chunk_bytes:
            self.end_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A file-level metadata record (string map), written at once."""
        self._w.add_metadata(name, {str(k): str(v) for k, v in data.items()})
        self._flush_file()

    # ------------------------------------------------------------------------------------------ chunks
    def due(self) -> bool:
        """Whether the chunk in progress is older than ``chunk_max_s``."""
        return self._pending_since is not None and self._now() - self._pending_since >= self.chunk_max_s

    def end_chunk(self) -> None:
        """Write the chunk in progress (if any) and flush the file."""
        if self._pending_since is None:
            return
        with self._compressing():
            self._w.flush()  # finalizes the chunk, writes it and its message indexes, flushes the stream
        self.chunks += 1
        self._pending_bytes = 0
        self._pending_since = None
        self._flush_file()

    def _compressing(self) -> contextlib.AbstractContextManager[None]:
        if self._shim is None or self._zstd is None:
            return contextlib.nullcontext()
        return self._shim.tuned(self._zstd)

    def _flush_file(self) -> None:
        self._file.flush()
        if self.fsync:
            os.fsync(self._file.fileno())

    @property
    def compact_stats(self) -> dict[str, int]:
        return {} if self._compactor is None else self._compactor.stats.as_dict()

    @property
    def file_bytes(self) -> int:
        return self._file.tell()

    def close(self) -> None:
        """Write the last chunk and the summary (indexes, statistics), then close the file."""
        if self.closed:
            return
        self.closed = True
        try:
            if self._pending_since is not None:
                self.chunks += 1
            with self._compressing():
                self._w.finish()
            self._flush_file()
        finally:
            with contextlib.suppress(OSError):
                self._file.close()
