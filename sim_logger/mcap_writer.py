"""Write one episode as an MCAP file: zstd chunks, Protobuf Foxglove schemas.

Foxglove and Rerun both draw these messages (see docs/episode-format.md).
Every time in the file is simulated time from the start of the motion, on a
fixed clock that starts at ``LOG_TIME_ORIGIN_NS`` (log_time = publish_time =
header stamp, in ns): a viewer shows a real date instead of 1970, a clock
reading of 00:00:02.5 is 2.5 s into the motion, and a seed still gives the
same bytes on every run. Files written before that start at 0 ns; the
``log_time_origin_ns`` metadata key says which (absent: 0).
"""

from __future__ import annotations

import functools
import itertools
import struct
from pathlib import Path

import numpy as np
from mcap.writer import LIBRARY_IDENTIFIER as MCAP_PYTHON_LIBRARY
from mcap_protobuf import __version__ as mcap_protobuf_version

from affordlake import __version__
from affordlake.atomic import atomic_open
from affordlake.schemas.episode_metadata import (
    PAPER_SCHEMA_VERSION,
    RECORD_NAME,
    SCHEMA_VERSION,
    encode,
)
from affordlake.sim_logger import bulk_encode
from affordlake.sim_logger.episode import ContactStep, EpisodeRecord
from affordlake.sim_logger.joint_states import (
    TOPIC_JOINT_COMMANDS,
    TOPIC_JOINT_STATES,
    urdf_fingerprint,
    urdf_path,
)
from affordlake.sim_logger.mcap_chunks import EpisodeMcapWriter
from affordlake.sim_logger.robot import (
    BASE_LINK,
    BASE_POSITION,
    JOINT_NAMES,
    LINK_NAMES,
    URDF,
    gripper_outline,
)

# The Header's library, as mcap_protobuf's Writer wrote it (the files' bytes stay the same).
MCAP_LIBRARY = f"{MCAP_PYTHON_LIBRARY} mcap-protobuf-support/{mcap_protobuf_version}"

WORLD = "world"
OBJECT_FRAME = "object"
OBJECT_MESH_FRAME = "object_mesh"
EE_FRAME = "ee"
ROBOT_BASE_FRAME = "robot_base"
CAMERA_FRAME = "camera"

TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_CONTACTS = "/contacts"
TOPIC_VIDEO = "/camera/video"
TOPIC_CALIBRATION = "/camera/calibration"
TOPIC_OBJECT_POINTS = "/object/points"  # the collision hulls' vertices, in object_mesh
TOPIC_GRIPPER_POINTS = "/robot/gripper/points"  # a sketch of the open gripper, in ee
# The URDF text (std_msgs/msg/String, ROS 2 CDR), once: Rerun's MCAP importer loads it and
# draws the link meshes on the /tf frames; its package:// paths resolve on ROS_PACKAGE_PATH.
TOPIC_ROBOT_DESCRIPTION = "/robot_description"
TOPIC_OBJECT_MESH = "/object/mesh"  # foxglove.SceneUpdate, once: the object's mesh, object_mesh
# Sim time 0 on the log clock: 2026-01-01T00:00:00Z, in ns since the Unix epoch. The one
# offset between simulated time and every time written (log, publish, header stamps).
LOG_TIME_ORIGIN_NS = 1_767_225_600_000_000_000
# Distractors, by object id: frames scene/<id> (centroid) and scene/<id>/mesh, topics
# /scene/<id>/contacts and /scene/<id>/points (docs/episode-format.md).
SCENE_PREFIX = "scene/"

# x, y, z, normal_x, normal_y, normal_z, normal_force: float32 each.
CONTACT_FIELDS = ("x", "y", "z", "normal_x", "normal_y", "normal_z", "normal_force")
# A distractor's contacts add what each point touches (episode.WITH_ROBOT, ...), as float32.
SCENE_CONTACT_FIELDS = (*CONTACT_FIELDS, "with")


def scene_frame(object_id: str) -> str:
    """A distractor's centroid frame."""
    return SCENE_PREFIX + object_id


