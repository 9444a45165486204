"""Read one episode MCAP the cheap way: footer, summary, the ``episode`` Metadata record.

The file is mapped once (it must be hashed anyway); the MCAP structure is then
walked in memory with ``struct``, following the MCAP spec's record framing
(opcode u8, length u64): magic at both ends, the footer, the summary section
and its CRC, the data-section CRC when the writer recorded one, chunk indexes
that must point inside the data section, and the metadata record found
through the summary's metadata index (or, without one, by stepping over the
data section's top-level records). No chunk is decompressed and no message
decoded, so the cost is O(files), not O(frames). (The ``mcap`` library's
``SeekingReader`` gives the same answer but costs ~0.5 ms a file.)
"""

from __future__ import annotations

import mmap
import struct
import zlib

from affordlake.schemas.episode_metadata import RECORD_NAME

MAGIC = b"\x89MCAP0\r\n"
FOOTER_BYTES = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc
DATA_END_BYTES = 1 + 8 + 4
OP_HEADER, OP_FOOTER, OP_CHUNK_INDEX = 0x01, 0x02, 0x08
OP_METADATA, OP_METADATA_INDEX, OP_DATA_END = 0x0C, 0x0D, 0x0F
_RECORD = struct.Struct("<BQ")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")


class ScanError(Exception):
    """The file is not a readable episode log; the message says why, in a few words."""


def episode_metadata(data: bytes | mmap.mmap) -> dict[str, str]:
    """The ``episode`` Metadata record of an MCAP in memory or memory-mapped (or ``ScanError``)."""
    if data[: len(MAGIC)] != MAGIC:
        raise ScanError("not an MCAP file (no MCAP magic at the start)")
    if len(data) < 2 * len(MAGIC) + FOOTER_BYTES or data[-len(MAGIC) :] != MAGIC:
        raise ScanError(f"truncated: no MCAP footer at the end ({len(data)} bytes)")
    footer_at = len(data) - len(MAGIC) - FOOTER_BYTES
    opcode, length, summary_start, _, summary_crc = struct.unpack_from("<BQQQI", data, footer_at)
    if opcode != OP_FOOTER or length != FOOTER_BYTES - 9:
        raise ScanError("corrupt: the record before the end magic is not a footer")
    if summary_start == 0:
        raise ScanError("no summary section: the file has no index (was its writer interrupted?)")
    if not len(MAGIC) < summary_start <= footer_at:
        raise ScanError(f"corrupt: footer points outside the file (summary at {summary_start})")
    if summary_crc and zlib.crc32(data[summary_start : len(data) - len(MAGIC) - 4]) != summary_crc:
        raise ScanError("corrupt: summary CRC mismatch")
    _check_data_crc(data, summary_start)
    try:
        offsets = []
        for op, start, _ in _records(data, summary_start, footer_at):
            if op == OP_METADATA_INDEX:
                offsets.append(_U64.unpack_from(data, start)[0])
            elif op == OP_CHUNK_INDEX:
                chunk_at, chunk_len = struct.unpack_from("<QQ", data, start + 16)
                if chunk_at + chunk_len > summary_start:
                    raise ScanError("corrupt: a chunk index points past the data section")
        if not offsets:  # no index: step over the data section's records (chunks unread)
            offsets = [
                s - 9 for op, s, _ in _records(data, len(MAGIC), summary_start) if op == OP_METADATA
            ]
        found = None
        for at in offsets:
            op, length = _RECORD.unpack_from(data, at)
            if op != OP_METADATA or at + 9 + length > summary_start:
                raise ScanError("corrupt: metadata index points at no metadata record")
            name, pairs = _metadata(data, at + 9, at + 9 + length)
            if name == RECORD_NAME:
                found = pairs
    except (struct.error, UnicodeDecodeError, IndexError) as exc:
        raise ScanError(f"corrupt: {exc}") from None
    if found is None:
        raise ScanError(f"no Metadata record named {RECORD_NAME!r}")
    return found


def _records(data: bytes, start: int, stop: int):
    """(opcode, content start, content end) of each record in data[start:stop]."""
    at = start
    while at < stop:
        op, length = _RECORD.unpack_from(data, at)
        content = at + 9
        if content + length > stop:
            raise ScanError(f"corrupt: record at byte {at} runs past its section")
        yield op, content, content + length
        at = content + length


def _string(data: bytes, at: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(data, at)
    end = at + 4 + n
    if end > len(data):
        raise IndexError("string past the end of the file")
    return data[at + 4 : end].decode("utf-8"), end


def _metadata(data: bytes, at: int, end: int) -> tuple[str, dict[str, str]]:
    name, at = _string(data, at)
    (size,) = _U32.unpack_from(data, at)
    at += 4
    stop = at + size
    if stop > end:
        raise IndexError("metadata map past its record")
    pairs: dict[str, str] = {}
    while at < stop:
        key, at = _string(data, at)
        value, at = _string(data, at)
        pairs[key] = value
    return name, pairs


def _check_data_crc(data: bytes, summary_start: int) -> None:
    at = summary_start - DATA_END_BYTES
    if at < len(MAGIC):
        return
    opcode, length, crc = struct.unpack_from("<BQI", data, at)
    if opcode == OP_DATA_END and length == 4 and crc and zlib.crc32(data[:at]) != crc:
        raise ScanError("corrupt: data section CRC mismatch")
