"""An MCAP writer for a whole episode's pre-encoded messages: the bytes ``mcap``'s Writer
writes (zstd chunks of 1 MiB, CRCs, every index and the summary), in few Python calls.

``mcap.writer.Writer.add_message`` builds a ``Message`` record object, updates the
statistics and packs the record field by field: ~10 us a message, more than encoding
the message. Here a message is one ``struct.pack`` and two list appends into the open
chunk; the chunk, its message indexes and the statistics are built once per chunk.
The rare records (header, metadata, schemas, channels, chunk, summary) are ``mcap``'s
own record classes, written with its ``RecordBuilder``.
tests/test_sim_mcap.py checks the bytes equal ``mcap_protobuf``'s ``Writer``'s.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Sequence
from typing import IO

import numpy as np
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

CHUNK_SIZE = 1024 * 1024  # mcap's default: a chunk closes once it is larger
# opcode, record length, channel id, sequence, log time, publish time (then the data)
_MESSAGE = struct.Struct("<BQHIQQ")
_MESSAGE_HEAD = 22  # the record's bytes before the data, after opcode and length
_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, record length, channel id, entries' length
# _MESSAGE as a numpy record (packed: 31 bytes), to lay out many messages' heads at once
_MESSAGE_RECORD = np.dtype(
    [("op", "u1"), ("length", "<u8"), ("channel", "<u2"), ("sequence", "<u4")]
    + [("log_time", "<u8"), ("publish_time", "<u8")]
)


class EpisodeMcapWriter:
    """What ``mcap.writer.Writer(stream, chunk_size=CHUNK_SIZE, compression=ZSTD)`` writes
    (its defaults otherwise): every message's publish time is its log time, sequence 0."""

    def __init__(self, stream: IO[bytes], library: str, profile: str = "") -> None:
        import zstandard

        self._compress = zstandard.compress
        self._stream = stream
        self._position = 0
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._chunk_indexes: list[ChunkIndex] = []
        self._counts: dict[int, int] = defaultdict(int)  # per channel, first message order
        self._start_time: int | None = None
        self._end_time = 0
        self._open_chunk()
        self._write(MCAP0_MAGIC)
        self._write(_record(Header(profile, library)))

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._position += len(data)

    def _open_chunk(self) -> None:
        self._parts: list[bytes] = []
        self._chunk_length = 0
        # per channel, in first-message order: [log_time, offset, log_time, offset, ...]
        self._index: dict[int, list[int]] = {}

    def _add_to_chunk(self, data: bytes) -> None:
        self._parts.append(data)
        self._chunk_length += len(data)
        if self._chunk_length > CHUNK_SIZE and self._index:
            self._close_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(
            MetadataIndex(offset=self._position, length=len(record), name=name)
        )
        self._write(record)

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, data=data, encoding=encoding, name=name)
        self._schemas.append(schema)
        self._add_to_chunk(_record(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            metadata={},
            schema_id=schema_id,
        )
        self._channels.append(channel)
        self._add_to_chunk(_record(channel))
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes) -> None:
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append(log_time)
        index.append(self._chunk_length)
        parts = self._parts
        parts.append(_MESSAGE.pack(5, _MESSAGE_HEAD + len(data), channel_id, 0, log_time, log_time))
        parts.append(data)
        self._chunk_length += _MESSAGE.size + len(data)
        if self._chunk_length > CHUNK_SIZE:
            self._close_chunk()

    def add_messages(
        self, channel_ids: np.ndarray, log_times: np.ndarray, data: Sequence[bytes]
    ) -> None:
        """Messages in this order (channels registered already): what :meth:`add_message`
        gives for each, with a few numpy calls per chunk."""
        if not len(data):
            return
        sizes = np.fromiter(map(len, data), dtype=np.int64, count=len(data)) + _MESSAGE.size
        ends = np.cumsum(sizes)
        start = 0
        while start < len(data):
            before = int(ends[start - 1]) if start else 0
            # the message that makes the chunk larger than CHUNK_SIZE is its last
            over = np.searchsorted(ends, CHUNK_SIZE - self._chunk_length + before, side="right")
            stop = min(int(over) + 1, len(data))
            part = slice(start, stop)
            self._add_run(channel_ids[part], log_times[part], data[part], sizes[part])
            if self._chunk_length > CHUNK_SIZE:
                self._close_chunk()
            start = stop

    def _add_run(self, channel_ids, log_times, data, sizes) -> None:
        heads = np.zeros(len(data), _MESSAGE_RECORD)
        heads["op"] = 5
        heads["length"] = sizes - 9
        heads["channel"] = channel_ids
        heads["log_time"] = heads["publish_time"] = log_times
        packed = heads.tobytes()
        width = _MESSAGE.size
        parts: list = [b""] * (2 * len(data))
        parts[0::2] = [packed[i * width : (i + 1) * width] for i in range(len(data))]
        parts[1::2] = data
        self._parts += parts
        offsets = self._chunk_length + np.cumsum(sizes) - sizes
        log_times = np.asarray(log_times, dtype=np.int64)  # stacked with offsets: no floats
        _, first = np.unique(channel_ids, return_index=True)
        for channel_id in channel_ids[np.sort(first)].tolist():
            mine = channel_ids == channel_id
            entries = np.stack([log_times[mine], offsets[mine]], axis=1).ravel().tolist()
            self._index.setdefault(channel_id, []).extend(entries)
        self._chunk_length += int(sizes.sum())

    def _close_chunk(self) -> None:
        """The open chunk (if it has messages), compressed, then its message indexes."""
        if not self._index:
            return
        times = [t for index in self._index.values() for t in index[::2]]
        start, end = min(times), max(0, *times)
        for channel_id, index in self._index.items():
            self._counts[channel_id] += len(index) // 2
        self._start_time = start if self._start_time is None else min(self._start_time, start)
        self._end_time = max(self._end_time, end)
        data = b"".join(self._parts)
        compressed = self._compress(data)
        chunk = Chunk(
            compression="zstd",
            data=compressed,
            message_start_time=start,
            message_end_time=end,
            uncompressed_crc=zlib.crc32(data),
            uncompressed_size=len(data),
        )
        chunk_start = self._position
        record = _record(chunk)
        self._write(record)
        offsets, indexes = {}, []
        at = self._position
        for channel_id, index in self._index.items():
            offsets[channel_id] = at
            entries = struct.pack(f"<{len(index)}Q", *index)
            head = _INDEX_HEAD.pack(
                Opcode.MESSAGE_INDEX, 6 + len(entries), channel_id, len(entries)
            )
            indexes += (head, entries)
            at += len(head) + len(entries)
        self._write(b"".join(indexes))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=start,
                message_end_time=end,
                chunk_start_offset=chunk_start,
                chunk_length=len(record),
                message_index_offsets=offsets,
                message_index_length=at - chunk_start - len(record),
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._open_chunk()

    def finish(self) -> None:
        """The last chunk, the data end, the summary and its offsets, the footer."""
        self._close_chunk()
        self._write(_record(DataEnd(0)))
        summary_start = self._position
        summary = RecordBuilder()
        offsets = []

        def group(opcode: int, records) -> None:
            start = summary.count
            for r in records:
                r.write(summary)
            offsets.append(SummaryOffset(opcode, summary_start + start, summary.count - start))

        statistics = Statistics(
            attachment_count=0,
            channel_count=len(self._channels),
            channel_message_counts=self._counts,
            chunk_count=len(self._chunk_indexes),
            message_count=sum(self._counts.values()),
            message_end_time=self._end_time,
            message_start_time=self._start_time or 0,
            metadata_count=len(self._metadata_indexes),
            schema_count=len(self._schemas),
        )
        group(Opcode.SCHEMA, self._schemas)
        group(Opcode.CHANNEL, self._channels)
        group(Opcode.STATISTICS, [statistics])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        offsets_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        data = summary.end()
        footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, offsets_start)
        crc = zlib.crc32(footer_head, zlib.crc32(data))
        self._write(data)
        self._write(_record(Footer(summary_start, offsets_start, crc)))
        self._write(MCAP0_MAGIC)


def _record(record) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()
