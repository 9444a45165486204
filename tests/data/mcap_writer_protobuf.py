"""The episode MCAP writer before issue 30 (commit 480fdcf): protobuf templates per step and
mcap_protobuf's Writer, kept to test that the bulk encoders and the chunk writer give the
same bytes. Write one episode as an MCAP file: zstd chunks, Protobuf Foxglove schemas.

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
import struct
from functools import partial
from pathlib import Path

import numpy as np

from affordlake import __version__
from affordlake.atomic import atomic_open
from affordlake.schemas.episode_metadata import (
    PAPER_SCHEMA_VERSION,
    RECORD_NAME,
    SCHEMA_VERSION,
    encode,
)
from affordlake.sim_logger.episode import ContactStep, EpisodeRecord
from affordlake.sim_logger.joint_states import (
    TOPIC_JOINT_COMMANDS,
    TOPIC_JOINT_STATES,
    urdf_fingerprint,
    urdf_path,
)
from affordlake.sim_logger.robot import (
    BASE_LINK,
    BASE_POSITION,
    JOINT_NAMES,
    LINK_NAMES,
    URDF,
    gripper_outline,
)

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


def _ns(t: float) -> int:
    """Simulated time ``t`` (s) as a time in the file (ns on the log clock)."""
    return LOG_TIME_ORIGIN_NS + int(round(t * 1e9))


T0_NS = _ns(0.0)  # the start of the motion, as written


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


class _Encoded:
    """A message serialised already. mcap_protobuf's ``Writer.write_message`` asks a
    message for its type's ``DESCRIPTOR`` (to register the schema) and for
    ``SerializeToString()``; this gives both, so per-step messages are encoded
    once, from one message updated in place, and not kept as objects."""

    __slots__ = ("data",)
    DESCRIPTOR = None  # set per message type by _encoded_type

    def __init__(self, data: bytes) -> None:
        self.data = data

    def SerializeToString(self) -> bytes:  # noqa: N802 (protobuf's name)
        return self.data


_ENCODED_TYPES: dict[type, type] = {}


def _encoded_type(message_class: type) -> type:
    """The :class:`_Encoded` subclass standing for ``message_class`` (one per class)."""
    if message_class not in _ENCODED_TYPES:
        _ENCODED_TYPES[message_class] = type(
            f"Encoded{message_class.__name__}",
            (_Encoded,),
            {"DESCRIPTOR": message_class.DESCRIPTOR, "__slots__": ()},
        )
    return _ENCODED_TYPES[message_class]


class _TransformsTemplate:
    """One FrameTransforms with a fixed list of (parent, child) frames, re-encoded per step:
    a step sets the fields a new message would get, so the bytes are the same."""

    def __init__(self, frames: list[tuple[str, str]]) -> None:
        from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

        self.message = FrameTransforms()
        self.parts = []
        for parent, child in frames:
            tf = self.message.transforms.add()
            tf.parent_frame_id, tf.child_frame_id = parent, child
            self.parts.append((tf.timestamp, tf.translation, tf.rotation))
        self.encoded = _encoded_type(FrameTransforms)

    def transforms_at(self, poses, t_ns: int) -> _Encoded:
        """``poses``: one [x, y, z, qx, qy, qz, qw] per frame, in the frames' order."""
        seconds, nanos = divmod(t_ns, 1_000_000_000)
        for (stamp, p, r), pose in zip(self.parts, poses, strict=True):
            stamp.seconds, stamp.nanos = seconds, nanos
            p.x, p.y, p.z, r.x, r.y, r.z, r.w = pose
        return self.encoded(self.message.SerializeToString())


class _JointStatesTemplate:
    """One JointStates of fixed joints, re-encoded per step; a command
    (``velocities`` False) has positions only."""

    def __init__(self, names, velocities: bool) -> None:
        from foxglove_schemas_protobuf.JointStates_pb2 import JointStates

        self.message = JointStates()
        self.joints = [self.message.joints.add(name=name) for name in names]
        self.velocities = velocities
        self.encoded = _encoded_type(JointStates)

    def joints_at(self, positions, velocities, t_ns: int) -> _Encoded:
        _stamp(self.message.timestamp, t_ns)
        if self.velocities:
            for joint, q, v in zip(self.joints, positions, velocities, strict=True):
                joint.position, joint.velocity = q, v
        else:
            for joint, q in zip(self.joints, positions, strict=True):
                joint.position = q
        return self.encoded(self.message.SerializeToString())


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


class _CloudTemplate:
    """One PointCloud of fixed frame and fields, re-encoded per step (what ``_point_cloud``
    builds: the same fields set, so the same bytes)."""

    def __init__(self, frame: str, fields: tuple[str, ...]) -> None:
        from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud

        self.message = _point_cloud(frame, fields, np.zeros((0, len(fields))), 0)
        self.encoded = _encoded_type(PointCloud)

    def cloud_at(self, data: np.ndarray, t_ns: int) -> _Encoded:
        _stamp(self.message.timestamp, t_ns)
        self.message.data = np.asarray(data, dtype="<f4").tobytes()
        return self.encoded(self.message.SerializeToString())


def _contacts(cloud: _CloudTemplate, step, t_ns: int) -> _Encoded:
    data = np.column_stack([step.positions, step.normals, step.forces[:, None]])
    return cloud.cloud_at(data, t_ns)


def _scene_contacts(cloud: _CloudTemplate, step, t_ns: int) -> _Encoded:
    others = np.zeros(0) if step.others is None else step.others
    data = np.column_stack([step.positions, step.normals, step.forces[:, None], others[:, None]])
    return cloud.cloud_at(data.reshape(-1, 8), t_ns)


