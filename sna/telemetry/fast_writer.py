"""A cheaper ``add_message`` for ``mcap``'s :class:`~mcap.writer.Writer`, byte for byte the same.

The stock ``Writer.add_message`` builds a ``Message`` record object and writes it field by field
through ``RecordBuilder`` (six ``struct.pack`` calls, two seeks to patch the record length):
about 5 µs per message on the 2-core machines, most of a log message's cost. :class:`FastWriter`
writes the same record (opcode, length, channel id, sequence, log time, publish time, data:
``<BQHIQQ`` + data) into the current chunk with one ``pack`` and keeps the same statistics, chunk
times and message index that ``Writer.add_message`` and ``ChunkBuilder.add_message`` keep. It reads
the writer's private fields, so it works only with the ``mcap`` release it was written against
(1.6, pinned in constraints.txt); with any other release, or without chunking, it falls back to
the stock method. ``tests/telemetry/test_fast_writer.py`` holds the two writers' files equal.

It also closes chunks more cheaply (the writer's private ``__finalize_chunk``, overridden with
the same records in the same order): one zstd compressor made once and reused (the stock writer
makes a new one per chunk through ``zstandard.compress``, whose documentation states that it is
``ZstdCompressor(level=3).compress``; a compressor's output does not depend on what it
compressed before) and each message index written with one ``pack`` instead of two per
message.
"""

from __future__ import annotations

import struct
import zlib
from itertools import chain
from typing import Any

import mcap
import zstandard
from mcap.opcode import Opcode
from mcap.records import Chunk, ChunkIndex, MessageIndex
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
        chunk = getattr(self, "_Writer__chunk_builder", None)
        self._fast = chunk is not None and version.startswith(SUPPORTED_MCAP)
        if self._fast:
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
        stats = self._stats
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        chunk = self._Writer__chunk_builder  # type: ignore[attr-defined]  # a new one per chunk
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        index = chunk.message_indices.get(channel_id)
        if not index:
            index = chunk.message_indices[channel_id] = MessageIndex(
                channel_id=channel_id, records=[]
            )
        buffer = chunk.record_writer._buffer
        offset = buffer.tell()
        index.records.append((log_time, offset))
        chunk.num_messages += 1
        buffer.write(
            _HEAD.pack(_MESSAGE, _FIXED + len(data), channel_id, sequence, log_time, publish_time)
        )
        buffer.write(data)
        if offset + _HEAD.size + len(data) > self._chunk_size:
            self._Writer__finalize_chunk()

    def _Writer__finalize_chunk(self) -> None:
        """As ``Writer.__finalize_chunk`` of mcap 1.6 (which ``flush``, ``finish`` and the size
        check call under this mangled name): the chunk record, its index entry and the message
        indices, the same bytes, with the reused compressor and one ``pack`` per index."""
        compression = getattr(self, "_Writer__compression", None)
        if not self._fast or compression not in (CompressionType.ZSTD, CompressionType.NONE):
            Writer._Writer__finalize_chunk(self)  # type: ignore[attr-defined]
            return
        builder = self._Writer__chunk_builder  # type: ignore[attr-defined]
        if builder.num_messages == 0:
            return
        self._stats.chunk_count += 1
        chunk_data = builder.end()
        if compression == CompressionType.ZSTD:
            name, compressed = "zstd", self._zstd.compress(chunk_data)
        else:
            name, compressed = "", chunk_data
        crcs = self._Writer__enable_crcs  # type: ignore[attr-defined]
        chunk = Chunk(
            compression=name,
            data=compressed,
            message_start_time=builder.message_start_time,
            message_end_time=builder.message_end_time,
            uncompressed_crc=zlib.crc32(chunk_data) if crcs else 0,
            uncompressed_size=len(chunk_data),
        )
        records = self._Writer__record_builder  # type: ignore[attr-defined]
        stream = self._Writer__stream  # type: ignore[attr-defined]
        self._Writer__flush()  # type: ignore[attr-defined]
        chunk_start_offset = stream.tell()
        chunk.write(records)
        chunk_index = ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time,
            chunk_start_offset=chunk_start_offset,
            chunk_length=records.count,
            message_index_offsets={},
            message_index_length=0,
            compression=chunk.compression,
            compressed_size=len(compressed),
            uncompressed_size=chunk.uncompressed_size,
        )
        self._Writer__flush()  # type: ignore[attr-defined]
        index_start = stream.tell()
        if self._Writer__index_types & IndexType.MESSAGE:  # type: ignore[attr-defined]
            buffer = records._buffer
            for channel_id, index in builder.message_indices.items():
                chunk_index.message_index_offsets[channel_id] = index_start + buffer.tell()
                n = len(index.records)
                buffer.write(
                    struct.pack(
                        f"<BQHI{2 * n}Q",
                        _INDEX,
                        6 + 16 * n,
                        channel_id,
                        16 * n,
                        *chain.from_iterable(index.records),
                    )
                )
        chunk_index.message_index_length = records.count
        self._Writer__flush()  # type: ignore[attr-defined]
        self._Writer__chunk_indices.append(chunk_index)  # type: ignore[attr-defined]
        builder.reset()
