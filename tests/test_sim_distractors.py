"""Scenes with several objects: placement, physics, per-object logs, determinism, colours."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace

import numpy as np
import pybullet as p
import pytest

from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.sim_logger.batch import check_distractors, simulate
from affordlake.sim_logger.collision import collision_model
from affordlake.sim_logger.episode import (
    WITH_TARGET,
    EpisodeFailure,
    SimParams,
    place_distractors,
    run_episode,
)
from affordlake.sim_logger.objects import default_catalog
from affordlake.sim_logger.poses import effect
from affordlake.sim_logger.reader import read_episode, read_metadata
from affordlake.sim_logger.scene import CONVEX_MARGIN, build

PHYSICS_ONLY = SimParams(video=False)


@pytest.fixture(scope="module")
def pool(sim_cache):
    """The catalog with its collision models, as a batch hands it to each episode."""
    return [(s, collision_model(s, sim_cache)) for s in default_catalog()]


def _scene(client, pool, object_id, seed, index, count):
    spec, model = next((s, m) for s, m in pool if s.object_id == object_id)
    others = place_distractors(spec, model, seed, index, count, pool)
    quat = np.array([0.0, 0.0, 0.0, 1.0])
    return build(client, spec, model, quat, visual=False, distractors=others), others


@pytest.mark.parametrize(
    ("object_id", "count"),
    [
        pytest.param("025_mug", 3, marks=pytest.mark.slow),
        pytest.param("021_bleach_cleanser", 4, marks=pytest.mark.slow),
    ],
)
def test_no_object_starts_inside_another(object_id, count, pool, sim_episode):
    client = sim_episode.client
    for seed, index in [(0, i) for i in range(6)] + [(7, 0), (7, 1)]:
        scene, others = _scene(client, pool, object_id, seed, index, count)
        bodies = scene.object_bodies
        assert len(bodies) == count + 1
        assert object_id not in [s.object_id for s, _, _ in others]
        assert len({s.object_id for s, _, _ in others}) == count  # no object twice
        for i, a in enumerate(bodies):
            # standing on the table, as the target does (Bullet counts its convex margin in)
            gaps = [c[8] for c in p.getClosestPoints(a, scene.plane, 0.01, physicsClientId=client)]
            assert gaps and abs(min(gaps)) < CONVEX_MARGIN
            for b in bodies[i + 1 :]:
                # no point of one within 5 mm of the other (the footprint gap is 10 mm)
                assert not p.getClosestPoints(a, b, 0.005, physicsClientId=client), (seed, index)
                lo_a, hi_a = map(np.asarray, p.getAABB(a, physicsClientId=client))
                lo_b, hi_b = map(np.asarray, p.getAABB(b, physicsClientId=client))
                centre_gap = np.linalg.norm(((lo_a + hi_a) - (lo_b + hi_b))[:2] / 2)
                assert centre_gap > 0.03
        # nothing pops out of another when the physics starts: all stay put for 0.5 s
        start = [p.getBasePositionAndOrientation(b, physicsClientId=client)[0] for b in bodies]
        for _ in range(120):
            p.stepSimulation(physicsClientId=client)
        end = [p.getBasePositionAndOrientation(b, physicsClientId=client)[0] for b in bodies]
        assert np.abs(np.subtract(end, start)).max() < 2e-3, (seed, index)


def test_placements_follow_the_documented_volume(pool):
    from affordlake.sim_logger.distractors import BEARING_DEG, GAP_M, RING_WIDTH_M

    spec, model = pool[0]
    for index in range(20):
        for _, _, pl in place_distractors(spec, model, 3, index, 3, pool):
            assert BEARING_DEG[0] <= np.degrees(pl.bearing_rad) <= BEARING_DEG[1]
            assert np.hypot(pl.x, pl.y) == pytest.approx(pl.distance_m)
            nearest = pl.radius_m + GAP_M
            assert nearest < pl.distance_m < nearest + 0.11 + RING_WIDTH_M  # target r < 0.11


def test_too_many_distractors_is_one_line_error():
    with pytest.raises(AffordlakeError, match="--distractors must be 0 to 8"):
        check_distractors(9, 9)
    with pytest.raises(AffordlakeError, match="not -1"):
        check_distractors(-1, 9)


def test_no_distractors_leaves_the_scene_and_draws_alone(pool, sim_episode):
    spec, model = pool[4]
    assert place_distractors(spec, model, 0, 0, 0, pool) == []
    a = sim_episode(spec.object_id, index=3, params=PHYSICS_ONLY)
    assert a.distractors == [] and "distractors" not in a.params.to_json()


@pytest.mark.slow
def test_target_pushed_into_a_distractor_is_logged_per_object(pool, sim_episode, tmp_path):
    """Seed 0, sugar box 0, two distractors, the tool down: the box is pushed into the mustard
    bottle."""
    simulate(
        tmp_path,
        objects=["004_sugar_box"],
        episodes_per_object=1,
        video=False,
        progress=False,
        params=SimParams(distractors=2).for_tool("down"),
    )
    path = Lake(tmp_path).episode_mcap("004_sugar_box", "004_sugar_box-s0-0000")
    meta = read_metadata(path)
    scene = json.loads(meta["scene"])
    ids = [d["object_id"] for d in scene["distractors"]]
    assert scene["target"] == "004_sugar_box" and scene["distractor_count"] == 2
    assert ids == ["006_mustard_bottle", "021_bleach_cleanser"]
    log = read_episode(path)
    # the effect is the target's own, as without distractors
    assert json.loads(meta["effect"]) == pytest.approx(
        effect(log.object_poses[0], log.object_poses[-1]).tolist(), abs=1e-6
    )
    assert list(log.scene_poses) == ids and log.scene_poses[ids[0]].shape == (301, 7)
    bottle, bleach = scene["distractors"]
    moved = np.linalg.norm(log.scene_poses[ids[0]][-1, :3] - log.scene_poses[ids[0]][0, :3])
    assert moved == pytest.approx(bottle["translation_m"], abs=1e-6) and moved > 0.05
    assert bottle["robot_contact_steps"] == 0 and bottle["object_contact_steps"] > 0
    assert {c.touches for c in log.scene_contacts[ids[0]]} == {WITH_TARGET}  # the box hit it
    assert bleach["translation_m"] < 1e-3 and log.scene_contacts[ids[1]] == []
    # the robot never touched the bottle, and the box was touched by the robot
    assert log.contacts and all(c.normal_force_n >= 0 for c in log.contacts)
    # the view draws each distractor where it was logged, as the rerun CLI reads it back
    import subprocess
    import sys
    from pathlib import Path

    from affordlake.cli import main

    assert main(["ingest", "episodes", "--lake", str(tmp_path)]) == 0
    rrd = tmp_path / "scene.rrd"
    assert main(["view", "004_sugar_box-s0-0000", "--lake", str(tmp_path), "--save", str(rrd)]) == 0
    rerun = Path(sys.executable).with_name("rerun")
    printed = subprocess.run(
        [str(rerun), "rrd", "print", str(rrd)], capture_output=True, text=True, check=True
    ).stdout
    for object_id in ids:
        entity = f"/world/distractors/{object_id}"
        assert any(
            f"{entity}/mesh - " in ln and "Mesh3D:vertex_positions" in ln
            for ln in printed.splitlines()
        )
        assert any(
            f"{entity} - " in ln and "Transform3D:translation" in ln for ln in printed.splitlines()
        )


@pytest.mark.slow
def test_scene_with_distractors_is_deterministic(pool, sim_episode, tmp_path):
    params = replace(PHYSICS_ONLY, distractors=3)
    client = sim_episode.client
    spec, model = next((s, m) for s, m in pool if s.object_id == "025_mug")
    first = run_episode(client, spec, model, 0, 1, params, pool=pool)
    sim_episode("053_mini_soccer_ball", index=5)  # another world in between
    run_episode(client, spec, model, 0, 0, params, pool=pool)
    second = run_episode(client, spec, model, 0, 1, params, pool=pool)
    assert np.array_equal(first.object_poses, second.object_poses)
    assert [d.spec.object_id for d in first.distractors] == [
        d.spec.object_id for d in second.distractors
    ]
    for a, b in zip(first.distractors, second.distractors, strict=True):
        assert a.placement == b.placement
        assert np.array_equal(a.poses, b.poses)
        assert len(a.contacts) == len(b.contacts)
    # bit for bit on disk, in two lakes, one and two workers
    shas = []
    for lake, workers in ((tmp_path / "a", 1), (tmp_path / "b", 2)):
        simulate(lake, objects=["025_mug", "055_baseball"], episodes_per_object=1,
                 video=False, progress=False, workers=workers, params=params)  # fmt: skip
        shas.append({
            eid: hashlib.sha256(Lake(lake).episode_mcap(eid[:-8], eid).read_bytes()).hexdigest()
            for eid in ("025_mug-s0-0000", "055_baseball-s0-0000")
        })  # fmt: skip
    assert shas[0] == shas[1]


@pytest.mark.slow
def test_resuming_with_other_distractors_is_refused(tmp_path):
    simulate(tmp_path, objects=["055_baseball"], episodes_per_object=1, video=False,
             progress=False)  # fmt: skip
    with pytest.raises(AffordlakeError, match="--distractors 0, this batch asks for 2"):
        simulate(tmp_path, objects=["055_baseball"], episodes_per_object=2, video=False,
                 progress=False, params=SimParams(distractors=2))  # fmt: skip


def test_distractors_are_drawn_in_another_colour(pool, sim_episode):
    from affordlake.sim_logger.render import Camera, Renderer

    client = sim_episode.client
    spec, model = next((s, m) for s, m in pool if s.object_id == "004_sugar_box")
    others = place_distractors(spec, model, 0, 0, 2, pool)
    build(client, spec, model, np.array([0.0, 0.0, 0.0, 1.0]), visual=True, distractors=others)
    rgb = Renderer(client, Camera()).render().astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    yellow = (r > 150) & (g > 110) & (b < 90)
    blue = (b > 120) & (b > r + 60) & (b > g + 30)
    assert yellow.sum() > 300 and blue.sum() > 300  # the target yellow, the others blue
    build(client, spec, model, np.array([0.0, 0.0, 0.0, 1.0]), visual=True)
    rgb = Renderer(client, Camera()).render().astype(int)
    blue = (rgb[..., 2] > 120) & (rgb[..., 2] > rgb[..., 0] + 60) & (rgb[..., 2] > rgb[..., 1] + 30)
    assert blue.sum() == 0  # alone, nothing is blue


def test_no_place_is_an_episode_failure(pool):
    from affordlake.sim_logger import distractors

    spec, model = pool[2]
    old = distractors.MAX_TRIES
    distractors.MAX_TRIES = 0
    try:
        with pytest.raises(EpisodeFailure, match="no place for distractor"):
            place_distractors(spec, model, 0, 0, 1, pool)
    finally:
        distractors.MAX_TRIES = old
