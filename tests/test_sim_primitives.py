"""Action primitives in real PyBullet: each one's path, its physics, its determinism."""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np
import pytest

from affordlake.errors import AffordlakeError
from affordlake.ingest.effect_measures import rotation_deg
from affordlake.schemas.action_types import ACTION_TYPES, action_of, parse_action_types
from affordlake.schemas.primitives import GraspSpace
from affordlake.schemas.tool_orientation import DOWN
from affordlake.sim_logger.actions import draw_yaw, episode_rng
from affordlake.sim_logger.episode import SimParams
from affordlake.sim_logger.objects import default_catalog

# the tool pointing down, as the primitives were written (and the paper line's bytes pinned);
# forward is tests/test_sim_tool_orientation.py's
PHYSICS = SimParams(video=False).for_tool(DOWN)
MUSTARD = "006_mustard_bottle"
SUGAR = "004_sugar_box"
FINGERS = slice(7, 9)  # panda_finger_joint1, 2 in the joint arrays


def _spec(object_id: str):
    return next(s for s in default_catalog() if s.object_id == object_id)


def _yaw_about_z(q: np.ndarray) -> float:
    from scipy.spatial.transform import Rotation

    return float(Rotation.from_quat(q).as_euler("zyx")[0])


def _grasp_yaw_across_narrow_side(object_id: str, index: int) -> float:
    """The fingers' yaw (in [-pi/2, pi/2]) that spreads them across the object's narrow side."""
    dims = _spec(object_id).dimensions_m  # the mesh's bounding box, x y z
    yaw0 = draw_yaw(episode_rng(0, object_id, index))
    along = yaw0 + (0.0 if dims[0] < dims[1] else math.pi / 2)
    yaw = along - math.pi / 2  # at yaw 0 the fingers spread along world y
    return (yaw + math.pi / 2) % math.pi - math.pi / 2


def _perceived(rec, tmp_path, people: int = 60) -> dict[str, float]:
    """Each label's share among simulated people watching ``rec`` (written, read back)."""
    from affordlake.sim_logger.mcap_writer import episode_metadata, write_episode_mcap
    from affordlake.sim_logger.reader import read_episode
    from affordlake.survey.crowd_model import draw_people, perceive
    from affordlake.survey.perception import cues_from_log

    path = tmp_path / f"{rec.episode_id}.mcap"
    meta = episode_metadata(rec, _spec(rec.object_id).metadata(), "", {})
    write_episode_mcap(path, rec, [], meta)
    cues = cues_from_log(read_episode(path))
    rng = np.random.default_rng(0)
    seen = [perceive(cues, person, rng) for person in draw_people(rng, people)]
    labels = {label for s in seen for label in s}
    return {label: sum(label in s for s in seen) / people for label in sorted(labels)}


def _at(rec, t: float) -> int:
    return int(np.searchsorted(rec.times_s, t - 1e-9))


def test_grasp_above_mustard_centre_lifts_it_by_the_commanded_height(sim_episode, tmp_path):
    # Above the centroid, 3 cm below the bottle's top, fingers across its 50 mm side.
    lift = 0.1
    top = _spec(MUSTARD).dimensions_m[2]
    yaw = _grasp_yaw_across_narrow_side(MUSTARD, 0)
    rec = sim_episode(
        MUSTARD, action=[0.0, 0.0, top - 0.03, yaw, lift], params=PHYSICS, action_type="grasp"
    )
    g = GraspSpace()
    held = _at(rec, g.approach_s + g.close_s + g.lift_s + g.hold_s - 0.1)  # near the hold's end
    z = rec.object_poses[:, 2]
    assert rec.action_type == "grasp" and rec.contacts
    assert abs((z[held] - z[0]) - lift) < 0.01
    # The gripper's opening is in the state: held apart by the bottle (50 mm), not shut.
    opening = rec.joint_positions[held, FINGERS].sum()
    assert 0.04 < opening < 0.06
    assert rec.joint_commands[held, FINGERS].tolist() == [0.0, 0.0]
    # Released: the fingers open and the bottle falls back down.
    assert rec.joint_commands[-1, FINGERS].tolist() == [0.04, 0.04]
    assert z[-1] < z[held] - 0.05
    # The simulated crowd sees it picked up, lifted and dropped; nobody sees a failure.
    shares = _perceived(rec, tmp_path)
    assert min(shares.get(label, 0.0) for label in ("grab", "pick", "lift", "drop")) > 0.9
    assert "fail" not in shares


