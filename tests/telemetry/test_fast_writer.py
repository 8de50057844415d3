"""FastWriter writes the same bytes as mcap's stock Writer, for any mix of channels, sizes,
times (out of order too), sequences, chunk sizes and compressions, with flushes in between."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from sna.telemetry.fast_writer import FastWriter


def _write(cls: type[Writer], seed: int, chunk_size: int, compression: CompressionType) -> bytes:
    rng = np.random.default_rng(seed)
    out = io.BytesIO()
    writer = cls(out, chunk_size=chunk_size, compression=compression)
    writer.start(profile="sna", library="test")
    schema = writer.register_schema(name="s", encoding="protobuf", data=b"\x01\x02")
    channels: dict[int, int] = {}  # registered on first use, as the run log does: mid-chunk
    t_ns = int(rng.integers(0, 10**12))
    topics = int(rng.integers(1, 6))
    for n in range(int(rng.integers(1, 3000))):
        t_ns += int(rng.integers(-1000, 10**7))  # now and then earlier than the last one
        data = rng.bytes(int(rng.choice([0, 1, 7, 60, 300, 5000])))
        k = int(rng.integers(topics))
        if k not in channels:
            channels[k] = writer.register_channel(
                topic=f"/t{k}", message_encoding="protobuf", schema_id=schema
            )
        writer.add_message(
            channel_id=channels[k],
            log_time=max(t_ns, 0),
            data=data,
            publish_time=max(t_ns, 0) + int(rng.integers(0, 5)),
            sequence=n % 70000,
        )
        if rng.random() < 0.002:
            writer.flush()
    writer.finish()
    return out.getvalue()


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("chunk_size", [64, 4096, 1024 * 1024])
def test_same_bytes_as_the_stock_writer(seed: int, chunk_size: int) -> None:
    # zstd: the fast chunk path with its reused compressor; lz4: the stock chunk path
    compression = (CompressionType.NONE, CompressionType.ZSTD, CompressionType.LZ4)[seed % 3]
    fast = _write(FastWriter, seed, chunk_size, compression)
    assert fast == _write(Writer, seed, chunk_size, compression)
    messages = list(make_reader(io.BytesIO(fast)).iter_messages())
    assert messages, "the file reads back"


def test_falls_back_without_chunking() -> None:
    out = io.BytesIO()
    writer = FastWriter(out, use_chunking=False)
    assert not writer._fast
    writer.start(profile="sna", library="test")
    schema = writer.register_schema(name="s", encoding="protobuf", data=b"")
    channel = writer.register_channel(topic="/t", message_encoding="protobuf", schema_id=schema)
    writer.add_message(channel_id=channel, log_time=5, data=b"abc", publish_time=5)
    writer.finish()
    ((_, _, message),) = list(make_reader(io.BytesIO(out.getvalue())).iter_messages())
    assert message.data == b"abc" and message.log_time == 5


@pytest.mark.parametrize("compression", [CompressionType.ZSTD, CompressionType.NONE])
def test_chunks_closed_without_the_stock_path(
    compression: CompressionType, monkeypatch: pytest.MonkeyPatch
) -> None:
    """zstd and uncompressed chunks go through FastWriter's own chunk closing (the equality
    above then holds for it), not through the stock writer's."""
    fast = _write(FastWriter, 3, 4096, compression)

    def refuse(self: Writer) -> None:
        raise AssertionError("the stock Writer.__finalize_chunk was called")

    monkeypatch.setattr(Writer, "_Writer__finalize_chunk", refuse)
    assert _write(FastWriter, 3, 4096, compression) == fast
