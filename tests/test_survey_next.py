"""`survey next`: uniform random picks, uncertainty picks, the cap, the held-out set, the file."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import one_error
from models_helpers import line_lake
from scipy.stats import chisquare

from affordlake.active.next_round import next_episodes, write_episode_ids
from affordlake.active.strategies import (
    SMOOTHING_GRID,
    choose,
    label_uncertainty,
    median_width,
    neighbor_uncertainty,
    scores,
    smoothing_gamma,
    squared_distances,
)
from affordlake.cli import main
from affordlake.errors import AffordlakeError
from affordlake.models.train import TrainParams, train
from affordlake.survey.selection_file import read_selection, write_selection

# 40 episodes on a line, dx from -0.3 to 0.3 (none at 0); 1, 2 or 3 answers each.
DXS = np.round(np.r_[np.linspace(-0.3, -0.01, 20), np.linspace(0.01, 0.3, 20)], 4)
ANSWERS = [1 + i % 3 for i in range(len(DXS))]
# the models only (no variants, permutations or intervals): what `survey next` reads
FAST = TrainParams(labels=2, n_permutations=0, variants=False, bootstrap=20, n_jobs=1)
NEAREST = [f"ep{i:04d}" for i in np.argsort(np.abs(DXS), kind="stable")[:6]]


@pytest.fixture(scope="module")
def line(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("survey_next")
    lake = line_lake(root / "lake", DXS, ANSWERS).root
    model = root / "model"
    train(lake, model, FAST)
    return lake, model


def test_random_draws_uniformly_without_replacement():
    """3 of 12 candidates, 3,000 seeds: each candidate's count is Binomial(3000, 1/4)."""
    counts = np.zeros(12)
    for seed in range(3000):
        picked, _ = choose("random", np.zeros((12, 2)), np.zeros(12), np.zeros((12, 2)),
                           np.zeros((12, 13)), 3, seed)  # fmt: skip
        assert len(set(picked.tolist())) == 3
        counts[picked] += 1
    assert chisquare(counts).pvalue > 1e-3, counts
    # and a draw that favoured low indices would fail the same test
    assert chisquare(counts + np.linspace(120, -120, 12)).pvalue < 1e-3


def test_label_uncertainty_is_one_when_new_or_split_and_low_when_unanimous():
    lu = label_uncertainty(np.array([0, 4, 4, 3]), np.array([[0], [2], [4], [2]]))
    # Beta(1,1), Beta(3,3): P(p < 1/2) = 1/2; Beta(5,1): 1/32; Beta(3,2): 5/16
    assert lu.tolist() == pytest.approx([1.0, 1.0, 2 / 32, 2 * 5 / 16])


def test_lmu_lets_a_split_episode_beat_a_new_one_and_margin_does_not_see_answers():
    # rows: a split episode (2 of 4 said push) and a unanimous one, both near the
    # boundary (|f| = 0.1), and a new episode far from it (|f| = 0.7)
    decisions = np.array([[0.1], [0.1], [0.7]])
    answers, ticked = np.array([4, 4, 0]), np.array([[2], [4], [0]])
    rng = np.random.default_rng(0)
    lmu = scores("lmu", decisions, answers, ticked, rng)
    assert lmu[0] > lmu[2] > lmu[1]
    margin = scores("margin", decisions, answers, ticked, rng)
    assert margin[0] == margin[1] > margin[2]


def test_a_diverse_batch_skips_near_duplicates():
    features = np.zeros((8, 2))
    features[:4] = [[0, 0], [0, 1e-3], [1e-3, 0], [1e-3, 1e-3]]  # four near-identical episodes
    features[4:] = [[1, 0], [0, 1], [-1, 0], [0, -1]]
    score = np.array([1.0, 0.99, 0.98, 0.97, 0.8, 0.8, 0.8, 0.8])
    top, _ = choose("margin", -np.log(score)[:, None], np.ones(8), np.ones((8, 1)), features, 4, 0,
                    diversity=0.0)  # fmt: skip
    assert sorted(top.tolist()) == [0, 1, 2, 3]
    diverse, _ = choose("margin", -np.log(score)[:, None], np.ones(8), np.ones((8, 1)), features,
                        4, 0, diversity=1.0)  # fmt: skip
    assert diverse[0] == 0 and set(diverse[1:].tolist()) <= {4, 5, 6, 7}


