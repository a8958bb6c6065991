"""Sequential MCAP reading that survives a file cut short (a killed recorder, a full disk, a partial copy).

``RecordingReader(path).messages()`` streams the messages in file order with a non-seeking reader; a truncated
last record (the chunk in progress when the recorder died) ends the stream quietly with ``truncated`` set, so
everything up to the last whole chunk is read back. Channels and metadata records are collected on the way.
Compact messages (``recording.compact``) are given back as the bytes that were received: ``data`` restores them
on first access (references to earlier frames are resolved while reading, so that works at any later time).
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from mcap.exceptions import EndOfFile, InvalidMagic, McapError
from mcap.records import Channel, Footer, Metadata
from mcap.records import Message as McapMessage
from mcap.stream_reader import StreamReader

try:
    from zstandard import ZstdError  # a zstd chunk whose frame checksum does not match (recording.writer)
except ImportError:  # without zstandard no zstd chunk is read at all
    ZstdError = McapError  # type: ignore[assignment, misc]

from common.errors import HommiError
from recording.compact import FORMAT, MESSAGE_ENCODING, Restorer


class RecordingError(HommiError):
    """A recording cannot be read (not an MCAP file, or corrupt before its first chunk)."""


@dataclass(frozen=True)
class ChannelInfo:
    id: int
    topic: str
    message_encoding: str
    schema: str
    schema_version: int
    metadata: dict[str, str]
    compact: bool = False


class RecordedMessage:
    """One recorded sample: its key, envelope schema, times (ns) and (``data``) the payload as received;
    ``size`` is the payload's length, ``stored_bytes`` its size in the file before chunk compression."""

    __slots__ = (
        "_data",
        "_restore",
        "log_time",
        "publish_time",
        "schema",
        "schema_version",
        "sequence",
        "size",
        "stored_bytes",
        "topic",
    )

    def __init__(
        self,
        topic: str,
        schema: str,
        schema_version: int,
        log_time: int,
        publish_time: int,
        sequence: int,
        data: bytes | Callable[[], bytes],
        size: int | None = None,
        stored_bytes: int | None = None,
    ) -> None:
        self.topic = topic
        self.schema = schema
        self.schema_version = schema_version
        self.log_time = log_time
        self.publish_time = publish_time
        self.sequence = sequence
        if isinstance(data, bytes):
            self._data: bytes | None = data
            self._restore: Callable[[], bytes] | None = None
            size = len(data) if size is None else size
        else:
            self._data = None
            self._restore = data
        self.size = size or 0
        self.stored_bytes = self.size if stored_bytes is None else stored_bytes

    @property
    def data(self) -> bytes:
        if self._data is None:
            assert self._restore is not None
            self._data = self._restore()
            self._restore = None
        return self._data

    def __repr__(self) -> str:
        return f"RecordedMessage({self.topic!r}, {self.schema!r}, log_time={self.log_time})"


class RecordingReader:
    """Reads one recording; ``channels``, ``metadata``, ``truncated``, ``complete`` (the footer was read: the
    recorder closed the file) and ``error`` describe what the last pass saw."""

    def __init__(self, path: str | Path, opener: Callable[[], BinaryIO] | None = None) -> None:
        """``opener`` (tests, pipes) returns a fresh binary stream per pass instead of opening ``path``."""
        self.path = Path(path)
        if opener is None and not self.path.is_file():
            raise RecordingError(f"recording {str(self.path)!r} does not exist")
        self._open: Callable[[], BinaryIO] = opener or (lambda: open(self.path, "rb"))  # noqa: SIM115
        self.channels: dict[int, ChannelInfo] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        self.truncated = False
        self.complete = False
        self.error = ""

    def messages(self) -> Iterator[RecordedMessage]:
        """Every message in file order (each call reads the file again from the start)."""
        self.truncated = False
        self.complete = False
        started = False
        restorer = Restorer()
        with self._open() as f:
            records = StreamReader(f, skip_magic=False).records
            try:
                for rec in records:
                    started = True
                    if isinstance(rec, McapMessage):
                        ch = self.channels.get(rec.channel_id)
                        if ch is None:
                            continue  # a message before its channel: not written by our recorder; skip
                        stored = rec.data if isinstance(rec.data, bytes) else bytes(rec.data)
                        data, size = restorer.add(ch.topic, ch.schema, stored, ch.compact)
                        yield RecordedMessage(
                            ch.topic,
                            ch.schema,
                            ch.schema_version,
                            rec.log_time,
                            rec.publish_time,
                            rec.sequence,
                            data,
                            size,
                            len(stored),
                        )
                    elif isinstance(rec, Channel):
                        self.channels.setdefault(rec.id, _channel_info(rec))
                    elif isinstance(rec, Metadata):
                        self.metadata[rec.name] = dict(rec.metadata)
                    elif isinstance(rec, Footer):
                        self.complete = True
            except InvalidMagic as e:
                if not started:
                    raise RecordingError(f"{str(self.path)!r} is not an MCAP file: {e}") from e
                self.truncated = True  # garbage after the footer
                self.error = str(e)
            except (EndOfFile, struct.error) as e:
                if not started:
                    raise RecordingError(f"{str(self.path)!r} is too short to be an MCAP file") from e
                self.truncated = True
                self.error = "the file ends inside a record (cut short)"
            except (McapError, ValueError, RuntimeError, ZstdError) as e:  # corrupt chunk (CRC, checksum, length)
                self.truncated = True
                self.error = f"corrupt record: {type(e).__name__}: {e}"

    def scan(self) -> list[RecordedMessage]:
        """All messages in memory (small files and tests)."""
        return list(self.messages())


def _channel_info(ch: Channel) -> ChannelInfo:
    meta = dict(ch.metadata)
    try:
        version = int(meta.get("schema_version", "0"))
    except ValueError:
        version = 0
    compact = ch.message_encoding == MESSAGE_ENCODING
    if compact and meta.get("storage") != FORMAT:
        raise RecordingError(
            f"channel {ch.topic!r} is stored as {meta.get('storage')!r}; this build reads {FORMAT!r} (upgrade it)"
        )
    return ChannelInfo(ch.id, ch.topic, ch.message_encoding, meta.get("schema", ""), version, meta, compact)
