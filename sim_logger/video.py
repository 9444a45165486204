"""H.264 for the episode: Annex-B access units for the MCAP, and an MP4 for browsers.

Two encodes of ~76 small frames (a few tens of ms each) are simpler than
rewriting one bitstream between the two packagings: the MCAP needs in-band
SPS/PPS on every keyframe and one frame per message (Foxglove's
CompressedVideo), the MP4 wants global headers and ``+faststart``. Both use
one x264 thread and no lookahead (B-frames and mb-tree made the MP4 differ by
a byte between processes), and frames are converted to YUV once, here, in
integer arithmetic: swscale's RGB->YUV picks SIMD paths by buffer alignment.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np

from affordlake.atomic import atomic_path


def rgb_to_yuv420p(rgb: np.ndarray) -> np.ndarray:
    """BT.601 limited-range YUV 4:2:0 as PyAV's (height * 3 / 2, width) plane layout.

    Integer arithmetic only (exact, the same on every machine), on planar
    uint16 copies of r, g, b (66*255 + 129*255 + 25*255 + 128 < 2**16);
    chroma from the 2x2 sums. About 0.6 ms a 320x240 frame.
    """
    h, w = rgb.shape[:2]
    planes = np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.uint16)
    r, g, b = planes
    y = (66 * r + 129 * g + 25 * b + 128) >> 8
    y += 16
    quad = planes[:, 0::2, 0::2] + planes[:, 1::2, 0::2] + planes[:, 0::2, 1::2]
    quad += planes[:, 1::2, 1::2]  # sums of 4 pixels, <= 1020
    qr, qg, qb = quad.astype(np.int32)
    u = ((-38 * qr - 74 * qg + 112 * qb + 512) >> 10) + 128
    v = ((112 * qr - 94 * qg - 18 * qb + 512) >> 10) + 128
    out = np.empty((h * 3 // 2, w), dtype=np.uint8)
    out[:h] = np.minimum(y, 255)
    out[h : h + h // 4] = np.clip(u, 0, 255).reshape(h // 4, w)
    out[h + h // 4 :] = np.clip(v, 0, 255).reshape(h // 4, w)
    return out


def _frame(planes: np.ndarray, pts: int):
    import av

    frame = av.VideoFrame.from_ndarray(planes, format="yuv420p")
    frame.pts = pts
    return frame


def _size(planes: np.ndarray) -> tuple[int, int]:
    """(width, height) of a YUV 4:2:0 plane array."""
    return planes.shape[1], planes.shape[0] * 2 // 3


X264_STREAM = {
    "tune": "zerolatency",  # no lookahead: one packet out per frame in
    "preset": "veryfast",
    "x264-params": "bframes=0:repeat-headers=1:threads=1:sliced-threads=0",
}


def encode_annexb(frames: list[np.ndarray], fps: float) -> list[bytes]:
    """One H.264 access unit (Annex B) per frame; keyframe every second, headers repeated.

    ``frames``: YUV 4:2:0 planes (:func:`rgb_to_yuv420p`), converted once for both encodes.
    """
    import av

    if not frames:
        return []
    w, h = _size(frames[0])
    ctx = av.CodecContext.create("libx264", "w")
    ctx.width, ctx.height = w, h
    ctx.pix_fmt = "yuv420p"
    ctx.time_base = Fraction(1, int(round(fps)))
    ctx.framerate = Fraction(int(round(fps)), 1)
    ctx.gop_size = int(round(fps))
    ctx.thread_count = 1
    ctx.options = dict(X264_STREAM, crf="23")
    out: list[bytes] = []
    for i, planes in enumerate(frames):
        out.extend(bytes(pkt) for pkt in ctx.encode(_frame(planes, i)))
    out.extend(bytes(pkt) for pkt in ctx.encode(None))
    if len(out) != len(frames):
        raise RuntimeError(f"x264 gave {len(out)} packets for {len(frames)} frames")
    return out


def write_mp4(target: Path, frames: list[np.ndarray], fps: float) -> None:
    """An H.264 (yuv420p) MP4 with the index up front, written atomically (YUV planes in)."""
    import av

    w, h = _size(frames[0])
    with (
        atomic_path(Path(target)) as tmp,
        av.open(str(tmp), "w", format="mp4", options={"movflags": "+faststart"}) as out,
    ):
        stream = out.add_stream("libx264", rate=int(round(fps)))
        stream.width, stream.height = w, h
        stream.pix_fmt = "yuv420p"
        stream.codec_context.thread_count = 1
        # No lookahead, B-frames or mb-tree (zerolatency): with them x264's
        # output was seen to differ by a byte between two runs of the same
        # frames in different processes; without them it never did.
        stream.options = {
            "tune": "zerolatency",
            "preset": "veryfast",
            "crf": "23",
            "x264-params": "bframes=0:threads=1:sliced-threads=0",
        }
        for i, planes in enumerate(frames):
            for pkt in stream.encode(_frame(planes, i)):
                out.mux(pkt)
        for pkt in stream.encode(None):
            out.mux(pkt)
