"""ROC curves and AUROCs from counts per distinct score are sklearn's, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score, roc_curve

from affordlake.models.answer_roc import answer_auroc, answer_roc


def _answers(seed: int, n: int, episodes: int, tied: float):
    """``n`` answers on ``episodes`` episodes: an episode's answers share its score; a share
    ``tied`` of the episodes sit on one of the margins (+-1), as the paper's folds put them."""
    rng = np.random.default_rng(seed)
    per_episode = rng.normal(size=episodes)
    margin = rng.random(episodes) < tied
    per_episode[margin] = rng.choice([-1.0, 1.0], margin.sum())
    episode = rng.integers(0, episodes, n)
    return (rng.random(n) < 0.3).astype(int), per_episode[episode]


@pytest.mark.parametrize(
    ("seed", "n", "episodes", "tied"),
    [
        (0, 20_000, 540, 0.6),
        (1, 3_000, 540, 0.0),
        (2, 448, 90, 0.9),
        (3, 50, 50, 0.0),
        (4, 3, 2, 0),
    ],
)
def test_the_curve_and_its_area_are_sklearns(seed, n, episodes, tied):
    y, scores = _answers(seed, n, episodes, tied)
    if len(np.unique(y)) < 2:
        y[:2] = [0, 1]
    for labels in (y, y.astype(float)):
        for mine, theirs in zip(answer_roc(labels, scores), roc_curve(labels, scores), strict=True):
            assert mine.dtype == theirs.dtype and np.array_equal(mine, theirs)
        auroc = answer_auroc(labels, scores)
        assert auroc == roc_auc_score(labels, scores) and 0.0 <= auroc <= 1.0


def test_distinct_scores_and_perfect_orders_are_sklearns():
    rng = np.random.default_rng(5)
    y = (rng.random(400) < 0.5).astype(int)
    for scores in (rng.normal(size=400), y + 0.0, -(y + 0.0), np.round(rng.normal(size=400), 1)):
        assert answer_auroc(y, scores) == roc_auc_score(y, scores)
        assert all(
            np.array_equal(a, b)
            for a, b in zip(answer_roc(y, scores), roc_curve(y, scores), strict=True)
        )


def test_what_it_does_not_count_goes_to_sklearn():
    """One class: sklearn's warning and NaN; scores that are not finite: sklearn's error."""
    from sklearn.exceptions import UndefinedMetricWarning

    with pytest.warns(UndefinedMetricWarning):
        assert np.isnan(answer_auroc(np.zeros(5, int), np.arange(5.0)))
    with pytest.raises(ValueError, match="NaN|infinity"):
        answer_auroc(np.array([0, 1, 0]), np.array([0.1, np.nan, 0.3]))
