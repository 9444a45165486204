"""An episode's per-step Foxglove messages, encoded for all its samples at once: the
bytes protobuf's serialiser (upb) gives for the fields the per-step templates set.

Setting ~100 fields of a FrameTransforms per pose sample in Python cost more than the
physics it logs; here the fixed parts of a message are encoded once and the numbers are
laid in with numpy, one byte matrix per message layout. Protobuf's wire format: each
field is a tag (number << 3 | wire type) and its value, fields in number order; a
sub-message, string or bytes field is its length (varint) then its bytes; a double is
8 little-endian bytes. A proto3 double without presence is left out when its bits are
all zero (+0.0; -0.0 is written); JointState's position and velocity have presence and
are always written. tests/test_sim_mcap.py checks every encoder against protobuf's.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np

_DOUBLE_TAGS = (b"\x09", b"\x11", b"\x19", b"\x21")  # fields 1-4, wire type 1 (64-bit)


_ONE_BYTE = [bytes([v]) for v in range(0x80)]


def varint(value: int) -> bytes:
    """A protobuf base-128 varint (a negative int64 as its 64-bit two's complement)."""
    if 0 <= value < 0x80:
        return _ONE_BYTE[value]
    value &= (1 << 64) - 1
    out = bytearray()
    while value > 0x7F:
        out.append(value & 0x7F | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


def length_delimited(number: int, payload: bytes) -> bytes:
    """Field ``number`` (a sub-message, string or bytes) holding ``payload``."""
    return varint(number << 3 | 2) + varint(len(payload)) + payload


@functools.lru_cache(maxsize=8192)  # every episode's samples are at the same times
def timestamp_body(t_ns: int) -> bytes:
    """A google.protobuf.Timestamp set from ``t_ns`` (seconds, nanos), zero fields left out."""
    seconds, nanos = divmod(t_ns, 1_000_000_000)
    return (b"\x08" + varint(seconds) if seconds else b"") + (
        b"\x10" + varint(nanos) if nanos else b""
    )


@functools.lru_cache(maxsize=8192)
def timestamp_field(t_ns: int) -> bytes:
    """A message's ``timestamp`` (field 1), set."""
    return length_delimited(1, timestamp_body(t_ns))


def _padded(strings: Sequence[bytes], width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Byte strings as rows of a uint8 matrix, zero-padded to ``width``, and which bytes are
    theirs (True) and which padding."""
    width = max(map(len, strings), default=0) if width is None else width
    lengths = np.array([len(b) for b in strings])
    values = np.frombuffer(b"".join(b.ljust(width, b"\0") for b in strings), np.uint8)
    return values.reshape(len(strings), width), np.arange(width) < lengths[:, None]


def _const(data: bytes) -> tuple[np.ndarray, None]:
    return np.frombuffer(data, np.uint8), None


def _doubles(values: np.ndarray, tags: Sequence[bytes]) -> np.ndarray:
    """(..., k) numbers as (..., k * 9) bytes: each its tag then its little-endian double."""
    values = np.ascontiguousarray(values, dtype="<f8")
    cells = np.empty((*values.shape, 9), np.uint8)
    cells[..., 0] = np.frombuffer(b"".join(tags), np.uint8)
    cells[..., 1:] = values.view(np.uint8).reshape(*values.shape, 8)
    return cells.reshape(*values.shape[:-1], -1)


def _concat(pieces: list[tuple[np.ndarray, np.ndarray | None]], lead: tuple[int, ...]):
    """Pieces side by side along the last axis, each (bytes, which are kept; None: all)
    broadcast to ``lead`` + its width."""
    shapes = [lead + v.shape[-1:] for v, _ in pieces]
    values = [np.broadcast_to(v, shape) for (v, _), shape in zip(pieces, shapes, strict=True)]
    keep = [
        np.broadcast_to(True if k is None else k, shape)
        for (_, k), shape in zip(pieces, shapes, strict=True)
    ]
    return np.concatenate(values, axis=-1), np.concatenate(keep, axis=-1)


def _messages(values: np.ndarray, keep: np.ndarray) -> list[bytes]:
    """Row i's kept bytes, in order, for each row of (n, ...) ``values``."""
    n = len(values)
    keep = keep.reshape(n, -1)
    data = values.reshape(n, -1)[keep].tobytes()
    out, start = [], 0
    for end in np.cumsum(keep.sum(axis=1)).tolist():
        out.append(data[start:end])
        start = end
    return out


def _stamps(times_ns: Sequence[int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each time's Timestamp body, padded to the longest, its bytes kept, and its length."""
    bodies = [timestamp_body(t) for t in times_ns]
    values, keep = _padded(bodies)
    return values, keep, np.array([len(b) for b in bodies], dtype=np.int64)


def _length_varint(lengths: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths (< 2**14) as 2-byte varints, the second byte kept only when needed."""
    if lengths.size and lengths.max() >= 1 << 14:
        raise ValueError("a message part longer than 16 kB")
    big = lengths >= 0x80
    values = np.stack([lengths & 0x7F | big * 0x80, lengths >> 7], axis=-1).astype(np.uint8)
    return values, np.stack([np.ones_like(big), big], axis=-1)


def frame_transforms(
    frames: Sequence[tuple[str, str]], poses: np.ndarray, times_ns: Sequence[int]
) -> list[bytes]:
    """One foxglove.FrameTransforms per sample: ``poses`` (n, len(frames), 7) world
    [x, y, z, qx, qy, qz, qw], frame j from ``frames[j]`` = (parent, child).

    Every transform is laid out at its longest (each double written, the timestamp and
    the frame names padded), then the bytes a serialiser leaves out are dropped.
    """
    poses = np.ascontiguousarray(poses, dtype=float)
    n, count = len(times_ns), len(frames)
    stamp, stamp_keep, stamp_length = _stamps(times_ns)
    names = [length_delimited(2, p.encode()) + length_delimited(3, c.encode()) for p, c in frames]
    name_values, name_keep = _padded(names)
    written = poses.view(np.uint64) != 0  # (n, count, 7): the doubles not left out
    translation = 9 * written[..., :3].sum(axis=-1)
    rotation = 9 * written[..., 3:].sum(axis=-1)
    name_lengths = np.array([len(b) for b in names])
    body = 2 + stamp_length[:, None] + name_lengths + 2 + translation + 2 + rotation
    length, length_keep = _length_varint(body)
    cells = _doubles(poses, _DOUBLE_TAGS[:3] + _DOUBLE_TAGS)
    cell_keep = np.repeat(written, 9, axis=-1)
    values, keep = _concat(
        [
            _const(b"\x0a"),  # FrameTransforms.transforms (1)
            (length, length_keep),
            _const(b"\x0a"),  # FrameTransform.timestamp (1)
            (stamp_length[:, None, None].astype(np.uint8), None),
            (stamp[:, None], stamp_keep[:, None]),
            (name_values, name_keep),  # parent_frame_id (2), child_frame_id (3)
            _const(b"\x22"),  # translation (4)
            (translation[..., None].astype(np.uint8), None),
            (cells[..., :27], cell_keep[..., :27]),
            _const(b"\x2a"),  # rotation (5)
            (rotation[..., None].astype(np.uint8), None),
            (cells[..., 27:], cell_keep[..., 27:]),
        ],
        (n, count),
    )
    return _messages(values, keep)


def joint_states(
    names: Sequence[str],
    positions: np.ndarray,
    velocities: np.ndarray | None,
    times_ns: Sequence[int],
) -> list[bytes]:
    """One foxglove.JointStates per sample: (n, len(names)) positions and velocities; a
    command (``velocities`` None) has positions only."""
    n, count = len(times_ns), len(names)
    stamp, stamp_keep, stamp_length = _stamps(times_ns)
    heads = []
    for name in names:
        joint_name = length_delimited(1, name.encode())
        body = len(joint_name) + 9 + (9 if velocities is not None else 0)
        heads.append(b"\x12" + varint(body) + joint_name)  # JointStates.joints (2)
    head_values, head_keep = _padded(heads)
    numbers = positions if velocities is None else np.stack([positions, velocities], axis=-1)
    numbers = np.asarray(numbers, dtype=float).reshape(n, count, -1)
    joints = _concat(
        [
            (head_values, head_keep),
            (_doubles(numbers, _DOUBLE_TAGS[1 : 1 + numbers.shape[-1]]), None),
        ],
        (n, count),
    )
    values, keep = _concat(
        [
            _const(b"\x0a"),  # JointStates.timestamp (1)
            (stamp_length[:, None].astype(np.uint8), None),
            (stamp, stamp_keep),
            (joints[0].reshape(n, -1), joints[1].reshape(n, -1)),
        ],
        (n,),
    )
    return _messages(values, keep)


class CloudEncoder:
    """foxglove.PointCloud messages of one frame and field list: the timestamp (field 1),
    the fixed fields 2-5 encoded once, then the points (field 6, left out when empty)."""

    def __init__(self, template) -> None:
        """``template``: a PointCloud with every field but the timestamp and data set."""
        fixed = type(template)()
        fixed.CopyFrom(template)
        fixed.ClearField("timestamp")
        fixed.ClearField("data")
        self.fixed = fixed.SerializeToString()

    def encode(self, t_ns: int, data: bytes) -> bytes:
        head = timestamp_field(t_ns) + self.fixed
        return head + length_delimited(6, data) if data else head
