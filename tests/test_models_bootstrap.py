"""The episode bootstrap behind every macro AUROC interval in metrics.json."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from affordlake.models.validation import (
    EpisodeBootstrap,
    episode_resample_weights,
    interval95,
    weighted_auroc,
)


def _episodes(n_episodes: int, answers: int, seed: int = 0):
    """Scores that separate the labels moderately; each episode's answers share its score."""
    rng = np.random.default_rng(seed)
    y_ep = rng.random(n_episodes) < 0.4
    score_ep = y_ep * 1.0 + rng.normal(0, 1.0, n_episodes)
    groups = np.repeat([f"ep{i}" for i in range(n_episodes)], answers)
    return np.repeat(y_ep.astype(int), answers), np.repeat(score_ep, answers), groups


def test_unit_weights_give_roc_auc_score_ties_included():
    rng = np.random.default_rng(1)
    y = rng.integers(0, 2, 300)
    scores = np.round(rng.normal(size=300) + y, 1)  # many ties
    assert weighted_auroc(y, scores, np.ones((1, 300)))[0] == pytest.approx(
        roc_auc_score(y, scores), abs=1e-12
    )


def test_integer_weights_are_duplicated_rows():
    rng = np.random.default_rng(2)
    y, scores = rng.integers(0, 2, 50), rng.normal(size=50)
    w = rng.integers(0, 4, 50)
    expected = roc_auc_score(np.repeat(y, w), np.repeat(scores, w))
    assert weighted_auroc(y, scores, w[None, :].astype(float))[0] == pytest.approx(expected)


def test_resamples_draw_whole_episodes():
    _, _, groups = _episodes(30, 3)
    w = episode_resample_weights(groups, 200, seed=0)
    assert w.shape == (200, 90)
    per_episode = w.reshape(200, 30, 3)
    assert np.all(per_episode == per_episode[:, :, :1])  # an episode's answers go together
    assert np.allclose(per_episode[:, :, 0].sum(axis=1), 30)  # 30 draws of episodes


def test_interval_contains_the_estimate_and_narrows_with_more_episodes():
    widths = []
    for n in (40, 160, 640):
        y, s, g = _episodes(n, 3, seed=n)
        point = roc_auc_score(y, s)
        lo, hi = interval95(weighted_auroc(y, s, episode_resample_weights(g, 1000, seed=0)))
        assert lo <= point <= hi
        widths.append(hi - lo)
    assert widths[0] > widths[1] > widths[2]
    assert widths[0] > 1.6 * widths[2]  # ~ 1/sqrt(n): 4x the episodes, half the width


@pytest.mark.parametrize("scores_per", ["episode", "answer", "tied"])
def test_resampled_aurocs_on_collapsed_rows_are_those_of_the_rows_bit_for_bit(scores_per):
    """EpisodeBootstrap.auroc weighs one row per (episode, label, score): the same AUROCs as
    every answer weighted by its episode's draws, exactly (whole-number weights)."""
    rng = np.random.default_rng(7)
    groups = rng.integers(0, 40, 400).astype(str)
    y = rng.integers(0, 2, 400)
    bootstrap = EpisodeBootstrap.draw(groups, 250, 0)
    scores = {
        "episode": rng.normal(size=40)[bootstrap.inverse],  # a grouped fold's scores
        "answer": rng.normal(size=400),
        "tied": np.round(rng.normal(size=400), 1),
    }[scores_per]
    by_rows = weighted_auroc(y, scores, bootstrap.row_weights())
    assert np.array_equal(bootstrap.auroc(y, scores), by_rows, equal_nan=True)
    assert np.isfinite(by_rows).all() and 0.3 < np.mean(by_rows) < 0.7