def scene_mesh_frame(object_id: str) -> str:
    return f"{SCENE_PREFIX}{object_id}/mesh"


def scene_contacts_topic(object_id: str) -> str:
    return f"/{SCENE_PREFIX}{object_id}/contacts"


def scene_points_topic(object_id: str) -> str:
    return f"/{SCENE_PREFIX}{object_id}/points"


def _ns(times) -> list[int]:
    """Simulated times (s) as times in the file (ns on the log clock, rounded half to even)."""
    scaled = np.rint(np.asarray(times, dtype=float) * 1e9).astype(np.int64)
    return (scaled + LOG_TIME_ORIGIN_NS).tolist()


T0_NS = _ns([0.0])[0]  # the start of the motion, as written


def _stamp(msg_ts, t_ns: int) -> None:
    msg_ts.seconds, msg_ts.nanos = divmod(t_ns, 1_000_000_000)


def _transform(parent: str, child: str, pose: np.ndarray, t_ns: int):
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform

    tf = FrameTransform()
    _fill_transform(tf, parent, child, pose, t_ns)
    return tf


def _fill_transform(tf, parent: str, child: str, pose, t_ns: int) -> None:
    """Fill a FrameTransform in place (``transforms.add()`` avoids a copy per link)."""
    tf.parent_frame_id, tf.child_frame_id = parent, child
    _stamp(tf.timestamp, t_ns)
    tf.translation.x, tf.translation.y, tf.translation.z = pose[:3]
    r = tf.rotation
    r.x, r.y, r.z, r.w = pose[3:7]


def episode_metadata(
    rec: EpisodeRecord, object_meta: dict, video_rel: str, collision: dict
) -> dict[str, str]:
    """The ``episode`` Metadata record: everything ingest needs without reading messages.

    Values go in as Python values; ``schemas.episode_metadata.encode`` writes
    each one as its key declares.
    """

    scene = {"scene": rec.scene_summary()} if rec.distractors else {}
    paper = rec.params.paper_setting
    primitive = {}
    if not paper:
        params = rec.action_params if rec.action_params is not None else rec.action
        primitive = {"action_type": rec.action_type, "action_params": [float(v) for v in params]}
    return encode(
        {
            "episode_id": rec.episode_id,
            "object_id": rec.object_id,
            "seed": rec.seed,
            "index": rec.index,
            "yaw0": rec.yaw0,
            "action": rec.action,
            **primitive,
            "action_frame": rec.params.action_frame,
            "action_origin": rec.action_origin,
            "effect": rec.effect,
            "sim": rec.params.to_json(),
            "schema_version": PAPER_SCHEMA_VERSION if paper else SCHEMA_VERSION,
            "software_version": __version__,
            "object": object_meta,
            "contacts": rec.contact_summary(),
            "start_pose": rec.object_poses[0],
            "end_pose": rec.object_poses[-1],
            "video": video_rel,
            "action_draws": rec.draws,
            "ee_max_error_m": round(rec.ee_max_error_m, 6),
            "collision": collision,
            "frame_count": len(rec.frames),
            "robot": robot_metadata(),
            **scene,
            "log_time_origin_ns": LOG_TIME_ORIGIN_NS,
        }
    )


def collision_metadata(model) -> dict:
    """The ``collision`` key: the collision model's source, parts, volume and centroid."""
    return {
        "source": model.source,
        "parts": len(model.parts),
        "volume_m3": model.mass.volume_m3,
        "centroid_in_mesh_m": [float(v) for v in model.mass.centroid],
    }


def robot_metadata() -> dict:
    """What a viewer needs to draw the arm: the URDF (and its files' sha256), the frame of
    each of its links, and the joints of the JointStates topics."""

    return {
        "urdf": URDF,
        "urdf_package": "pybullet_data",
        **urdf_fingerprint(urdf_path(URDF)),
        "base_link": BASE_LINK,
        "base_frame": ROBOT_BASE_FRAME,
        "link_frames": list(LINK_NAMES),
        "joint_names": list(JOINT_NAMES),
        "joint_states_topic": TOPIC_JOINT_STATES,
        "joint_commands_topic": TOPIC_JOINT_COMMANDS,
    }