def test_grasp_closing_above_the_bottle_fails_and_its_state_says_so(sim_episode, tmp_path):
    # The same grasp 3 cm above the top: the fingers close on nothing.
    top = _spec(MUSTARD).dimensions_m[2]
    yaw = _grasp_yaw_across_narrow_side(MUSTARD, 0)
    rec = sim_episode(
        MUSTARD, action=[0.0, 0.0, top + 0.03, yaw, 0.1], params=PHYSICS, action_type="grasp"
    )
    g = GraspSpace()
    held = _at(rec, g.approach_s + g.close_s + g.lift_s + g.hold_s - 0.1)
    z = rec.object_poses[:, 2]
    assert not rec.contacts
    assert np.all(np.abs(z - z[0]) < 1e-3)
    assert rec.joint_positions[held, FINGERS].sum() < 0.002  # shut: nothing between them
    # ... and the crowd's cues say so: "failed to pick up", never lifted nor picked up.
    shares = _perceived(rec, tmp_path)
    assert shares["fail"] == 1.0 and not {"lift", "pick", "grab", "drop"} & set(shares)


def test_sweep_rotates_the_sugar_box(sim_episode):
    # An arc of radius 0.2 m around (0, -0.2), low, through the box from -x to +x.
    r = 0.2
    action = [0.0, -r, 0.03, r, math.pi / 2 + 0.6, -1.2, 3.0]
    rec = sim_episode(SUGAR, action=action, params=PHYSICS, action_type="sweep")
    e = rec.effect
    turn = _yaw_about_z(rec.object_poses[-1, 3:]) - _yaw_about_z(rec.object_poses[0, 3:])
    turn = (turn + math.pi) % (2 * math.pi) - math.pi
    assert rec.contacts
    assert rotation_deg(e) > 15.0 and abs(math.degrees(turn)) > 10.0
    assert e[0] > 0.05  # carried along the arc's direction at the box (+x)
    # The tool stayed on the arc at its height (it was not stopped by the box).
    ee = rec.ee_poses[: _at(rec, 3.0) + 1, :3]
    dist = np.linalg.norm(ee[:, :2] - (rec.action_origin[:2] + [0.0, -r]), axis=1)
    assert np.all(np.abs(dist - r) < 0.02) and np.all(np.abs(ee[:, 2] - 0.03) < 0.02)


def test_poke_tool_returns_to_its_start(sim_episode):
    # From behind the bottle to a via point past its centre, and back.
    action = [-0.12, 0.0, 0.08, 0.03, 0.0, 0.08, 2.0]
    rec = sim_episode(MUSTARD, action=action, params=PHYSICS, action_type="poke")
    start = rec.action_origin + action[:3]
    via = rec.action_origin + action[3:6]
    assert np.linalg.norm(rec.ee_poses[0, :3] - start) < 0.01
    assert np.linalg.norm(rec.ee_poses[_at(rec, 2.0), :3] - start) < 0.01
    assert np.linalg.norm(rec.ee_poses[-1, :3] - start) < 0.01
    # It went out to the via point's side of the object and touched it.
    assert rec.ee_poses[:, 0].max() > via[0] - 0.05
    assert rec.contacts and rec.contacts[-1].time_s < 2.0 + 1e-9
    assert rec.effect[0] > 0.01


