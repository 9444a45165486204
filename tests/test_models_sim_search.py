"""select-action --search sim on real PyBullet rollouts, and --verify's disjoint seeds.

The labeling function of the constructed case is known in closed form
(P(pushed | a, e) rises with the object's dx), so whether the search found
actions that do it can be checked by simulating them again on new yaws and
comparing with random episodes: physics decides, not the model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from affordlake.models.features import ACTION_FEATURES
from affordlake.schemas.tool_orientation import DEFAULT_TOOL_ORIENTATION


@dataclass(frozen=True)
class PushedAlongX:
    """A labeling function in closed form: P(pushed | e) = sigmoid((dx - 2 cm) / 5 mm).

    Its classifiers that read the action are a lure, as a small lake's can be:
    they call "pushed" the lines that move towards -x, which can never push the
    object along +x. A search that scores rollouts with them chooses those.
    """

    action_frame: str = "support"
    tool_orientation: str = DEFAULT_TOOL_ORIENTATION  # the lakes below are simulated so
    action_type: str = "line"
    action_features: tuple[str, ...] = ACTION_FEATURES

    def probabilities(self, action, effect, feature_set: str = "effects") -> dict:
        if feature_set != "effects":
            a = np.atleast_2d(np.asarray(action, float))
            return {"pushed": 1.0 / (1.0 + np.exp(-(a[:, 0] - a[:, 3] - 0.05) / 0.01))}
        dx = np.atleast_2d(np.asarray(effect, float))[:, 0]
        return {"pushed": 1.0 / (1.0 + np.exp(-(dx - 0.02) / 0.005))}


def _lake(tmp_path, params, objects=("025_mug",), episodes=1):
    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.lake import Lake
    from affordlake.sim_logger.batch import simulate

    lake = tmp_path / "lake"
    result = simulate(
        lake,
        objects=list(objects),
        episodes_per_object=episodes,
        video=False,
        progress=False,
        params=params,
    )
    assert not result.failed
    ingest_episodes(lake)
    return Lake.of(lake)


@pytest.mark.slow
def test_sim_search_chooses_actions_whose_effects_score_above_random_ones(tmp_path):
    """By default the rollouts are scored by P(pushed | e): the action-reading lure is ignored."""
    from affordlake.models.select import _episodes, search_box
    from affordlake.models.sim_search import simulate_search
    from affordlake.models.verify_actions import Simulator
    from affordlake.sim_logger.episode import SimParams

    # the tool pointing down: random lines push the mug less often (pointing forward, 0.6 of
    # them do), so the search has room to beat them by a clear margin
    lake = _lake(tmp_path, SimParams().for_tool("down"))
    model = PushedAlongX(tool_orientation="down")
    _, actions, _, sim_params = _episodes(lake, model)
    low, high = search_box(model, actions, sim_params[0])
    found = simulate_search(
        lake, model, "025_mug", "pushed", low, high, sim_params[0], rollouts=36, workers=2
    )
    assert found.rollouts == 36
    best = found.candidates[np.argsort(-found.expected())[:2]]
    sim = Simulator(lake, "025_mug", "support", SimParams.from_json(sim_params[0]))
    try:  # new yaws (a seed the search never used) for the chosen and for random actions
        chosen = [sim.rollout(a, 77, i, "line") for i, a in enumerate(np.repeat(best, 3, axis=0))]
        random = [sim.rollout(None, 78, i, "line") for i in range(8)]
    finally:
        sim.close()

    def scores(outs):
        return [
            0.0 if o is None else model.probabilities(None, o[1], "effects")["pushed"][0]
            for o in outs
        ]

    assert np.mean(scores(chosen)) > np.mean(scores(random)) + 0.25


def test_rollouts_run_with_the_lakes_sim_params(tmp_path):
    """A lake drawn from a small shifted start cube and 3 s lines: the search's draws are too."""
    from affordlake.models.select import _episodes, search_box
    from affordlake.models.sim_search import simulate_search
    from affordlake.schemas.primitives import ActionSpace
    from affordlake.sim_logger.episode import SimParams

    space = ActionSpace(start_center=(-0.12, 0.0, 0.12), start_size=(0.04, 0.04, 0.04))
    params = SimParams(action_space=space, duration_s=3.0, action_frame="support")
    lake = _lake(tmp_path, params)
    model = PushedAlongX()
    _, actions, _, sim_params = _episodes(lake, model)
    recorded = SimParams.from_json(sim_params[0])
    assert recorded.action_space == space and recorded.duration_s == 3.0
    low, high = search_box(model, actions, sim_params[0])
    found = simulate_search(
        lake, model, "025_mug", "pushed", low, high, sim_params[0], rollouts=6, yaws=3
    )
    assert tuple(found.sim_params["action_space"]["start_center"]) == (-0.12, 0.0, 0.12)
    assert found.sim_params["duration_s"] == 3.0
    starts = found.candidates[:, :3]
    assert np.all(starts >= np.array([-0.14, -0.02, 0.10]) - 1e-9)
    assert np.all(starts <= np.array([-0.10, 0.02, 0.14]) + 1e-9)
    # nothing the search ran is in the lake
    assert len(list(lake.episode_files())) == 1