def _static_transforms(rec: EpisodeRecord):
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

    cam_pos, cam_q = rec.params.camera.optical_pose()
    msg = FrameTransforms()
    msg.transforms.append(
        _transform(WORLD, ROBOT_BASE_FRAME, np.array([*BASE_POSITION, 0, 0, 0, 1.0]), T0_NS)
    )
    msg.transforms.append(_transform(WORLD, CAMERA_FRAME, np.concatenate([cam_pos, cam_q]), T0_NS))
    msg.transforms.append(
        _transform(OBJECT_FRAME, OBJECT_MESH_FRAME, rec.mesh_from_centroid, T0_NS)
    )
    msg.transforms.append(
        _transform(ROBOT_BASE_FRAME, BASE_LINK, np.array([0, 0, 0, 0, 0, 0, 1.0]), T0_NS)
    )
    for d in rec.distractors:
        oid = d.spec.object_id
        msg.transforms.append(
            _transform(scene_frame(oid), scene_mesh_frame(oid), d.mesh_from_centroid, T0_NS)
        )
    return msg


def _calibration(rec: EpisodeRecord):
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration

    cam = rec.params.camera
    k = cam.intrinsics()
    msg = CameraCalibration(frame_id=CAMERA_FRAME, width=cam.width, height=cam.height)
    _stamp(msg.timestamp, T0_NS)
    msg.distortion_model = "plumb_bob"
    msg.D.extend([0.0] * 5)
    msg.K.extend(k.reshape(-1).tolist())
    msg.R.extend([1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0])
    msg.P.extend([k[0, 0], 0, k[0, 2], 0, 0, k[1, 1], k[1, 2], 0, 0, 0, 1.0, 0])
    return msg


def _point_cloud(frame: str, fields: tuple[str, ...], data: np.ndarray, t_ns: int):
    from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

    msg = PointCloud(frame_id=frame, point_stride=4 * len(fields))
    _stamp(msg.timestamp, t_ns)
    msg.pose.orientation.w = 1.0
    for i, name in enumerate(fields):
        msg.fields.append(
            PackedElementField(name=name, offset=4 * i, type=PackedElementField.FLOAT32)
        )
    msg.data = np.asarray(data, dtype="<f4").tobytes()
    return msg


def _contact_clouds(steps: list[ContactStep], with_others: bool) -> list[bytes]:
    """Each step's points as PointCloud data (float32 rows: position, normal, force, and a
    distractor's ``with``), converted for all steps at once."""
    if not steps:
        return []
    columns = [
        np.concatenate([s.positions for s in steps]),
        np.concatenate([s.normals for s in steps]),
        np.concatenate([s.forces for s in steps])[:, None],
    ]
    if with_others:
        columns.append(np.concatenate([s.others for s in steps])[:, None])
    data = np.column_stack(columns).astype("<f4").tobytes()
    row = 4 * (len(SCENE_CONTACT_FIELDS) if with_others else len(CONTACT_FIELDS))
    out, at = [], 0
    for s in steps:
        end = at + row * len(s.forces)
        out.append(data[at:end])
        at = end
    return out


def _contact_events(steps, fields, dt: float, end_s: float) -> tuple[list[int], list[bytes]]:
    """(times, PointClouds): contacts each step they exist; an empty cloud at t = 0 and at
    the step after a contact ends, so a viewer never keeps showing a stale contact."""
    cloud = bulk_encode.CloudEncoder(_point_cloud(WORLD, fields, np.zeros((0, len(fields))), 0))
    clouds = _contact_clouds(steps, with_others=fields == SCENE_CONTACT_FIELDS)
    times, messages = [T0_NS], [cloud.encode(T0_NS, b"")]
    if not steps:
        return times, messages
    at = np.array([step.time_s for step in steps])
    ends = at + dt
    following = np.append(at[1:], np.inf)  # the last step: no next contact
    closes = ((following > ends + dt / 2) & (ends <= end_s + dt / 2)).tolist()
    encode = cloud.encode
    for ns, data, close, end_ns in zip(_ns(at), clouds, closes, _ns(ends), strict=True):
        times.append(ns)
        messages.append(encode(ns, data))
        if close:
            times.append(end_ns)
            messages.append(encode(end_ns, b""))
    return times, messages