def answered_cluster(seed: int = 0):
    """13 features: 30 answered episodes in one tight cluster (3 answers each, all ticking
    label 0, none label 1), 10 unanswered ones far from it, and episode 0 unanswered inside it."""
    rng = np.random.default_rng(seed)
    X = np.r_[rng.normal(0, 0.3, (30, 13)), rng.normal(4, 0.3, (10, 13))]
    answers = np.r_[np.full(30, 3), np.zeros(10)].astype(int)
    ticked = np.zeros((40, 2), int)
    ticked[:30, 0] = 3
    answers[0], ticked[0] = 0, 0
    return X, answers, ticked


def test_neighbors_ranks_an_unseen_episode_in_an_unexplored_region_above_one_among_answers():
    X, answers, ticked = answered_cluster()
    lu = neighbor_uncertainty(X, answers, ticked)
    # episode 0 (never answered) sits among 30 unanimous episodes: nearly certain; the
    # unexplored ones have no evidence near them: Beta(1, 1) for every label, LU 1
    assert lu[0] < 0.05 and lu[30:] == pytest.approx(1.0, abs=1e-6)
    assert lu[1:30].max() < 0.05  # the answered ones too (their own 3 answers and the cluster's)
    # margin and lmu see only the model's decision values: without them episode 0 and the
    # far ones tie, and lmu's LU (own answers only) calls episode 0 as unsure as the far ones
    assert label_uncertainty(answers[[0, 30]], ticked[[0, 30]]).tolist() == [1.0, 1.0]
    picked, score = choose("balanced", np.zeros((40, 2)), answers, ticked, X, 5, seed=0)
    assert set(picked.tolist()) <= set(range(30, 40)) and 0 not in picked
    again, score_again = choose("balanced", np.zeros((40, 2)), answers, ticked, X, 5, seed=0)
    assert again.tolist() == picked.tolist() and np.array_equal(score, score_again)


def test_neighbors_asks_again_about_a_split_episode_before_a_unanimous_one():
    X, answers, ticked = answered_cluster()
    X[1] += 8.0  # episode 1 moved far from everything, answered 3 times
    X[2] = X[1] + 0.01  # and an episode next to it, answered the same 3 times
    ticked[1, 1] = 2  # episode 1: 2 of 3 ticked label 1 (split); episode 2: none did
    ticked[2, 1] = 0
    lu = neighbor_uncertainty(X, answers, ticked)
    assert lu[1] > lu[2] > lu[3]  # the pair disagree; 3 sits in the unanimous cluster


def test_a_capped_episode_is_evidence_for_its_neighbours_but_never_picked():
    X, answers, ticked = answered_cluster()
    eligible = answers < 3  # the cluster's episodes are at the cap: only 0 and the far ones
    picked, score = choose("balanced", np.zeros((40, 2)), answers, ticked, X, 11, seed=1,
                           eligible=eligible)  # fmt: skip
    assert sorted(picked.tolist()) == [0, *range(30, 40)]
    assert picked[-1] == 0  # last: its capped neighbours already answered for it
    assert np.isnan(score[~eligible]).all() and not np.isnan(score[eligible]).any()
    # without the capped episodes' answers episode 0 would be as unsure as the far ones
    alone = neighbor_uncertainty(X[eligible], answers[eligible], ticked[eligible])
    assert alone[0] == pytest.approx(1.0)