def test_sim_params_round_trip_through_their_json():
    import json

    from affordlake.schemas.primitives import ActionSpace, PrimitiveSpaces
    from affordlake.sim_logger.episode import SimParams

    params = SimParams(
        action_space=ActionSpace(end_size=(0.1, 0.1, 0.1)),
        action_types=("line", "grasp"),
        primitives=PrimitiveSpaces(line_duration_s=(2.0, 5.0)),
        action_frame="support",
        min_tool_height_m=0.03,
        video=False,
    )
    back = SimParams.from_json(json.dumps(params.to_json()))
    assert back == params


def test_verify_seeds_avoid_the_lakes_and_the_searchs():
    from affordlake.models.verify_actions import BASE_SEED_OFFSET, VERIFY_SEED_OFFSET, verify_seeds

    seeds = verify_seeds({0, VERIFY_SEED_OFFSET}, [BASE_SEED_OFFSET, BASE_SEED_OFFSET + 1], 0)
    taken = {0, VERIFY_SEED_OFFSET, BASE_SEED_OFFSET, BASE_SEED_OFFSET + 1}
    assert seeds.verify not in taken and seeds.base_rate not in taken
    assert seeds.verify != seeds.base_rate
    assert set(seeds.avoided) == taken


@dataclass(frozen=True)
class LikeEpisode(PushedAlongX):
    """P(label | e) = 1 at one recorded effect, 0 a millimetre away: only that action gets it."""

    effect: tuple[float, ...] = (0.0,) * 7

    def probabilities(self, action, effect, feature_set: str = "effects") -> dict:
        e = np.atleast_2d(np.asarray(effect, float))
        return {"pushed": np.exp(-np.sum((e - np.array(self.effect)) ** 2, axis=1) / 1e-6)}


def test_screening_ranks_the_objects_lake_episodes_beside_its_draws(tmp_path):
    """The lake's episodes of the object are draws already run once: the one whose effect
    scores is promoted and runs at the other yaws, but its lake effect, in-sample for the
    classifier, is not one of its scores; lake episodes take at most half the places."""
    from affordlake.models.select import _episodes, search_box
    from affordlake.models.sim_search import plan_rounds, simulate_search

    lake = _lake(tmp_path, None, episodes=3)
    _, actions, effects, sim_params = _episodes(lake, PushedAlongX())
    moved = int(np.argmax(np.linalg.norm(effects[:, :3], axis=1)))  # the one that moved it
    assert np.linalg.norm(effects[moved, :3]) > 0.005
    model = LikeEpisode(effect=tuple(effects[moved]))
    low, high = search_box(model, actions, sim_params[0])
    plan = plan_rounds(6)
    assert (plan.screen, plan.promote, plan.rounds) == (2, 2, ())
    found = simulate_search(
        lake, model, "025_mug", "pushed", low, high, sim_params[0], rollouts=6,
        known=(actions, effects),
    )  # fmt: skip
    assert found.rollouts == 6 and found.screened == 2 and found.from_lake == 1
    mine = [i for i, c in enumerate(found.candidates) if np.allclose(c, actions[moved])]
    assert len(mine) == 1 and len(found.candidates) == 2
    assert len(found.scores[mine[0]]) == 2  # two new yaws, not the lake's rollout
    assert max(found.scores[mine[0]]) < 0.5  # another yaw, another effect
    assert len(list(lake.episode_files())) == 3  # nothing the search ran is in the lake
