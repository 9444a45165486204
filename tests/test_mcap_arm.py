"""The raw episode MCAP draws the arm: the URDF on /robot_description, the object's mesh as a
SceneUpdate, times on a fixed 2026 clock; and files of schema_version 4 still read the same."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from frozen_writers import frozen_writer

from affordlake.lake import Lake
from affordlake.sim_logger.mcap_writer import (
    LOG_TIME_ORIGIN_NS,
    OBJECT_MESH_FRAME,
    TOPIC_OBJECT_MESH,
    TOPIC_ROBOT_DESCRIPTION,
    robot_description,
)
from affordlake.sim_logger.reader import read_episode, read_metadata

EPISODE = ("002_master_chef_can", "002_master_chef_can-s0-0001")
SCREENSHOT_TOOL = Path(__file__).resolve().parents[2] / "shared" / "tools" / "rerun-screenshot.py"


def _path(sim_lake) -> Path:
    return Lake(sim_lake).episode_mcap(*EPISODE)


def _rerun() -> str:
    exe = Path(sys.executable).with_name("rerun")
    found = str(exe) if exe.is_file() else shutil.which("rerun")
    if not found:
        pytest.skip("no rerun CLI")
    return found


def _package_path() -> str:
    import pybullet_data

    return str(Path(pybullet_data.getDataPath()) / "franka_panda")


def _messages(path: Path, topic: str) -> list:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        reader = make_reader(f)
        return [(s, c, m) for s, c, m in reader.iter_messages(topics=[topic])]


def test_robot_description_is_the_urdf_as_a_ros2_string(sim_lake):
    (schema, channel, message), *rest = _messages(_path(sim_lake), TOPIC_ROBOT_DESCRIPTION)
    assert not rest
    assert (schema.name, schema.encoding, channel.message_encoding) == (
        "std_msgs/msg/String",
        "ros2msg",
        "cdr",
    )
    assert schema.data == b"string data"
    assert message.log_time == message.publish_time == LOG_TIME_ORIGIN_NS
    # CDR: little-endian encapsulation header, uint32 length counting the NUL, the bytes, NUL
    assert message.data[:4] == b"\x00\x01\x00\x00"
    (length,) = struct.unpack("<I", message.data[4:8])
    text = message.data[8 : 8 + length]
    assert text.endswith(b"\0") and len(message.data) == 8 + length
    urdf = text[:-1].decode()
    assert urdf == robot_description()
    from mcap_ros2.decoder import DecoderFactory  # a real ROS 2 reader agrees

    decode = DecoderFactory().decoder_for(channel.message_encoding, schema)
    assert decode(message.data).data == urdf
    assert '<robot name="panda"' in urdf and 'filename="package://meshes/visual/link1.obj"' in urdf


def test_object_mesh_is_a_frame_locked_scene_entity(sim_lake):
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    from affordlake.sim_logger.objects import default_catalog

    (_, _, message), *rest = _messages(_path(sim_lake), TOPIC_OBJECT_MESH)
    assert not rest and message.log_time == LOG_TIME_ORIGIN_NS
    update = SceneUpdate.FromString(message.data)
    (entity,) = update.entities
    assert (entity.id, entity.frame_id, entity.frame_locked) == ("object", OBJECT_MESH_FRAME, True)
    (triangles,) = entity.triangles
    mesh = {s.object_id: s for s in default_catalog()}[EPISODE[0]].mesh
    points = np.array([[p.x, p.y, p.z] for p in triangles.points])
    assert np.array_equal(points, mesh.vertices)
    assert np.array_equal(np.array(triangles.indices).reshape(-1, 3), mesh.faces)


def test_times_run_on_the_2026_clock(sim_lake):
    from mcap.reader import make_reader

    with open(_path(sim_lake), "rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert stats.message_start_time == LOG_TIME_ORIGIN_NS == 1_767_225_600 * 10**9
    assert stats.message_end_time == LOG_TIME_ORIGIN_NS + 5 * 10**9
    meta = read_metadata(_path(sim_lake))
    assert meta["log_time_origin_ns"] == str(LOG_TIME_ORIGIN_NS) and meta["schema_version"] == "5"
    log = read_episode(_path(sim_lake))
    assert log.times_s[0] == 0.0 and log.times_s[-1] == pytest.approx(5.0, abs=1e-9)


def _old_writer():
    return frozen_writer("mcap_writer_schema4")


def test_a_schema_4_file_reads_as_it_did(sim_episode, tmp_path):
    """The writer of schema_version 4 (kept verbatim in tests/data) and this one, same episode:
    the reader gives the same arrays from both, though the old file's times start at 0 ns."""
    from affordlake.sim_logger.mcap_writer import episode_metadata, write_episode_mcap

    rec = sim_episode("025_mug", index=1)
    new_meta = episode_metadata(rec, {"object_id": "025_mug"}, "", {})
    old_meta = {k: v for k, v in new_meta.items() if k != "log_time_origin_ns"}
    old_meta["schema_version"] = "4"
    points = np.zeros((4, 3))
    _old_writer().write_episode_mcap(tmp_path / "old.mcap", rec, [], old_meta, points)
    write_episode_mcap(tmp_path / "new.mcap", rec, [], new_meta, points)
    assert not _messages(tmp_path / "old.mcap", TOPIC_ROBOT_DESCRIPTION)
    assert _messages(tmp_path / "old.mcap", "/tf")[0][2].log_time == 0
    old, new = read_episode(tmp_path / "old.mcap"), read_episode(tmp_path / "new.mcap")
    assert len(old.times_s) == 301 and np.array_equal(old.times_s, new.times_s)
    assert np.array_equal(old.object_poses, new.object_poses)
    assert np.array_equal(old.joint_positions, new.joint_positions)
    assert old.link_poses.keys() == new.link_poses.keys()
    assert [c.time_s for c in old.contacts] == [c.time_s for c in new.contacts]
    assert [c.normal_force_n for c in old.contacts] == [c.normal_force_n for c in new.contacts]
    assert len(old.contacts) == sum(len(step.forces) for step in rec.contacts)