def test_the_smoothing_width_follows_how_far_the_answers_agree():
    """On a line of episodes: answers alike everywhere, the widest kernel of the grid (every
    neighbour's answers help); answers that change halfway, one >= 8x narrower (across the
    change, neighbours mislead)."""
    line = np.linspace(0, 1, 40)[:, None] * np.ones((1, 13))
    d2 = squared_distances(line)
    answers = np.full(40, 4)
    alike = np.full((40, 1), 4)
    assert smoothing_gamma(d2, answers, alike) == pytest.approx(
        SMOOTHING_GRID[0] / median_width(d2)
    )
    halfway = np.where(np.arange(40) < 20, 4, 0)[:, None]
    assert smoothing_gamma(d2, answers, halfway) >= 8 * SMOOTHING_GRID[0] / median_width(d2)


def test_the_card_says_which_strategy_chose_the_answers_and_warns_only_for_a_model_based_one():
    from affordlake.models.card import selection_line

    plain = selection_line({"answer_selection": {"none": 448}})
    assert "448 not chosen by `survey next`" in plain and "biased" not in plain
    assert "biased" not in selection_line({"answer_selection": {"none": 448, "random": 50}})
    active = selection_line({"answer_selection": {"lmu": 50, "none": 448}})
    assert "50 by `lmu`" in active and "are biased" in active
    assert selection_line({}) == ""  # a model trained before the record existed


@pytest.mark.slow  # the line lake's model: ~5-20 s to train on 2 cores
def test_margin_picks_the_episodes_nearest_the_labels_boundary(line):
    lake, model = line
    picked = next_episodes(lake, model, 4, strategy="margin", diversity=0.0)
    assert set(picked.episode_ids) <= set(NEAREST), picked.episode_ids
    far = [f"ep{i:04d}" for i in np.argsort(-np.abs(DXS))[:10]]
    assert not set(picked.episode_ids) & set(far)
    scores_in_order = [p.score for p in picked.episodes]
    assert scores_in_order == sorted(scores_in_order, reverse=True)
    assert picked.eligible == len(DXS)


@pytest.mark.slow  # the line lake's model: ~5-20 s to train on 2 cores
@pytest.mark.parametrize("strategy", ["random", "margin", "lmu", "balanced"])
def test_the_cap_holds_and_first_or_another_is_said(line, strategy):
    lake, model = line
    picked = next_episodes(lake, model, 100, strategy=strategy, cap=2)
    eligible = {f"ep{i:04d}" for i, k in enumerate(ANSWERS) if k < 2}
    assert set(picked.episode_ids) == eligible and picked.eligible == len(eligible)
    assert {(p.answer, p.answers) for p in picked.episodes} == {("another", 1)}
    assert len(next_episodes(lake, model, 100, strategy=strategy, cap=1).episodes) == 0


@pytest.mark.slow  # the line lake's model: ~5-20 s to train on 2 cores
def test_a_held_out_episode_is_never_picked(line, tmp_path, capsys):
    lake, model = line
    held = tmp_path / "held.txt"
    write_episode_ids(held, NEAREST)
    for strategy in ("margin", "lmu", "balanced"):
        out = tmp_path / f"{strategy}.json"
        argv = ["survey", "next", "--lake", str(lake), "--model", str(model), "--n", "5",
                "--strategy", strategy, "--held-out", str(held), "--out", str(out), "-q"]  # fmt: skip
        assert main(argv) == 0
        chosen = read_selection(out).episode_ids
        assert len(chosen) == 5 and not set(chosen) & set(NEAREST)
    for seed in range(8):
        chosen = next_episodes(lake, model, 10, "random", seed=seed, held_out=NEAREST)
        assert not set(chosen.episode_ids) & set(NEAREST)
    held.write_text("ep0001\nno-such-episode\n")
    line_ = one_error(capsys, ["survey", "next", "--lake", str(lake), "--model", str(model),
                            "--n", "3", "--held-out", str(held)])  # fmt: skip
    assert "no-such-episode" in line_


