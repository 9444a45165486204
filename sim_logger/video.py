"""H.264 for the episode: Annex-B access units for the MCAP, and an MP4 for browsers.

Two encodes of ~76 small frames (a few tens of ms each) are simpler than
rewriting one bitstream between the two packagings: the MCAP needs in-band
SPS/PPS on every keyframe and one frame per message (Foxglove's
CompressedVideo), the MP4 wants global headers and ``+faststart``. Both use
one x264 thread, and frames are converted to YUV here in integer arithmetic:
swscale's RGB->YUV picks SIMD paths by buffer alignment, which was seen to
change a byte of the MP4 between two runs of the same episode.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import numpy as np

from affordlake.atomic import atomic_path


def rgb_to_yuv420p(rgb: np.ndarray) -> np.ndarray:
    """BT.601 limited-range YUV 4:2:0 as PyAV's (height * 3 / 2, width) plane layout."""
    h, w = rgb.shape[:2]
    c = rgb.astype(np.int32)
    r, g, b = c[..., 0], c[..., 1], c[..., 2]
    y = ((66 * r + 129 * g + 25 * b + 128) >> 8) + 16
    # chroma from the 2x2 mean
    q = c.reshape(h // 2, 2, w // 2, 2, 3).sum(axis=(1, 3))
    qr, qg, qb = q[..., 0], q[..., 1], q[..., 2]  # sums of 4 pixels
    u = ((-38 * qr - 74 * qg + 112 * qb + 512) >> 10) + 128
    v = ((112 * qr - 94 * qg - 18 * qb + 512) >> 10) + 128
    out = np.empty((h * 3 // 2, w), dtype=np.uint8)
    out[:h] = np.clip(y, 0, 255)
    out[h : h + h // 4] = np.clip(u, 0, 255).reshape(h // 4, w)
    out[h + h // 4 :] = np.clip(v, 0, 255).reshape(h // 4, w)
    return out


def _frame(rgb: np.ndarray, pts: int):
    import av

    frame = av.VideoFrame.from_ndarray(rgb_to_yuv420p(rgb), format="yuv420p")
    frame.pts = pts
    return frame


X264_STREAM = {
    "tune": "zerolatency",  # no lookahead: one packet out per frame in
    "preset": "veryfast",
    "x264-params": "bframes=0:repeat-headers=1:threads=1:sliced-threads=0",
}


def encode_annexb(frames: list[np.ndarray], fps: float) -> list[bytes]:
    """One H.264 access unit (Annex B) per frame; keyframe every second, headers repeated."""
    import av

    if not frames:
        return []
    h, w = frames[0].shape[:2]
    ctx = av.CodecContext.create("libx264", "w")
    ctx.width, ctx.height = w, h
    ctx.pix_fmt = "yuv420p"
    ctx.time_base = Fraction(1, int(round(fps)))
    ctx.framerate = Fraction(int(round(fps)), 1)
    ctx.gop_size = int(round(fps))
    ctx.thread_count = 1
    ctx.options = dict(X264_STREAM, crf="23")
    out: list[bytes] = []
    for i, rgb in enumerate(frames):
        out.extend(bytes(pkt) for pkt in ctx.encode(_frame(rgb, i)))
    out.extend(bytes(pkt) for pkt in ctx.encode(None))
    if len(out) != len(frames):
        raise RuntimeError(f"x264 gave {len(out)} packets for {len(frames)} frames")
    return out


def write_mp4(target: Path, frames: list[np.ndarray], fps: float) -> None:
    """An H.264 (yuv420p) MP4 with the index up front, written atomically."""
    import av

    h, w = frames[0].shape[:2]
    with (
        atomic_path(Path(target)) as tmp,
        av.open(str(tmp), "w", format="mp4", options={"movflags": "+faststart"}) as out,
    ):
        stream = out.add_stream("libx264", rate=int(round(fps)))
        stream.width, stream.height = w, h
        stream.pix_fmt = "yuv420p"
        stream.codec_context.thread_count = 1
        stream.options = {
            "preset": "veryfast",
            "crf": "23",
            "x264-params": "threads=1:sliced-threads=0",
        }
        for i, rgb in enumerate(frames):
            for pkt in stream.encode(_frame(rgb, i)):
                out.mux(pkt)
        for pkt in stream.encode(None):
            out.mux(pkt)