ROS2_STRING_SCHEMA = "string data"  # std_msgs/msg/String, as a ros2msg schema


@functools.cache
def robot_description() -> str:
    """The arm's URDF text as pybullet_data ships it (mesh paths ``package://meshes/...``)."""

    return urdf_path(URDF).read_text()


def cdr_string(text: str) -> bytes:
    """A std_msgs/msg/String in ROS 2's CDR (little-endian header, length with the NUL)."""
    data = text.encode() + b"\0"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(data)) + data


def _object_scene(vertices: np.ndarray, faces: np.ndarray):
    """The object's mesh as one frame-locked SceneEntity (a triangle list) on object_mesh."""
    from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

    msg = SceneUpdate()
    entity = msg.entities.add(id="object", frame_id=OBJECT_MESH_FRAME, frame_locked=True)
    _stamp(entity.timestamp, T0_NS)
    triangles = entity.triangles.add()
    triangles.pose.orientation.w = 1.0
    triangles.color.r, triangles.color.g, triangles.color.b, triangles.color.a = 0.9, 0.63, 0.16, 1
    for x, y, z in np.asarray(vertices, dtype=float).tolist():
        triangles.points.add(x=x, y=y, z=z)
    triangles.indices.extend(np.asarray(faces, dtype=np.int64).reshape(-1).tolist())
    return msg


def write_episode_mcap(
    target: Path,
    rec: EpisodeRecord,
    video_packets: list[bytes],
    metadata: dict[str, str],
    object_points: np.ndarray | None = None,
    object_mesh: tuple[np.ndarray, np.ndarray] | None = None,
) -> None:
    """Write ``rec`` to ``target`` atomically, messages in time order.

    ``object_mesh`` (vertices, faces in the object_mesh frame) becomes the once-per-episode
    SceneUpdate Foxglove draws; the URDF goes on ``/robot_description`` for Rerun.
    """
    from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
    from foxglove_schemas_protobuf.JointStates_pb2 import JointStates
    from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

    # Blocks of messages, each (topic, message class, order within a time, times,
    # encoded messages); sorted by (time, order), ties in this order: the file is in time
    # order, as when the messages went in one by one.
    once = [
        (TOPIC_TF_STATIC, 0, _static_transforms(rec)),
        (TOPIC_CALIBRATION, 1, _calibration(rec)),
    ]
    if object_points is not None:
        cloud = _point_cloud(OBJECT_MESH_FRAME, ("x", "y", "z"), object_points, T0_NS)
        once.append((TOPIC_OBJECT_POINTS, 1, cloud))
    if object_mesh is not None:
        once.append((TOPIC_OBJECT_MESH, 1, _object_scene(*object_mesh)))
    gripper = _point_cloud(EE_FRAME, ("x", "y", "z"), gripper_outline(), T0_NS)
    once.append((TOPIC_GRIPPER_POINTS, 1, gripper))
    for d in rec.distractors:
        oid = d.spec.object_id
        cloud = _point_cloud(scene_mesh_frame(oid), ("x", "y", "z"), d.points, T0_NS)
        once.append((scene_points_topic(oid), 1, cloud))
    blocks = [(topic, type(m), o, [T0_NS], [m.SerializeToString()]) for topic, o, m in once]

    # per pose sample, one message per topic, encoded for every sample at once
    times_ns = _ns(rec.times_s)
    frames = [(WORLD, OBJECT_FRAME), (WORLD, EE_FRAME)]
    poses = [rec.object_poses[:, None], rec.ee_poses[:, None]]
    if rec.link_poses is not None:
        frames += [(WORLD, name) for name in LINK_NAMES]
        poses.append(rec.link_poses)
    for d in rec.distractors:
        frames.append((WORLD, scene_frame(d.spec.object_id)))
        poses.append(d.poses[:, None])
    transforms = bulk_encode.frame_transforms(frames, np.concatenate(poses, axis=1), times_ns)
    blocks.append((TOPIC_TF, FrameTransforms, 2, times_ns, transforms))
    if rec.joint_positions is not None:
        states = bulk_encode.joint_states(
            JOINT_NAMES, rec.joint_positions, rec.joint_velocities, times_ns
        )
        commands = bulk_encode.joint_states(JOINT_NAMES, rec.joint_commands, None, times_ns)
        blocks.append((TOPIC_JOINT_STATES, JointStates, 2, times_ns, states))
        blocks.append((TOPIC_JOINT_COMMANDS, JointStates, 2, times_ns, commands))
    dt, end_s = rec.params.timestep, rec.times_s[-1]
    contacts = [(TOPIC_CONTACTS, rec.contacts, CONTACT_FIELDS)]
    contacts += [
        (scene_contacts_topic(d.spec.object_id), d.contacts, SCENE_CONTACT_FIELDS)
        for d in rec.distractors
    ]
    for topic, steps, fields in contacts:
        blocks.append((topic, PointCloud, 3, *_contact_events(steps, fields, dt, end_s)))
    video_times = _ns(rec.frame_times_s)
    videos = []
    for ns, data in zip(video_times, video_packets, strict=True):
        msg = CompressedVideo(frame_id=CAMERA_FRAME, data=data, format="h264")
        _stamp(msg.timestamp, ns)
        videos.append(msg.SerializeToString())
    blocks.append((TOPIC_VIDEO, CompressedVideo, 4, video_times, videos))

    with atomic_open(Path(target), "wb") as f:
        writer = EpisodeMcapWriter(f, library=MCAP_LIBRARY)
        writer.add_metadata(RECORD_NAME, metadata)
        # the robot description at the earliest time: still in time order
        schema = writer.register_schema(
            "std_msgs/msg/String", "ros2msg", ROS2_STRING_SCHEMA.encode()
        )
        channel = writer.register_channel(TOPIC_ROBOT_DESCRIPTION, "cdr", schema)
        writer.add_message(channel, T0_NS, cdr_string(robot_description()))
        _write_blocks(writer, blocks)
        writer.finish()