def _contact_events(steps, topic: str, make, dt: float, end_s: float, order: int) -> list:
    """Contacts each step they exist; an empty cloud at t = 0 and at the step after a
    contact ends, so a viewer never keeps showing a stale contact."""
    empty = ContactStep(0.0, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros(0))
    events = [(T0_NS, order, topic, make(empty, T0_NS))]
    for i, step in enumerate(steps):
        ns = _ns(step.time_s)
        events.append((ns, order, topic, make(step, ns)))
        nxt = steps[i + 1].time_s if i + 1 < len(steps) else None
        end = step.time_s + dt
        if (nxt is None or nxt > end + dt / 2) and end <= end_s + dt / 2:
            events.append((_ns(end), order, topic, make(empty, _ns(end))))
    return events


ROS2_STRING_SCHEMA = "string data"  # std_msgs/msg/String, as a ros2msg schema


@functools.cache
def robot_description() -> str:
    """The arm's URDF text as pybullet_data ships it (mesh paths ``package://meshes/...``)."""

    return urdf_path(URDF).read_text()


def cdr_string(text: str) -> bytes:
    """A std_msgs/msg/String in ROS 2's CDR (little-endian header, length with the NUL)."""
    data = text.encode() + b"\0"
    return b"\x00\x01\x00\x00" + struct.pack("<I", len(data)) + data


def _write_robot_description(writer, t_ns: int) -> None:
    """``/robot_description`` on the protobuf writer's own MCAP writer (a ros2msg channel)."""
    mcap = writer._writer  # mcap_protobuf's Writer registers protobuf schemas only
    schema = mcap.register_schema("std_msgs/msg/String", "ros2msg", ROS2_STRING_SCHEMA.encode())
    channel = mcap.register_channel(TOPIC_ROBOT_DESCRIPTION, "cdr", schema)
    mcap.add_message(channel, t_ns, cdr_string(robot_description()), t_ns)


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
    from mcap_protobuf.writer import Writer

    # (time, order within a time, topic, message): sorted, so the file is in time order.
    events: list[tuple[int, int, str, object]] = [
        (T0_NS, 0, TOPIC_TF_STATIC, _static_transforms(rec)),
        (T0_NS, 1, TOPIC_CALIBRATION, _calibration(rec)),
    ]
    if object_points is not None:
        cloud = _point_cloud(OBJECT_MESH_FRAME, ("x", "y", "z"), object_points, T0_NS)
        events.append((T0_NS, 1, TOPIC_OBJECT_POINTS, cloud))
    if object_mesh is not None:
        events.append((T0_NS, 1, TOPIC_OBJECT_MESH, _object_scene(*object_mesh)))

    gripper = _point_cloud(EE_FRAME, ("x", "y", "z"), gripper_outline(), T0_NS)
    events.append((T0_NS, 1, TOPIC_GRIPPER_POINTS, gripper))
    for d in rec.distractors:
        oid = d.spec.object_id
        cloud = _point_cloud(scene_mesh_frame(oid), ("x", "y", "z"), d.points, T0_NS)
        events.append((T0_NS, 1, scene_points_topic(oid), cloud))

    # per step, one message per topic: a template updated in place, encoded at once
    links = rec.link_poses is not None
    frames = [(WORLD, OBJECT_FRAME), (WORLD, EE_FRAME)]
    frames += [(WORLD, name) for name in LINK_NAMES] if links else []
    frames += [(WORLD, scene_frame(d.spec.object_id)) for d in rec.distractors]
    transforms = _TransformsTemplate(frames)
    joints = rec.joint_positions is not None
    states = _JointStatesTemplate(JOINT_NAMES, velocities=True)
    commands = _JointStatesTemplate(JOINT_NAMES, velocities=False)
    for i, (t, obj, ee) in enumerate(zip(rec.times_s, rec.object_poses, rec.ee_poses, strict=True)):
        ns = _ns(t)
        poses = [obj, ee, *(rec.link_poses[i].tolist() if links else ())]
        poses += [d.poses[i] for d in rec.distractors]
        events.append((ns, 2, TOPIC_TF, transforms.transforms_at(poses, ns)))
        if joints:
            q, v, cmd = rec.joint_positions[i], rec.joint_velocities[i], rec.joint_commands[i]
            events.append((ns, 2, TOPIC_JOINT_STATES, states.joints_at(q.tolist(), v.tolist(), ns)))
            events.append((ns, 2, TOPIC_JOINT_COMMANDS, commands.joints_at(cmd.tolist(), None, ns)))
    dt, end_s = rec.params.timestep, rec.times_s[-1]
    contacts = partial(_contacts, _CloudTemplate(WORLD, CONTACT_FIELDS))
    events += _contact_events(rec.contacts, TOPIC_CONTACTS, contacts, dt, end_s, 3)
    for d in rec.distractors:
        topic = scene_contacts_topic(d.spec.object_id)
        scene_contacts = partial(_scene_contacts, _CloudTemplate(WORLD, SCENE_CONTACT_FIELDS))
        events += _contact_events(d.contacts, topic, scene_contacts, dt, end_s, 3)
    for t, data in zip(rec.frame_times_s, video_packets, strict=True):
        ns = _ns(t)
        msg = CompressedVideo(frame_id=CAMERA_FRAME, data=data, format="h264")
        _stamp(msg.timestamp, ns)
        events.append((ns, 4, TOPIC_VIDEO, msg))
    events.sort(key=lambda e: (e[0], e[1]))

    with atomic_open(Path(target), "wb") as f:
        writer = Writer(f, profile="")
        writer.add_metadata(RECORD_NAME, metadata)
        _write_robot_description(writer, T0_NS)  # the earliest time: still in time order
        for ns, _, topic, msg in events:
            writer.write_message(topic, msg, log_time=ns, publish_time=ns)
        writer.finish()
