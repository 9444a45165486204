"""Physics sanity: misses leave the object still, pushes move it, the effect is canonical."""

from __future__ import annotations

import numpy as np
import pytest

from affordlake.ingest.effect_measures import rotation_deg
from affordlake.rotations import canonical, quat_mul
from affordlake.schemas.tool_orientation import DOWN
from affordlake.sim_logger.episode import SimParams
from affordlake.sim_logger.poses import effect

# These actions are written from the object's centroid (the frame before schema 3).
# the centroid frame is the frame of every episode before schema 3, and they pointed down
CENTROID = SimParams(video=False, action_frame="centroid").for_tool(DOWN)


@pytest.mark.slow
def test_miss_leaves_object_still(sim_episode):
    # Well above the can (centroid + 0.25 m): the hand never comes near it.
    rec = sim_episode(
        "005_tomato_soup_can", action=[-0.15, 0.0, 0.25, 0.15, 0.0, 0.25], params=CENTROID
    )
    e = rec.effect
    assert not rec.contacts
    assert np.linalg.norm(e[:3]) < 1e-3
    assert rotation_deg(e) < 0.5


@pytest.mark.slow
def test_push_through_centre_moves_along_plus_x(sim_episode):
    # Fingers at the centroid's height, from behind the can through its centre.
    rec = sim_episode(
        "002_master_chef_can", action=[-0.15, 0.0, 0.0, 0.1, 0.0, 0.0], params=CENTROID
    )
    dx, dy, _ = rec.effect[:3]
    assert rec.contacts
    assert dx > 0.05
    assert abs(dy) < 0.3 * dx


@pytest.mark.slow
def test_push_sideways_moves_along_plus_y(sim_episode):
    # The same push turned 90 degrees, so a bug in the action frame cannot pass both.
    rec = sim_episode(
        "002_master_chef_can", action=[0.0, -0.2, 0.0, 0.0, 0.05, 0.0], params=CENTROID
    )
    dx, dy, _ = rec.effect[:3]
    assert dy > 0.05
    assert abs(dx) < 0.3 * dy


@pytest.mark.slow
def test_centroid_action_frame_is_centred_on_object(sim_episode):
    rec = sim_episode("004_sugar_box", action=[-0.15, 0.0, 0.2, 0.1, 0.05, 0.22], params=CENTROID)
    centroid = rec.object_poses[0, :3]
    # The tool point starts at the action's start and ends at its end (tracked by IK).
    assert np.linalg.norm(rec.ee_poses[0, :3] - (centroid + rec.action[:3])) < 0.01
    t_end = np.searchsorted(rec.times_s, 4.0)
    assert np.linalg.norm(rec.ee_poses[t_end, :3] - (centroid + rec.action[3:])) < 0.01


@pytest.mark.slow
def test_no_contact_before_motion(sim_episode):
    for index in range(6):
        rec = sim_episode("021_bleach_cleanser", index=index)
        assert not rec.contacts or rec.contacts[0].time_s > 0.0
        # the start is clear of the object: no contact in the first step either
        assert not rec.contacts or rec.contacts[0].time_s > rec.params.timestep


def test_effect_quaternion_canonical():
    q = np.array([0.1, -0.2, 0.3, -0.9])
    c = canonical(q)
    assert c[3] >= 0 and np.allclose(np.abs(c), np.abs(q) / np.linalg.norm(q))
    start = np.array([0, 0, 0, 0, 0, np.sin(0.5), np.cos(0.5)])
    # 200 degree turn about z: w of q_rel is negative before canonicalisation
    turn = np.array([0, 0, np.sin(np.radians(100)), np.cos(np.radians(100))])
    end = np.concatenate([[0.1, 0, 0], quat_mul(turn, start[3:])])
    e = effect(start, end)
    assert e[6] >= 0
    assert np.allclose(e[:3], [0.1, 0, 0])
    assert rotation_deg(e) == pytest.approx(160.0)


@pytest.mark.slow
def test_yaw_is_applied_first(sim_episode):
    rec = sim_episode(
        "004_sugar_box", index=3, action=[-0.15, 0.0, 0.25, 0.15, 0.0, 0.25], params=CENTROID
    )
    q0 = rec.object_poses[0, 3:]
    yaw = np.arctan2(2 * (q0[3] * q0[2] + q0[0] * q0[1]), 1 - 2 * (q0[1] ** 2 + q0[2] ** 2))
    assert yaw == pytest.approx(rec.yaw0, abs=np.radians(0.5))
