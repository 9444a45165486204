"""predict and select-action on a model of another primitive: a grasp model on a real lake.

One lake per module: the mustard bottle, 24 real PyBullet episodes (lines and
grasps, every other one), no video, 120 simulated answers; one grasp model
trained on it with small settings. select-action must search, simulate and
judge grasps only; predict must take a grasp's five numbers.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import one_error

from affordlake.cli import main

OBJECT = "006_mustard_bottle"
EPISODES = 24  # half of them grasps (the batch alternates line, grasp)
GRASP = ("xg", "yg", "zg", "yaw", "lift_m")

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def grasp_lake(tmp_path_factory) -> tuple[Path, Path]:
    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.models.train import TrainParams, train
    from affordlake.sim_logger.batch import simulate
    from affordlake.sim_logger.episode import SimParams
    from affordlake.survey.crowd import simulate_crowd

    root = tmp_path_factory.mktemp("select_types")
    lake = root / "lake"
    params = SimParams(action_types=("line", "grasp"))
    done = simulate(lake, objects=[OBJECT], episodes_per_object=EPISODES, seed=0, workers=2,
                    video=False, progress=False, params=params)  # fmt: skip
    assert len(done.finished) == EPISODES and not done.failed
    ingest_episodes(lake)
    simulate_crowd(lake, responses=120, seed=0)
    model = root / "model"
    small = TrainParams(labels=3, n_permutations=0, variants=False, bootstrap=50,
                        action_type="grasp")  # fmt: skip
    train(lake, model, small)
    return lake, model


def _grasps(lake: Path) -> list[dict]:
    from affordlake.queries.runner import run_sql

    return run_sql(
        lake,
        "SELECT episode_id, action_params, e_dx, e_dy, e_dz, e_qx, e_qy, e_qz, e_qw"
        " FROM episodes WHERE action_type = 'grasp' ORDER BY episode_id",
    ).to_pylist()


def test_select_action_searches_simulates_and_judges_grasps(grasp_lake, capsys):
    from affordlake.models.select import format_selection

    lake, model = grasp_lake
    info = json.loads((model / "model.json").read_text())
    assert info["action_type"] == "grasp" and info["features"]["actions"] == list(GRASP)
    label = info["labels"][0]
    capsys.readouterr()
    argv = ["select-action", "--model", str(model), "--lake", str(lake), "--object", OBJECT,
            "--label", label, "--n", "2", "--verify", "--trials", "2", "--format", "json",
            "--search", "model"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["action_type"] == "grasp" and result["action_features"] == list(GRASP)
    # the forward model learned from the lake's 12 grasps, not from its lines
    grasps = _grasps(lake)
    assert len(grasps) == EPISODES // 2 == result["forward_model"]["episodes"]
    # the search box: each parameter's range over the lake's grasps
    params = np.array([g["action_params"] for g in grasps])
    box = result["search_box"]
    assert np.allclose(box["low"], params.min(axis=0), atol=1e-4)
    assert np.allclose(box["high"], params.max(axis=0), atol=1e-4)
    assert box["high"][3] - box["low"][3] > 1.0  # the yaw, in radians, spans most of its draw
    low, high = np.array(box["low"]) - 1e-4, np.array(box["high"]) + 1e-4
    assert len(result["actions"]) == 2
    for a in result["actions"]:
        assert len(a["action"]) == len(GRASP) and len(a["predicted_effect"]) == 7
        assert np.all(low <= a["action"]) and np.all(np.array(a["action"]) <= high)
        assert 0 <= a["probability"] <= 1 and 0 <= a["p_start_clear"] <= 1
    # a grasp starts 0.1 m above its grasp point: above the bottle's shoulder, nearly always clear
    assert result["start_clearance"]["tries"] == 1000
    assert result["start_clearance"]["clear_share"] > 0.8
    v = result["verify"]
    # five numbers simulate only as a grasp (a line has seven): every trial is counted
    assert v["episodes"] + v["could_not_start"] == 4 and v["episodes"] >= 1
    assert 0 <= v["success_crowd"] <= 1 and 0 <= v["success_effect_classifier"] <= 1
    # the base rate: 20 fresh random grasps of the bottle, none of the lake's
    assert v["base_rate"]["episodes"] == 20 and v["base_rate"]["fresh_episodes"] == 20
    text = format_selection(result)
    assert "action grasp xg,yg,zg,yaw,lift_m (m,m,m,rad,m)" in text
    assert "x0,y0" not in text and f"{result['forward_model']['episodes']} episodes" in text


def test_select_action_simulates_grasps_in_their_own_volume(grasp_lake, capsys):
    """--search sim on a grasp model: rollouts are grasps, drawn and searched as the lake's."""
    lake, model = grasp_lake
    label = json.loads((model / "model.json").read_text())["labels"][0]
    capsys.readouterr()
    argv = ["select-action", "--model", str(model), "--lake", str(lake), "--object", OBJECT,
            "--label", label, "--n", "2", "--format", "json", "--search", "sim",
            "--rollouts", "6", "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["search"]["chosen"] == "sim" and result["action_type"] == "grasp"
    assert result["rollouts"]["episodes"] == 6 and not result["rollouts"]["written_to_lake"]
    from affordlake.sim_logger.episode import SimParams

    g = SimParams().primitives.grasp  # the lake's volume: the defaults
    for a in result["actions"]:
        assert len(a["action"]) == len(GRASP) and len(a["simulated_effect"]) == 7
        assert abs(a["action"][0]) <= g.xy_size / 2 + 1e-4
        assert g.z[0] - 1e-4 <= a["action"][2] <= g.z[1] + 1e-4
        assert 0 <= a["probability"] <= 1 and len(a["rollout_scores"]) in (2, 3)
    assert len(_grasps(lake)) == EPISODES // 2  # nothing was written


def test_verify_counts_a_grasp_that_cannot_start(grasp_lake):
    """Real physics: a grasp point under the table clearance never runs; one on the bottle does."""
    from affordlake.lake import Lake
    from affordlake.models.predict import load_model
    from affordlake.models.verify_actions import verify_actions
    from affordlake.sim_logger.objects import default_catalog

    lake, model_dir = grasp_lake
    model = load_model(model_dir)
    top = next(s for s in default_catalog() if s.object_id == OBJECT).dimensions_m[2]
    actions = np.array([[0.0, 0.0, 0.0, 0.0, 0.1], [0.0, 0.0, top - 0.03, 0.0, 0.1]])
    out = verify_actions(Lake(lake), model, OBJECT, model.labels[0], actions, 1, 0, False)
    assert out["could_not_start"] == 1 and out["episodes"] == 1
    assert [a["episodes"] for a in out["per_action"]] == [0, 1]


def test_predict_takes_the_grasp_models_five_numbers(grasp_lake, capsys):
    lake, model = grasp_lake
    g = _grasps(lake)[0]
    action = ",".join(repr(float(v)) for v in g["action_params"])
    effect = ",".join(repr(float(g[c])) for c in ("e_dx", "e_dy", "e_dz", "e_qx", "e_qy",
                                                   "e_qz", "e_qw"))  # fmt: skip
    capsys.readouterr()
    base = ["predict", "--model", str(model), "--format", "json"]
    assert main([*base, f"--action={action}", f"--effect={effect}"]) == 0  # "-0.01,...": one value
    given = json.loads(capsys.readouterr().out)
    labels = json.loads((model / "model.json").read_text())["labels"]
    assert sorted(given["probabilities"]) == sorted(labels)
    assert all(0 <= p <= 1 for p in given["probabilities"].values())
    # the episode's own action (its action_params) and effect: the same numbers
    assert main([*base, "--episode", g["episode_id"], "--lake", str(lake)]) == 0
    from_episode = json.loads(capsys.readouterr().out)
    assert from_episode["probabilities"] == given["probabilities"]
    line = one_error(capsys, ["predict", "--model", str(model), "--action", "0,0,0.1,0,0.1,0.2",
                              f"--effect={effect}"])  # fmt: skip
    assert (
        "--action (grasp): expected 5 comma-separated numbers (xg,yg,zg,yaw,lift_m), got 6" in line
    )
    line_episode = f"{OBJECT}-s0-0000"  # episode 0 of the batch is a line
    line = one_error(capsys, ["predict", "--model", str(model), "--episode", line_episode,
                              "--lake", str(lake)])  # fmt: skip
    assert "a line episode, the model is of grasp actions" in line


def test_start_clearance_tries_each_primitives_real_start(tmp_path):
    """A grasp's tries start above the grasp point; a sweep's on its arc at theta0."""
    from affordlake.lake import Lake
    from affordlake.models.clearance import ClearanceParams, fit_clearance

    params = ClearanceParams(samples=40)
    low, high = np.array([-0.02, -0.02, 0.02, -1.5, 0.05]), np.array([0.02, 0.02, 0.2, 1.5, 0.15])
    grasp = fit_clearance(Lake(tmp_path), OBJECT, low, high, 0, "support", params, "grasp")
    z = grasp.starts[:, 2]
    assert np.all(z >= 0.12 - 1e-12) and np.all(z <= 0.3 + 1e-12) and np.ptp(z) > 0.1
    assert np.all(np.abs(grasp.starts[:, :2]) <= 0.02)
    high_up = z > 0.25  # over 5 cm above the top of a 0.19 m bottle: always clear
    assert high_up.sum() >= 3 and grasp.clear[high_up].all()
    assert grasp.of_actions([[0.0, 0.0, 0.19, 0.3, 0.1]])[0] == 1.0
    low = np.array([-0.1, -0.1, 0.03, 0.1, -math.pi, -1.0, 2.0])
    high = np.array([0.1, 0.1, 0.1, 0.12, math.pi, 1.0, 4.0])
    sweep = fit_clearance(Lake(tmp_path), OBJECT, low, high, 0, "support", params, "sweep")
    # on the arc, a radius (0.1 to 0.12 m) from centres in the box: not the centres themselves
    xy = sweep.starts[:, :2]
    assert np.abs(xy).max() > 0.1 and np.hypot(*xy.T).max() <= 0.1 * math.sqrt(2) + 0.12
    assert np.all((sweep.starts[:, 2] >= 0.03) & (sweep.starts[:, 2] <= 0.1))


@pytest.mark.parametrize("version", ["logged", "image"])
def test_verify_judges_a_grasp_from_the_cues_its_mcap_would_give(
    sim_episode, sim_cache, tmp_path, version
):
    """--verify's episodes are not written: the crowd must see in memory what the MCAP holds.

    A grasp that lifts the bottle: the fingers' commands make its grasp cues,
    so the in-memory log must carry the joints as the MCAP does. Crowd
    version image also reads the camera, the collision centroid and the hull's
    vertices: the in-memory log must hold them as the MCAP batch writes does.
    """
    from dataclasses import asdict

    from affordlake.models.verify_actions import _log_of
    from affordlake.sim_logger.collision import collision_model
    from affordlake.sim_logger.episode import SimParams
    from affordlake.sim_logger.mcap_writer import (
        collision_metadata,
        episode_metadata,
        write_episode_mcap,
    )
    from affordlake.sim_logger.objects import default_catalog
    from affordlake.sim_logger.reader import read_episode
    from affordlake.survey.perception import crowd_cues

    spec = next(s for s in default_catalog() if s.object_id == OBJECT)
    model = collision_model(spec, sim_cache)
    action = [0.0, 0.0, spec.dimensions_m[2] - 0.03, -0.74, 0.1]  # a lift found by select-action
    rec = sim_episode(OBJECT, action=action, params=SimParams(video=False), action_type="grasp")
    path = tmp_path / "grasp.mcap"
    meta = episode_metadata(rec, spec.metadata(), "", collision_metadata(model))
    write_episode_mcap(path, rec, [], meta, np.concatenate(model.parts))  # as simulate writes it
    from_mcap = asdict(crowd_cues(read_episode(path), version))
    in_memory = asdict(crowd_cues(_log_of(rec, spec, model), version))
    assert from_mcap["gripper_closed_s"] > 2.0 and from_mcap["gripped_s"] > 1.0
    assert from_mcap["lift_max_m"] > 0.05
    assert (from_mcap["image"] is None) == (version == "logged")
    if version == "image":
        assert from_mcap["image"]["visible_px"] > 5.0  # the lift shows in the video
        from_mcap |= {f"image_{k}": v for k, v in from_mcap.pop("image").items()}
        in_memory |= {f"image_{k}": v for k, v in in_memory.pop("image").items()}
    assert in_memory.keys() == from_mcap.keys()
    for key, value in from_mcap.items():
        if isinstance(value, float):
            assert in_memory[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
        else:
            assert in_memory[key] == value, key


def test_the_view_shows_a_grasp_models_prediction_on_grasps_only(grasp_lake):
    from affordlake.models.predict import predict_labels
    from affordlake.viewer.episodes import gather

    lake, model = grasp_lake
    g = _grasps(lake)[0]
    shown = {s.row["episode_id"]: s for s in gather(lake, where="TRUE", limit=4, model=model)}
    grasps = {eid for eid, s in shown.items() if s.row["action_type"] == "grasp"}
    assert grasps and len(grasps) < len(shown)  # both types among the four
    assert all(shown[eid].prediction is None for eid in set(shown) - grasps)
    # a grasp's prediction is predict's on its own five parameters and its effect
    effect = [g[c] for c in ("e_dx", "e_dy", "e_dz", "e_qx", "e_qy", "e_qz", "e_qw")]
    expected = predict_labels(model, g["action_params"], effect)
    assert shown[g["episode_id"]].prediction == expected