@pytest.mark.slow  # the line lake's model: ~5-20 s to train on 2 cores
def test_the_selection_file_round_trips_and_refuses_edits(line, tmp_path, capsys):
    lake, model = line
    selection = next_episodes(lake, model, 5, strategy="lmu", seed=3)
    path = write_selection(tmp_path / "sel.json", selection)
    back = read_selection(path)
    assert back == selection and back.selection_id == selection.selection_id
    assert next_episodes(lake, model, 5, strategy="lmu", seed=3) == selection  # deterministic
    doc = json.loads(path.read_text())
    assert {"episode_id", "score", "strategy", "answer"} <= set(doc["episodes"][0])
    doc["episodes"][0]["score"] = "high"
    path.write_text(json.dumps(doc))
    with pytest.raises(AffordlakeError, match=r"episodes\[0\]\.score: expected number"):
        read_selection(path)
    doc["episodes"][0]["score"] = 0.5
    path.write_text(json.dumps(doc))
    with pytest.raises(AffordlakeError, match="selection_id: .* does not match"):
        read_selection(path)
    line_ = one_error(capsys, ["survey", "simulate", "--lake", str(lake), "--episodes-from",
                            str(tmp_path / "missing.json")])  # fmt: skip
    assert "missing.json" in line_
    assert main(["survey", "next", "--lake", str(lake), "--model", str(model), "--n", "2",
                 "--format", "json"]) == 0  # fmt: skip
    printed = json.loads(capsys.readouterr().out)
    assert printed["strategy"] == "balanced" and len(printed["episodes"]) == 2  # the default


def test_next_output_drives_the_simulated_crowd_and_the_web_queue(labelled_lake, tmp_path):
    """survey next -> survey simulate --episodes-from -> response_selections -> train records it;
    the same file as `survey serve --queue`: only its episodes, one answer each, then done."""
    import httpx
    from survey_helpers import answer, free_port, start_server

    from affordlake.lake import Lake
    from affordlake.tables import read_table

    lake = tmp_path / "lake"
    shutil.copytree(labelled_lake, lake)
    (lake / "survey" / "answers.sqlite").unlink()  # the fixture's is a stand-in, not SQLite
    model = tmp_path / "model"
    base = ["--lake", str(lake)]
    train(lake, model, FAST)
    sel = tmp_path / "sel.json"
    argv = ["survey", "next", *base, "--model", str(model), "--n", "4", "--strategy", "lmu"]
    assert main([*argv, "--out", str(sel)]) == 0
    chosen = read_selection(sel)

    port = free_port()
    proc = start_server(lake, port, "--queue", str(sel))
    try:
        url = f"http://127.0.0.1:{port}"
        served = []
        for worker in ("w1", "w2", "w3", "w4", "w5"):
            got = httpx.get(f"{url}/api/next", params={"participant": worker}).json()
            if got["done"]:
                assert got["reason"] == "no_episodes"
                break
            served.append(got["episode_id"])
            body = answer(
                got["episode_id"], worker, valid_labels=["touch"], canonical_label="touch"
            )
            assert httpx.post(f"{url}/api/responses", json=body).status_code == 201
        assert sorted(served) == sorted(chosen.episode_ids) and len(served) == 4
    finally:
        proc.terminate()
        proc.wait(timeout=10)

    before = read_table(Lake(lake), "responses", ["response_id"]).num_rows
    assert main(["survey", "simulate", *base, "--episodes-from", str(sel), "-q"]) == 0
    assert main(["survey", "simulate", *base, "--episodes-from", str(sel), "-q"]) == 0  # a no-op
    responses = read_table(Lake(lake), "responses", ["response_id", "episode_id"])
    assert responses.num_rows == before + 4
    recorded = read_table(Lake(lake), "response_selections").to_pylist()
    assert len(recorded) == 4 and {r["strategy"] for r in recorded} == {"lmu"}
    by_id = dict(zip(responses.column("response_id").to_pylist(),
                     responses.column("episode_id").to_pylist(), strict=True))  # fmt: skip
    assert sorted(by_id[r["response_id"]] for r in recorded) == sorted(chosen.episode_ids)
    train(lake, model, FAST)
    info = json.loads((model / "model.json").read_text())
    counts = info["answer_selection"]  # over the training rows (answers that passed the checks)
    assert set(counts) == {"lmu", "none"} and 1 <= counts["lmu"] <= 4
    assert sum(counts.values()) == info["lake"]["training_rows"]
    assert "are biased" in (model / "README.md").read_text()