def _write_blocks(writer: EpisodeMcapWriter, blocks: list) -> None:
    """The blocks' messages in (time, order) order, ties in block order; as mcap_protobuf's
    Writer does, a schema and a channel per topic, registered at its first message."""
    blocks = [b for b in blocks if b[3]]  # a topic with no message has no channel
    lengths = [len(b[3]) for b in blocks]
    times = np.concatenate([np.asarray(b[3], dtype=np.int64) for b in blocks])
    orders = np.repeat([b[2] for b in blocks], lengths)
    owner = np.repeat(np.arange(len(blocks)), lengths)
    order = np.lexsort((orders, times))  # stable: ties keep block order
    data = list(itertools.chain.from_iterable(b[4] for b in blocks))
    data = [data[i] for i in order.tolist()]
    times, owner = times[order], owner[order]
    channels = np.zeros(len(blocks), dtype=np.int64)  # per block; 0: not registered yet
    i = 0
    while not channels.all():  # one by one up to the last topic's first message
        b = int(owner[i])
        if not channels[b]:
            topic, cls = blocks[b][0], blocks[b][1]
            schema = writer.register_schema(cls.DESCRIPTOR.full_name, "protobuf", _schema(cls))
            channels[b] = writer.register_channel(topic, "protobuf", schema)
        writer.add_message(int(channels[b]), int(times[i]), data[i])
        i += 1
    writer.add_messages(channels[owner[i:]], times[i:], data[i:])


@functools.cache
def _schema(message_class: type) -> bytes:
    """A message type's FileDescriptorSet, as mcap_protobuf registers it."""
    from mcap_protobuf.schema import build_file_descriptor_set

    return build_file_descriptor_set(message_class).SerializeToString()
