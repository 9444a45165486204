"""An episode's two H.264 encodes in a child process, fed each frame as it is rendered.

PyBullet holds the GIL for the whole of a ``getCameraImage`` call, so a thread
of the worker could encode only between renders; a process encodes while the
next frame renders. The child runs ``video.py``'s encoders with their options
(the same bytes as :func:`~affordlake.sim_logger.video.encode_annexb` and
:func:`~affordlake.sim_logger.video.write_mp4`), converts each RGBA frame to
YUV itself, writes the MP4 atomically and hands the Annex-B packets back when
the episode ends, so the worker writes the MCAP after the MP4 as before.

Protocol, over the child's stdin and stdout: messages of one kind byte, a
little-endian uint32 length, then the payload. In: ``S`` (start: width,
height, fps, the MP4's path), ``F`` (one RGBA frame), ``E`` (end), ``A``
(abort: no MP4). Out, after ``E`` or ``A`` only: ``K`` (the packets: a uint32
count, their uint32 lengths, their bytes) or ``X`` (the error, as text).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import signal
import struct
import subprocess
import sys
from pathlib import Path
from typing import BinaryIO

import numpy as np

from affordlake.atomic import atomic_path

_HEADER = struct.Struct("<cI")
_START = struct.Struct("<IId")
_PIPE_BYTES = 1 << 20  # room for a few frames: the renderer never waits on the encoder


class VideoEncoderError(RuntimeError):
    """The encoder process failed or exited; its message says why."""


def _read_exact(stream: BinaryIO, n: int) -> bytes | None:
    chunks, left = [], n
    while left:
        chunk = stream.read(left)
        if not chunk:
            return None
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _read_message(stream: BinaryIO) -> tuple[bytes, bytes] | None:
    header = _read_exact(stream, _HEADER.size)
    if header is None:
        return None
    kind, length = _HEADER.unpack(header)
    payload = _read_exact(stream, length)
    if payload is None:
        return None
    return kind, payload


def _write_message(fd: int, kind: bytes, payload: bytes | memoryview) -> None:
    view = memoryview(_HEADER.pack(kind, len(payload)))
    for part in (view, memoryview(payload).cast("B")):
        while part:
            part = part[os.write(fd, part) :]


class _Session:
    """One episode in the child: the MP4 (atomic) and the Annex-B stream, frame by frame."""

    def __init__(self, payload: bytes) -> None:
        from affordlake.sim_logger.video import AnnexbEncoder, Mp4Encoder

        self.width, self.height, fps = _START.unpack_from(payload)
        self._paths = atomic_path(Path(payload[_START.size :].decode()))
        tmp = self._paths.__enter__()
        try:
            self._mp4 = Mp4Encoder(tmp, self.width, self.height, fps)
        except BaseException as exc:
            self._paths.__exit__(type(exc), exc, exc.__traceback__)
            raise
        self._annexb = AnnexbEncoder(self.width, self.height, fps)

    def add(self, rgba: bytes) -> None:
        from affordlake.sim_logger.video import rgb_to_yuv420p

        frame = np.frombuffer(rgba, dtype=np.uint8).reshape(self.height, self.width, 4)
        planes = rgb_to_yuv420p(frame[:, :, :3])
        self._mp4.add(planes)
        self._annexb.add(planes)

    def end(self) -> list[bytes]:
        """The packets; the MP4 is in place."""
        try:
            packets = self._annexb.finish()
            self._mp4.close()
        except BaseException as exc:
            self.abort(exc)
            raise
        self._paths.__exit__(None, None, None)  # fsync, rename
        return packets

    def abort(self, exc: BaseException | None = None) -> None:
        """Drop the MP4 (its temporary file removed)."""
        exc = exc or _Aborted()
        with contextlib.suppress(Exception):
            self._mp4.close(flush=False)
        with contextlib.suppress(Exception):  # the temporary file removed
            self._paths.__exit__(type(exc), exc, exc.__traceback__)


class _Aborted(Exception):
    pass


def serve(stdin: BinaryIO | None = None, stdout_fd: int | None = None) -> None:
    """The child's loop: sessions until the worker closes the pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the worker's: it closes the pipe
    with contextlib.suppress(AttributeError, OSError):
        # Idle priority: the encoder runs on a core nothing else wants, never in the place of
        # the renderer that feeds it (on a busy machine, at normal priority, each frame's
        # arrival took the renderer's core and the episode ran slower than encoding it
        # serially); on a busy machine the frames wait and are encoded while the worker
        # waits at the episode's end.
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
    stdin = stdin or sys.stdin.buffer
    stdout_fd = sys.stdout.fileno() if stdout_fd is None else stdout_fd
    session: _Session | None = None
    error = ""  # the session's first error: its frames are read and dropped until its end
    while (message := _read_message(stdin)) is not None:
        kind, payload = message
        try:
            if kind == b"S":
                session, error = None, ""
                session = _Session(payload)
            elif kind == b"F":
                if session is not None and not error:
                    session.add(payload)
            elif kind in (b"E", b"A"):
                if kind == b"A" or error:
                    if session is not None:
                        session.abort()
                    reply = (b"X", error.encode()) if error and kind == b"E" else (b"K", _pack([]))
                else:
                    if session is None:
                        raise RuntimeError("end of an episode that did not start")
                    reply = (b"K", _pack(session.end()))
                session, error = None, ""
                _write_message(stdout_fd, *reply)
            else:
                raise RuntimeError(f"unknown message {kind!r}")
        except Exception as exc:
            if kind in (b"E", b"A"):  # the end itself failed: say so now
                session, error = None, ""
                _write_message(stdout_fd, b"X", f"{type(exc).__name__}: {exc}".encode())
            else:
                if session is not None:
                    session.abort(exc)
                error = error or f"{type(exc).__name__}: {exc}"