def _asset_blobs(rerun: str, mcap: Path, rrd: Path, env: dict) -> int:
    subprocess.run(
        [rerun, "mcap", "convert", str(mcap), "--application-id", "affordlake", "-o", str(rrd)],
        check=True,
        capture_output=True,
        timeout=60,
        env=env,
    )
    printed = subprocess.run(
        [rerun, "rrd", "print", "-v", str(rrd)],
        check=True,
        capture_output=True,
        text=True,
        timeout=60,
    ).stdout
    return printed.count("Asset3D:blob")


def test_rerun_imports_the_arm_meshes_where_package_paths_resolve(sim_lake, tmp_path):
    rerun = _rerun()
    env = {k: v for k, v in os.environ.items() if k != "ROS_PACKAGE_PATH"}
    with_path = _asset_blobs(
        rerun, _path(sim_lake), tmp_path / "a.rrd", {**env, "ROS_PACKAGE_PATH": _package_path()}
    )
    without = _asset_blobs(rerun, _path(sim_lake), tmp_path / "b.rrd", env)
    assert with_path == 22  # the Panda URDF's visual and collision meshes
    assert without == 0


def _screenshot(out: Path, mcap: Path, env: dict) -> np.ndarray:
    import socket

    with socket.socket() as s:  # a free port: other sessions may run a viewer too
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    at = LOG_TIME_ORIGIN_NS / 1e9 + 2.5  # the tool sets the time as seconds on the timeline
    done = subprocess.run(
        [sys.executable, str(SCREENSHOT_TOOL), str(out), str(mcap)]
        + ["--at", repr(at), "--timeline", "message_log_time", "--port", str(port)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    if done.returncode == 2 or not out.is_file():
        pytest.skip(f"the headless Rerun viewer did not start: {done.stdout[-300:]}")
    assert done.returncode == 0, done.stdout + done.stderr  # no view reports a problem
    from PIL import Image

    return np.asarray(Image.open(out).convert("RGB")).astype(int)


def _arm_pixels(image: np.ndarray) -> int:
    """Light grey pixels (the Panda's white meshes, shaded) in the 3D view (left third)."""
    h, w, _ = image.shape
    view = image[int(0.06 * h) : int(0.75 * h), int(0.11 * w) : int(0.47 * w)]
    grey = (view.min(axis=2) > 150) & (view.max(axis=2) - view.min(axis=2) < 20)
    return int(grey.sum())


@pytest.mark.slow
def test_screenshot_of_the_raw_mcap_shows_the_arm_at_2_5_s(sim_lake, tmp_path):
    if not SCREENSHOT_TOOL.is_file():
        pytest.skip(f"{SCREENSHOT_TOOL} not present (the shared headless Rerun screenshot tool)")
    if not list(Path("/usr/share/vulkan/icd.d").glob("lvp_icd*.json")):
        pytest.skip("no software Vulkan driver (Debian: mesa-vulkan-drivers, .ci/system-packages)")
    env = {k: v for k, v in os.environ.items() if k != "ROS_PACKAGE_PATH"}
    drawn = _screenshot(
        tmp_path / "arm.png", _path(sim_lake), {**env, "ROS_PACKAGE_PATH": _package_path()}
    )
    bare = _screenshot(tmp_path / "bare.png", _path(sim_lake), env)
    assert _arm_pixels(drawn) > 20_000  # the arm's meshes fill a good part of the view
    assert _arm_pixels(drawn) > 10 * max(_arm_pixels(bare), 1)