@pytest.mark.slow
def test_each_primitive_is_the_same_twice(sim_episode):
    # One client, each type twice with other episodes between: identical records.
    params = SimParams(video=False, action_types=ACTION_TYPES)
    first = {t: sim_episode(SUGAR, index=i, params=params) for i, t in enumerate(ACTION_TYPES)}
    sim_episode(MUSTARD, index=2, params=params)
    for i, t in reversed(list(enumerate(ACTION_TYPES))):
        again = sim_episode(SUGAR, index=i, params=params)
        assert again.action_type == first[t].action_type == t
        assert np.array_equal(again.action_params, first[t].action_params)
        assert np.array_equal(again.object_poses, first[t].object_poses)
        assert np.array_equal(again.joint_positions, first[t].joint_positions)


@pytest.mark.slow
def test_mixed_batch_same_bytes_in_any_order(tmp_path):
    from affordlake.lake import Lake
    from affordlake.sim_logger.batch import simulate
    from affordlake.sim_logger.reader import read_metadata

    params = SimParams(action_types=ACTION_TYPES)
    one, two = tmp_path / "one", tmp_path / "two"
    kw = {"objects": [MUSTARD], "video": False, "progress": False, "params": params}
    simulate(one, episodes_per_object=4, **kw)
    for n in (1, 4):  # the other lake: index 0 first, then the rest
        simulate(two, episodes_per_object=n, **kw)
    for i, t in enumerate(ACTION_TYPES):
        eid = f"{MUSTARD}-s0-{i:04d}"
        a, b = Lake(one).episode_mcap(MUSTARD, eid), Lake(two).episode_mcap(MUSTARD, eid)
        assert hashlib.sha256(a.read_bytes()).digest() == hashlib.sha256(b.read_bytes()).digest()
        meta = read_metadata(a)
        assert meta["schema_version"] == "5" and action_of(meta)[0] == t
        assert len(json.loads(meta["action_params"])) == len(action_of(meta)[1])
    # Resuming with another list of actions would put another type under an index.
    with pytest.raises(AffordlakeError, match="poke episode"):
        simulate(one, episodes_per_object=4, **{**kw, "params": SimParams()})
    _ingest_holds_the_types(one)


def _ingest_holds_the_types(root) -> None:
    """The episodes table: one action_type each and its whole parameter vector, for SQL."""
    from datetime import UTC, datetime

    from affordlake.ingest.episode_rows import episode_row
    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.ingest.mcap_scan import ScanError
    from affordlake.lake import Lake
    from affordlake.queries.connection import connect
    from affordlake.sim_logger.reader import read_metadata

    ingest_episodes(root)
    rows = (
        connect(Lake(root))
        .execute(
            "SELECT action_type, len(action_params), a_x0 = action_params[1] FROM episodes"
            " ORDER BY episode_index"
        )
        .fetchall()
    )
    assert rows == [("line", 7, True), ("poke", 7, True), ("sweep", 7, False), ("grasp", 5, True)]
    meta = read_metadata(Lake(root).episode_mcap(MUSTARD, f"{MUSTARD}-s0-0003"))
    meta["action_params"] = "[0.0, 0.0, 0.1]"
    with pytest.raises(ScanError, match="a grasp has 5 parameters"):
        episode_row(meta, mcap_path="x.mcap", sha256="0", size=0, now=datetime.now(UTC))


# The sugar box's episode s0-0000 (physics only) as simulated before primitives existed
# (commit 84d55bd): its metadata but software_version, and every message, hashed. Since
# schema_version 5 the times are shifted by log_time_origin_ns and two messages come first
# (the URDF, the object's mesh): the digest undoes the one and skips the other, so it still
# proves the same physics, message for message, byte for byte.
PAPER_LINE_DIGEST = "3a5655588a081e836d3b3d412f162456ad7e83e1c8a1f02a79962514070cf44e"
SCHEMA_5_ONLY = ("/robot_description", "/object/mesh")


def _shift_stamps(msg, ns: int) -> None:
    """Every google.protobuf.Timestamp in ``msg`` (nested, repeated) moved back by ``ns``."""
    for fd, value in msg.ListFields():
        if fd.message_type is None:
            continue
        if fd.message_type.full_name == "google.protobuf.Timestamp":
            value.seconds, value.nanos = divmod(value.seconds * 10**9 + value.nanos - ns, 10**9)
        else:
            for item in value if not hasattr(value, "ListFields") else [value]:
                _shift_stamps(item, ns)