def _pack(packets: list[bytes]) -> bytes:
    lengths = struct.pack(f"<I{len(packets)}I", len(packets), *map(len, packets))
    return lengths + b"".join(packets)


def _unpack(payload: bytes) -> list[bytes]:
    (count,) = struct.unpack_from("<I", payload)
    lengths = struct.unpack_from(f"<{count}I", payload, 4)
    out, at = [], 4 + 4 * count
    for n in lengths:
        out.append(payload[at : at + n])
        at += n
    return out


class VideoEncoderProcess:
    """The worker's side: start an episode's video, add its frames, end it (or abort).

    The child starts with the worker (its imports out of the first episode's
    time) and again after a failure; it exits when the pipe closes, so a
    worker that dies leaves no encoder behind.
    """

    def __init__(self) -> None:
        self._proc: subprocess.Popen | None = None
        self._open = False
        self._start_process()

    def _start_process(self) -> None:
        code = "from affordlake.sim_logger.video_process import serve; serve()"
        self._proc = subprocess.Popen(
            [sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0
        )
        with contextlib.suppress(OSError):  # a smaller pipe: the renderer waits now and then
            fcntl.fcntl(self._proc.stdin.fileno(), fcntl.F_SETPIPE_SZ, _PIPE_BYTES)

    def _send(self, kind: bytes, payload: bytes | memoryview) -> None:
        if self._proc is None or self._proc.poll() is not None:
            self._failed()
        try:
            _write_message(self._proc.stdin.fileno(), kind, payload)
        except BrokenPipeError:
            self._failed()

    def _failed(self):
        code = self._proc.wait() if self._proc is not None else None
        self._proc = None
        self._open = False
        raise VideoEncoderError(f"the video encoder process exited (code {code})")

    def _reply(self) -> list[bytes]:
        message = _read_message(self._proc.stdout)
        self._open = False
        if message is None:
            self._failed()
        kind, payload = message
        if kind == b"X":
            raise VideoEncoderError(f"video encoding failed: {payload.decode()}")
        return _unpack(payload)

    def start(self, target: Path, width: int, height: int, fps: float) -> None:
        """A new episode whose MP4 goes to ``target`` (atomically, at :meth:`end`)."""
        if self._open:
            self.abort()
        if self._proc is None or self._proc.poll() is not None:
            self._start_process()
        self._send(b"S", _START.pack(width, height, fps) + str(target).encode())
        self._open = True

    def add(self, rgba: np.ndarray) -> None:
        """One rendered (height, width, 4) uint8 frame, C-contiguous."""
        self._send(b"F", memoryview(np.ascontiguousarray(rgba)).cast("B"))

    def end(self) -> list[bytes]:
        """The episode's Annex-B packets, one per frame, once its MP4 is in place."""
        self._send(b"E", b"")
        return self._reply()

    def abort(self) -> None:
        """The episode failed: no MP4."""
        if not self._open:
            return
        self._send(b"A", b"")
        self._reply()

    def close(self) -> None:
        if self._proc is None:
            return
        proc, self._proc = self._proc, None
        proc.stdin.close()
        proc.wait()
        proc.stdout.close()
