"""The encoder process gives the bytes of the in-process encodes, and says when it fails."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from affordlake.sim_logger.video import encode_annexb, rgb_to_yuv420p, write_mp4
from affordlake.sim_logger.video_process import VideoEncoderError, VideoEncoderProcess

W, H, FPS = 64, 48, 15.0


def _frames(count: int) -> list[np.ndarray]:
    """RGBA frames of a yellow square crossing a gradient (something for x264 to predict)."""
    y, x = np.mgrid[0:H, 0:W]
    out = []
    for i in range(count):
        rgba = np.empty((H, W, 4), np.uint8)
        rgba[..., 0], rgba[..., 1], rgba[..., 2], rgba[..., 3] = 4 * x, 5 * y, 200 - 2 * x, 255
        rgba[10:30, 2 + 3 * i : 22 + 3 * i, :3] = (230, 180, 40)
        out.append(rgba)
    return out


@pytest.fixture
def encoder():
    enc = VideoEncoderProcess()
    yield enc
    enc.close()


def test_streamed_video_has_the_bytes_of_the_serial_encodes(encoder, tmp_path):
    frames = _frames(20)  # more than a second: two keyframes
    encoder.start(tmp_path / "streamed.mp4", W, H, FPS)
    for rgba in frames:
        encoder.add(rgba)
    packets = encoder.end()

    planes = [rgb_to_yuv420p(f[:, :, :3]) for f in frames]
    write_mp4(tmp_path / "serial.mp4", planes, FPS)
    assert packets == encode_annexb(planes, FPS)
    assert len(packets) == 20
    assert (tmp_path / "streamed.mp4").read_bytes() == (tmp_path / "serial.mp4").read_bytes()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["serial.mp4", "streamed.mp4"]


def test_an_aborted_episode_leaves_no_file_and_the_next_one_encodes(encoder, tmp_path):
    encoder.start(tmp_path / "failed.mp4", W, H, FPS)
    for rgba in _frames(3):
        encoder.add(rgba)
    encoder.abort()
    assert list(tmp_path.iterdir()) == []  # neither the MP4 nor its temporary file

    encoder.start(tmp_path / "next.mp4", W, H, FPS)
    for rgba in _frames(2):
        encoder.add(rgba)
    assert len(encoder.end()) == 2
    assert [p.name for p in tmp_path.iterdir()] == ["next.mp4"]


def test_an_encoding_error_is_raised_at_the_end_with_its_reason(encoder, tmp_path):
    (tmp_path / "a_file").write_text("not a folder")
    encoder.start(tmp_path / "a_file" / "x.mp4", W, H, FPS)
    encoder.add(_frames(1)[0])
    with pytest.raises(VideoEncoderError, match="FileExistsError: .*a_file"):
        encoder.end()
    encoder.start(tmp_path / "ok.mp4", W, H, FPS)  # the process goes on serving
    encoder.add(_frames(1)[0])
    assert len(encoder.end()) == 1


def test_a_killed_encoder_is_an_error_and_the_next_episode_gets_a_new_one(encoder, tmp_path):
    encoder.start(tmp_path / "x.mp4", W, H, FPS)
    encoder._proc.kill()
    encoder._proc.wait()
    with pytest.raises(VideoEncoderError, match="exited"):
        for rgba in _frames(2):
            encoder.add(rgba)
        encoder.end()
    encoder.start(tmp_path / "y.mp4", W, H, FPS)
    encoder.add(_frames(1)[0])
    assert len(encoder.end()) == 1
    assert Path(tmp_path / "y.mp4").is_file()
