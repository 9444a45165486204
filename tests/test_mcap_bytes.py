"""Issue 30's cheaper episode writer gives the bytes the protobuf one gave: the bulk
encoders against protobuf's serialiser, the chunk writer against mcap's Writer, and whole
episodes against the writer before the change (kept verbatim in tests/data)."""

from __future__ import annotations

import io
from dataclasses import replace

import numpy as np
import pytest
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from frozen_writers import frozen_writer
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from affordlake.sim_logger import bulk_encode
from affordlake.sim_logger.mcap_chunks import CHUNK_SIZE, EpisodeMcapWriter
from affordlake.sim_logger.mcap_writer import (
    CONTACT_FIELDS,
    MCAP_LIBRARY,
    episode_metadata,
    write_episode_mcap,
)

T0 = 1_767_225_600_000_000_000
# times with and without nanoseconds, a second's start, 0 (an empty Timestamp), one < 2**21
TIMES = [T0, T0 + 16_666_667, T0 + 999_999_999, T0 + 2_000_000_000, 0, 1_500_000]


def _protobuf_writer():
    return frozen_writer("mcap_writer_protobuf")


def _stamp(message, t_ns: int) -> None:
    message.timestamp.seconds, message.timestamp.nanos = divmod(t_ns, 1_000_000_000)


def test_frame_transforms_are_protobufs_bytes():
    rng = np.random.default_rng(0)
    # a long frame name makes a transform longer than 127 bytes (a 2-byte length)
    frames = [("world", "object"), ("world", "scene/" + "x" * 40), ("a", "b")]
    poses = rng.normal(size=(len(TIMES), len(frames), 7))
    poses[0, 0, 1] = 0.0  # left out
    poses[1, 1, :3] = 0.0  # an empty translation, still written
    poses[2, 2] = -0.0  # written: its bits are not zero
    poses[3, :, 3:] = 0.0
    got = bulk_encode.frame_transforms(frames, poses, TIMES)
    for i, t in enumerate(TIMES):
        msg = FrameTransforms()
        for (parent, child), pose in zip(frames, poses[i], strict=True):
            tf = msg.transforms.add(parent_frame_id=parent, child_frame_id=child)
            _stamp(tf, t)
            tf.translation.x, tf.translation.y, tf.translation.z = pose[:3]
            tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = pose[3:]
        assert got[i] == msg.SerializeToString(), i
    poses[0, 0, 1] = 1.0
    assert len(bulk_encode.frame_transforms(frames, poses, TIMES)[0]) == len(got[0]) + 9


@pytest.mark.parametrize("with_velocities", [True, False])
def test_joint_states_are_protobufs_bytes(with_velocities):
    names = ["j1", "panda_finger_joint2", "k" * 130]  # a joint longer than 127 bytes
    rng = np.random.default_rng(1)
    positions = rng.normal(size=(len(TIMES), len(names)))
    positions[0] = 0.0  # has presence: written
    velocities = rng.normal(size=positions.shape) if with_velocities else None
    got = bulk_encode.joint_states(names, positions, velocities, TIMES)
    for i, t in enumerate(TIMES):
        msg = JointStates()
        _stamp(msg, t)
        for j, name in enumerate(names):
            joint = msg.joints.add(name=name, position=positions[i, j])
            if with_velocities:
                joint.velocity = velocities[i, j]
        assert got[i] == msg.SerializeToString(), i


def test_point_clouds_are_protobufs_bytes():
    from affordlake.sim_logger.mcap_writer import WORLD, _point_cloud

    template = _point_cloud(WORLD, CONTACT_FIELDS, np.zeros((0, 7)), 0)
    cloud = bulk_encode.CloudEncoder(template)
    for t, data in zip(TIMES, [b"", b"\x01" * 28, b"\x00" * 300, b"", b"ab", b"c"], strict=True):
        msg = PointCloud()
        msg.CopyFrom(template)
        _stamp(msg, t)
        msg.data = data
        assert cloud.encode(t, data) == msg.SerializeToString()


