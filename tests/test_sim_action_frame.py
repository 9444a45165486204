"""The action frame: support (z = 0 on the table, the default) and centroid (before schema 3)."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from affordlake.schemas.tool_orientation import DOWN, MIN_TOOL_HEIGHTS_M
from affordlake.sim_logger.episode import EpisodeFailure, SimParams

# Each test simulates episodes (a few seconds each on 2 cores): `make test` runs them.
pytestmark = pytest.mark.slow

# the tool pointing down: the reference episodes were recorded so, and the heights are its
PHYSICS = SimParams(video=False).for_tool(DOWN)
MIN_TOOL_HEIGHT_M = MIN_TOOL_HEIGHTS_M[DOWN]
CENTROID = replace(PHYSICS, action_frame="centroid")
# Actions and effects of episodes simulated by main before the support frame
# existed (seed 0, physics only): the centroid frame must give them again.
REFERENCE = Path(__file__).parent / "data" / "centroid_frame_reference.json"


def test_support_frame_is_the_default():
    assert SimParams().action_frame == "support"


def test_support_frame_origin_is_on_the_table_under_the_centroid(sim_episode):
    rec = sim_episode("004_sugar_box", action=[-0.15, 0.0, 0.1, 0.1, 0.0, 0.1], params=PHYSICS)
    centroid = rec.object_poses[0, :3]
    assert rec.action_origin[2] == 0.0
    assert np.allclose(rec.action_origin[:2], centroid[:2], atol=1e-3)  # it settled since
    # the tool point is where the action says, measured from the table
    assert rec.ee_poses[0, 2] == pytest.approx(0.1, abs=0.01)
    assert np.linalg.norm(rec.ee_poses[0, :2] - (centroid[:2] + [-0.15, 0.0])) < 0.01


def test_low_push_moves_the_baseball_along_plus_x(sim_episode):
    # 3 cm above the table, below the ball's centre (3.7 cm): the open hand
    # sweeps through its footprint. In the centroid frame z = 0.03 is 6.7 cm up,
    # and the centroid frame's cube never goes below the centre.
    rec = sim_episode("055_baseball", action=[-0.15, 0.0, 0.03, 0.1, 0.0, 0.03], params=PHYSICS)
    dx, dy, _ = rec.effect[:3]
    assert rec.contacts
    assert dx > 0.05
    assert abs(dy) < 0.3 * dx
    assert rec.ee_poses[0, 2] == pytest.approx(0.03, abs=0.005)


def test_centroid_frame_puts_the_same_numbers_higher(sim_episode):
    rec = sim_episode("055_baseball", action=[-0.15, 0.0, 0.03, 0.1, 0.0, 0.03], params=CENTROID)
    centroid_z = rec.object_poses[0, 2]
    assert rec.ee_poses[0, 2] == pytest.approx(centroid_z + 0.03, abs=0.005)


def test_fingertips_clear_the_table_at_the_lowest_tool_height():
    import pybullet as p

    from affordlake.sim_logger.episode import reach_error
    from affordlake.sim_logger.robot import GRIPPER_LINKS, Robot
    from affordlake.sim_logger.scene import connect

    client = connect("tiny")
    try:
        arm = Robot.load(client)
        assert reach_error(arm, np.array([-0.2, 0.0, MIN_TOOL_HEIGHT_M])) < 1e-3
        lowest = min(
            p.getAABB(arm.body, link, physicsClientId=client)[0][2] for link in GRIPPER_LINKS
        )
    finally:
        p.disconnect(client)
    # the fingertips hang below the tool point, but stay off the table (z = 0)
    assert 0.005 < lowest < MIN_TOOL_HEIGHT_M - 0.005


def test_a_given_action_below_the_table_clearance_fails(sim_episode):
    with pytest.raises(EpisodeFailure, match="table clearance"):
        sim_episode("055_baseball", action=[-0.15, 0.0, 0.005, 0.1, 0.0, 0.03], params=PHYSICS)


def test_random_support_actions_stay_above_the_table_clearance(sim_episode):
    for index in range(4):
        rec = sim_episode("025_mug", index=index, params=PHYSICS)
        assert min(rec.action[2], rec.action[5]) >= MIN_TOOL_HEIGHT_M
        assert rec.ee_poses[:, 2].min() > MIN_TOOL_HEIGHT_M - 0.01


def _reference_episode(sim_episode, episode_id: str):
    object_id, rest = episode_id.rsplit("-s", 1)
    seed, index = (int(v) for v in rest.split("-"))
    return sim_episode(object_id, index=index, seed=seed, params=CENTROID)


# An episode whose object never moves (the tool misses the baseball): on a machine with
# the recording machine's floating point its effect is the same to the bit; another
# CPU's math libraries (OpenBLAS kernels, libm, chosen at run time) move its last bits.
CANARY = "055_baseball-s0-0000"


@pytest.fixture(scope="module")
def same_math_as_the_reference(sim_episode) -> bool:
    expected = json.loads(REFERENCE.read_text())[CANARY]["effect"]
    return _reference_episode(sim_episode, CANARY).effect.tolist() == expected


@pytest.mark.parametrize("episode_id", sorted(json.loads(REFERENCE.read_text())))
def test_centroid_frame_reproduces_the_recorded_actions_and_effects(
    sim_episode, episode_id, same_math_as_the_reference
):
    """The draws (the frame's rule) to the bit on any machine; the effects to the bit where
    the floating point is the recording machine's, else within what contact chaos allows.

    Measured on an AMD EPYC against the Intel Xeon that recorded them (2026-12-17): the
    box objects' effects to the bit, the meshes' off by 1e-15 at rest and up to 4.5 mm
    and 14.7 degrees (the mug, knocked about) where the contact amplifies the last bits.
    """
    expected = json.loads(REFERENCE.read_text())[episode_id]
    rec = _reference_episode(sim_episode, episode_id)
    assert rec.action.tolist() == expected["action"]
    assert rec.draws == expected["draws"]
    if same_math_as_the_reference:
        assert rec.effect.tolist() == expected["effect"]
        return
    effect, recorded = np.asarray(rec.effect), np.asarray(expected["effect"])
    assert np.abs(effect[:3] - recorded[:3]).max() < 0.005  # metres
    turn = 2 * np.arccos(min(1.0, abs(float(effect[3:] @ recorded[3:]))))
    assert np.degrees(turn) < 20.0


def _metadata(rec):
    from affordlake.sim_logger.mcap_writer import episode_metadata
    from affordlake.sim_logger.objects import default_catalog

    spec = next(s for s in default_catalog() if s.object_id == rec.object_id)
    return episode_metadata(rec, spec.metadata(), "", {})


def test_the_frame_is_in_the_metadata_and_ingest_checks_it(sim_episode):
    from datetime import UTC, datetime

    from affordlake.ingest.episode_rows import episode_row
    from affordlake.ingest.mcap_scan import ScanError

    rec = sim_episode("025_mug", action=[-0.15, 0.0, 0.1, 0.1, 0.0, 0.1], params=PHYSICS)
    meta = _metadata(rec)
    assert meta["action_frame"] == "support"
    assert json.loads(meta["sim"])["action_frame"] == "support"
    assert json.loads(meta["action_origin"])[2] == 0.0
    now = datetime(2026, 1, 1, tzinfo=UTC)
    row, _ = episode_row(meta, mcap_path="x.mcap", sha256="0" * 64, size=1, now=now)
    assert json.loads(row["sim_params"])["action_frame"] == "support"
    with pytest.raises(ScanError, match="'action_frame' is 'centroid' but 'sim'"):
        episode_row(meta | {"action_frame": "centroid"}, mcap_path="x", sha256="", size=1, now=now)
    with pytest.raises(ScanError, match="unknown action frame 'table'"):
        episode_row(meta | {"action_frame": "table"}, mcap_path="x", sha256="", size=1, now=now)
    # a schema-2 record: no key, no frame in sim -> the centroid frame, accepted
    old = {k: v for k, v in meta.items() if k not in ("action_frame", "action_origin")}
    old["sim"] = json.dumps(
        {k: v for k, v in json.loads(meta["sim"]).items() if k != "action_frame"}
    )
    episode_row(old, mcap_path="x", sha256="", size=1, now=now)


def test_resuming_a_lake_with_the_other_frame_is_refused(tmp_path, capsys):
    from affordlake.cli import main

    args = ["simulate", "--lake", str(tmp_path), "--objects", "055_baseball",
            "--episodes-per-object", "1", "--no-video", "--no-progress"]  # fmt: skip
    assert main([*args, "--action-frame", "centroid", "--format", "json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["finished"] == ["055_baseball-s0-0000"] and summary["action_frame"] == "centroid"
    assert main([*args, "--episodes-per-object", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulated with --action-frame centroid" in err[0]
    assert len(list(tmp_path.rglob("*.mcap"))) == 1  # nothing written
