"""A cheaper ``add_message`` for ``mcap``'s :class:`~mcap.writer.Writer`, byte for byte the same.

The stock ``Writer.add_message`` builds a ``Message`` record object and writes it field by field
through ``RecordBuilder`` (six ``struct.pack`` calls, two seeks to patch the record length),
then updates the file's statistics, the chunk's times and its message index, about 5 µs per
message on the 2-core machines. :class:`FastWriter` writes the same record (opcode, length,
channel id, sequence, log time, publish time, data: ``<BQHIQQ`` + data) into the current chunk
with one ``pack`` and notes only its time and offset in a flat per-channel list; the chunk's
start and end times, the statistics (message counts per channel in order of first message,
first and last times) and the message indices are derived from those lists when the chunk is
closed, which is exactly what the stock writer's message-by-message updates add up to.

It closes chunks itself too (the writer's private ``__finalize_chunk``, overridden with the
same records in the same order): one zstd compressor made once and reused (the stock writer
makes a new one per chunk through ``zstandard.compress``, which its documentation states is
``ZstdCompressor(level=3).compress``; a compressor's output does not depend on what it
compressed before) and each message index written with one ``pack``.

It reads and overrides the writer's private fields, so it works only with the ``mcap`` release
it was written against (1.6, pinned in constraints.txt); with any other release, without
chunking, or with lz4 chunks it falls back to the stock methods.
``tests/telemetry/test_fast_writer.py`` holds the two writers' files equal.
"""

from __future__ import annotations

import struct
import zlib
from typing import Any

import mcap
import zstandard
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex
from mcap.writer import CompressionType, IndexType, Writer

__all__ = ["SUPPORTED_MCAP", "FastWriter"]

SUPPORTED_MCAP = ("1.6.",)
"""``mcap`` releases whose writer internals :class:`FastWriter` knows."""

_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE = int(Opcode.MESSAGE)
_FIXED = 22  # channel id 2 + sequence 4 + log time 8 + publish time 8 bytes before the data
_INDEX = int(Opcode.MESSAGE_INDEX)
_ZSTD_LEVEL = 3  # zstandard.compress's default, what the stock writer compresses chunks with


class FastWriter(Writer):
    """:class:`mcap.writer.Writer` with the cheaper :meth:`add_message` (same bytes)."""

    def __init__(self, output: Any, **kwargs: Any) -> None:
        super().__init__(output, **kwargs)
        version = getattr(mcap, "__version__", "")
        builder: Any = getattr(self, "_Writer__chunk_builder", None)
        compression = getattr(self, "_Writer__compression", None)
        self._fast = (
            builder is not None
            and version.startswith(SUPPORTED_MCAP)
            and compression in (CompressionType.ZSTD, CompressionType.NONE)
        )
        # the open chunk: per channel (in order of its first message there) the flat list
        # log time, offset, log time, offset, ... of its messages
        self._pending: dict[int, list[int]] = {}
        if self._fast:
            self._builder = builder
            self._stats = self._Writer__statistics  # type: ignore[attr-defined]
            self._chunk_size = self._Writer__chunk_size  # type: ignore[attr-defined]
            self._zstd = zstandard.ZstdCompressor(level=_ZSTD_LEVEL)

    def add_message(
        self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0
    ) -> None:
        """As :meth:`mcap.writer.Writer.add_message`."""
        if not self._fast:
            super().add_message(channel_id, log_time, data, publish_time, sequence)
            return
        buffer = self._builder.record_writer._buffer  # a new one per chunk
        offset = buffer.tell()
        pending = self._pending.get(channel_id)
        if pending is None:
            pending = self._pending[channel_id] = []
        pending += (log_time, offset)
        buffer.write(
            _HEAD.pack(_MESSAGE, _FIXED + len(data), channel_id, sequence, log_time, publish_time)
        )
        buffer.write(data)
        if buffer.tell() > self._chunk_size:
            self._Writer__finalize_chunk()

    def _book_chunk(self) -> tuple[int, int]:
        """Add the open chunk's messages to the statistics; its first and last log time."""
        stats = self._stats
        counts = stats.channel_message_counts
        start = min(min(p[0::2]) for p in self._pending.values())
        end = max(max(p[0::2]) for p in self._pending.values())
        for channel_id, pending in self._pending.items():
            counts[channel_id] += len(pending) // 2
        if stats.message_count == 0 or start < stats.message_start_time:
            stats.message_start_time = start
        stats.message_end_time = max(stats.message_end_time, end)
        stats.message_count += sum(len(p) for p in self._pending.values()) // 2
        return start, max(end, 0)

    def _Writer__finalize_chunk(self) -> None:
        """As ``Writer.__finalize_chunk`` of mcap 1.6 (which ``flush``, ``finish`` and the size
        checks call under this mangled name): the chunk record, its index entry and the
        message indices, the same bytes, with the reused compressor and one ``pack`` per
        index."""
        if not self._fast:
            Writer._Writer__finalize_chunk(self)  # type: ignore[attr-defined]
            return
        if not self._pending:
            return
        self._stats.chunk_count += 1
        start, end = self._book_chunk()
        chunk_data = self._builder.end()
        if self._Writer__compression == CompressionType.ZSTD:  # type: ignore[attr-defined]
            name, compressed = "zstd", self._zstd.compress(chunk_data)
        else:
            name, compressed = "", chunk_data
        crcs = self._Writer__enable_crcs  # type: ignore[attr-defined]
        chunk = Chunk(
            compression=name,
            data=compressed,
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=zlib.crc32(chunk_data) if crcs else 0,
            uncompressed_size=len(chunk_data),
        )
        records = self._Writer__record_builder  # type: ignore[attr-defined]
        stream = self._Writer__stream  # type: ignore[attr-defined]
        self._Writer__flush()  # type: ignore[attr-defined]
        chunk_index = ChunkIndex(
            message_start_time=start,
            message_end_time=end,
            chunk_start_offset=stream.tell(),
            chunk_length=0,
            message_index_offsets={},
            message_index_length=0,
            compression=name,
            compressed_size=len(compressed),
            uncompressed_size=len(chunk_data),
        )
        chunk.write(records)
        chunk_index.chunk_length = records.count
        self._Writer__flush()  # type: ignore[attr-defined]
        index_start = stream.tell()
        if self._Writer__index_types & IndexType.MESSAGE:  # type: ignore[attr-defined]
            buffer = records._buffer
            for channel_id, pending in self._pending.items():
                chunk_index.message_index_offsets[channel_id] = index_start + buffer.tell()
                n = len(pending)
                head = (_INDEX, 6 + 8 * n, channel_id, 8 * n)
                buffer.write(struct.pack(f"<BQHI{n}Q", *head, *pending))
        chunk_index.message_index_length = records.count
        self._Writer__flush()  # type: ignore[attr-defined]
        self._Writer__chunk_indices.append(chunk_index)  # type: ignore[attr-defined]
        self._pending = {}
        self._builder.reset()