def _content_digest(path) -> str:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory
    from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

    h = hashlib.sha256()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), Ros2DecoderFactory()])
        origin = 0
        for record in reader.iter_metadata():
            origin = int(record.metadata.get("log_time_origin_ns", 0))
            for key, value in record.metadata.items():
                if key == "schema_version":
                    value = "3"  # what the paper's setting was before schema_version 5
                if key not in ("software_version", "log_time_origin_ns"):
                    h.update(f"{record.name}.{key}={value}\n".encode())
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic in SCHEMA_5_ONLY:
                continue
            _shift_stamps(decoded, origin)
            h.update(channel.topic.encode())
            h.update((message.log_time - origin).to_bytes(8, "little"))
            h.update(decoded.SerializeToString())
    return h.hexdigest()


@pytest.mark.slow
def test_the_paper_line_keeps_its_bytes(tmp_path):
    from affordlake.lake import Lake
    from affordlake.sim_logger.batch import simulate

    simulate(
        tmp_path,
        objects=[SUGAR],
        episodes_per_object=1,
        video=False,
        progress=False,
        params=PHYSICS,
    )  # pointing down, as the digest was taken
    path = Lake(tmp_path).episode_mcap(SUGAR, f"{SUGAR}-s0-0000")
    assert _content_digest(path) == PAPER_LINE_DIGEST


def test_parse_action_types_refuses_unknown_and_repeated():
    assert parse_action_types("grasp, line") == ("grasp", "line")
    with pytest.raises(AffordlakeError, match="unknown action type 'push'"):
        parse_action_types("line,push")
    with pytest.raises(AffordlakeError, match="twice"):
        parse_action_types("line,line")


def test_a_line_without_type_reads_as_the_paper_line():
    meta = {"action": json.dumps([0, 0, 0.1, 0.1, 0, 0.1]), "sim": json.dumps({"duration_s": 4.0})}
    assert action_of(meta) == ("line", [0.0, 0.0, 0.1, 0.1, 0.0, 0.1, 4.0])
    with pytest.raises(AffordlakeError, match="a grasp has 5 parameters"):
        action_of({"action_type": "grasp", "action_params": "[1, 2]"}, "f.mcap")


def test_start_point_is_where_each_primitive_plans_to_start():
    """One rule for the start (start clearance uses it): plan's first target, every type."""
    from affordlake.schemas.primitives import ActionSpace, PrimitiveSpaces, primitive

    rng = np.random.default_rng(7)
    spaces = PrimitiveSpaces()
    for action_type in ACTION_TYPES:
        kind = primitive(action_type)
        params = np.array([kind.draw(rng, ActionSpace(), spaces, 4.0) for _ in range(50)])
        origins = rng.uniform(-0.5, 0.5, size=(50, 3))
        planned = np.array(
            [kind.plan(p, o, 1 / 240, spaces).start for p, o in zip(params, origins, strict=True)]
        )
        rows = np.array(
            [kind.start_point(p, spaces, o) for p, o in zip(params, origins, strict=True)]
        )
        assert np.array_equal(rows, planned), action_type
        # many rows at once, in the action frame, from the leading parameters alone
        local = kind.start_point(params[:, : kind.start_parameters], spaces)
        np.testing.assert_allclose(local + origins, planned, rtol=0, atol=1e-12)
    grasp = primitive("grasp").start_point([0.01, -0.02, 0.05, 1.0, 0.1], spaces)
    assert np.allclose(grasp, [0.01, -0.02, 0.05 + spaces.grasp.approach_m])
    arc = primitive("sweep").start_point([0.1, 0.0, 0.03, 0.1, math.pi, 1.0, 2.0], spaces)
    assert np.allclose(arc, [0.0, 0.0, 0.03], atol=1e-12)  # the arc at theta0 = pi