def _start(make, metadata):
    """A writer from ``make(stream)`` with the metadata, a schema and three channels."""
    stream = io.BytesIO()
    writer = make(stream)
    writer.add_metadata("episode", metadata)
    schema = writer.register_schema("s", "protobuf", b"schema")
    channels = [writer.register_channel(f"/t{i}", "protobuf", schema) for i in range(3)]
    return stream, writer, channels


def test_chunk_writer_gives_mcaps_bytes():
    """Messages one by one and in runs, across chunks (> 1 MiB), against mcap's Writer."""
    rng = np.random.default_rng(2)
    sizes = rng.integers(0, 90_000, size=60)
    messages = [
        (int(rng.integers(0, 3)), T0 + 1_000 * i, rng.bytes(int(n))) for i, n in enumerate(sizes)
    ]
    assert sum(sizes) > 2 * CHUNK_SIZE
    meta = {"a": "1", "b": "two"}

    def theirs(stream):
        w = McapWriter(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
        w.start(profile="", library=MCAP_LIBRARY)
        return w

    stream, writer, channels = _start(theirs, meta)
    for c, t, data in messages:
        writer.add_message(channels[c], t, data, t)
    writer.finish()
    expected = stream.getvalue()

    stream, writer, channels = _start(lambda s: EpisodeMcapWriter(s, MCAP_LIBRARY), meta)
    for c, t, data in messages[:5]:
        writer.add_message(channels[c], t, data)
    rest = messages[5:]
    writer.add_messages(
        np.array([channels[c] for c, _, _ in rest]),
        np.array([t for _, t, _ in rest]),
        [data for _, _, data in rest],
    )
    writer.finish()
    assert stream.getvalue() == expected


def _episode_files(rec, tmp_path, packets, points=None, mesh=None) -> tuple[bytes, bytes]:
    meta = episode_metadata(rec, {"object_id": rec.object_id}, "", {})
    _protobuf_writer().write_episode_mcap(tmp_path / "old.mcap", rec, packets, meta, points, mesh)
    write_episode_mcap(tmp_path / "new.mcap", rec, packets, meta, points, mesh)
    return (tmp_path / "old.mcap").read_bytes(), (tmp_path / "new.mcap").read_bytes()


def test_an_episode_has_the_bytes_the_protobuf_writer_gave(sim_episode, tmp_path):
    """A line that pushes the object (contacts that start and stop), its hull points and
    mesh, and video packets that fill more than one chunk."""
    from affordlake.sim_logger.objects import default_catalog

    rec = sim_episode("002_master_chef_can", index=1)
    assert len(rec.contacts) > 100
    times = np.arange(76) / 15.0
    rec = replace(rec, frame_times_s=times)
    rng = np.random.default_rng(3)
    packets = [rng.bytes(int(n)) for n in rng.integers(100, 40_000, size=len(times))]
    spec = next(s for s in default_catalog() if s.object_id == rec.object_id)
    points = np.random.default_rng(4).normal(size=(50, 3))
    old, new = _episode_files(rec, tmp_path, packets, points, (spec.mesh.vertices, spec.mesh.faces))
    assert new == old


def test_a_distractor_episode_has_the_bytes_the_protobuf_writer_gave(
    sim_episode, sim_cache, tmp_path
):
    """Two distractors: their frames, hull points and contact clouds (with what they touch)."""
    from affordlake.sim_logger.collision import collision_model
    from affordlake.sim_logger.episode import SimParams, run_episode
    from affordlake.sim_logger.objects import default_catalog

    pool = [(s, collision_model(s, sim_cache)) for s in default_catalog()]
    spec, model = next(p for p in pool if p[0].object_id == "002_master_chef_can")
    params = SimParams(video=False, distractors=2)
    rec = run_episode(sim_episode.client, spec, model, 0, 0, params, pool=pool)
    assert len(rec.distractors) == 2 and any(d.contacts for d in rec.distractors)
    old, new = _episode_files(rec, tmp_path, [])
    assert new == old
