"""The episode-level permutation test: its statistic, its guards, and its calibration on null lakes
(``models_helpers.null_answers``: labels drawn per episode, independent of the features)."""

from __future__ import annotations

import numpy as np
import pytest
from models_helpers import null_answers
from scipy.stats import binom
from sklearn.svm import SVC

from affordlake.models.episode_permutation import (
    EpisodeAnswers,
    episode_permutation_p,
    fold_mean_aurocs,
    squared_distances,
)
from affordlake.models.estimators import PRIMARY_PROTOCOL, SVMParams, protocol_svm
from affordlake.models.validation import _fold_mean_auroc, distinct_rows, make_splits

PRIMARY = protocol_svm(PRIMARY_PROTOCOL, SVMParams(), 1000, 0)  # scaler + exact RBF SVC


def test_the_unpermuted_statistic_is_the_answer_level_one():
    """Order = identity: the fold-mean AUROC over answers that label_cv's folds give."""
    X, y, groups = null_answers(1, 60, 4, signal=True)
    splits = make_splits(y, groups, 4, 0)
    episodes = EpisodeAnswers.of(X, y, groups, splits)
    [score] = fold_mean_aurocs(PRIMARY, X, episodes, [np.arange(episodes.n_episodes)])
    expected = _fold_mean_auroc(PRIMARY, X, y, splits, distinct_rows(PRIMARY, X, True))
    assert score == pytest.approx(expected, abs=1e-12)
    assert score > 0.8


def test_a_permutation_moves_whole_answer_sets():
    X, y, groups = null_answers(2, 30, 3)
    splits = make_splits(y, groups, 4, 0)
    episodes = EpisodeAnswers.of(X, y, groups, splits)
    assert episodes.n_episodes == 30
    assert (episodes.positive + episodes.negative == 3).all()
    assert episodes.positive.sum() == y.sum()
    # every episode sits in one test fold
    for k, (_, test) in enumerate(splits):
        assert set(groups[test]) == {
            groups[episodes.first_row[e]] for e in np.flatnonzero(episodes.fold == k)
        }


def test_ungrouped_folds_and_mixed_features_are_refused():
    X, y, groups = null_answers(3, 30, 3)
    with pytest.raises(ValueError, match="grouped by episode"):
        EpisodeAnswers.of(X, y, groups, make_splits(y, groups, 4, 0, grouped=False))
    X2 = X.copy()
    X2[1, 0] += 1.0  # one answer of episode 0 with other features
    with pytest.raises(ValueError, match="different features"):
        EpisodeAnswers.of(X2, y, groups, make_splits(y, groups, 4, 0))


def test_the_kernel_path_and_the_plain_fits_give_the_same_statistics():
    """An SVC with an int gamma takes the plain path (fits on the permuted answers)."""
    X, y, groups = null_answers(4, 40, 3, signal=True)
    splits = make_splits(y, groups, 4, 0)
    episodes = EpisodeAnswers.of(X, y, groups, splits)
    rng = np.random.default_rng(0)
    orders = [np.arange(40)] + [rng.permutation(40) for _ in range(5)]
    fast = fold_mean_aurocs(SVC(kernel="rbf", gamma=2.0), X, episodes, orders)
    plain = fold_mean_aurocs(SVC(kernel="rbf", gamma=2), X, episodes, orders)
    np.testing.assert_allclose(fast, plain, atol=0.02)  # libsvm's tol, rows in another order
    assert fast[0] > 0.8 and abs(np.mean(fast[1:]) - 0.5) < 0.15


def test_the_orders_squared_distances_are_sklearns_bit_for_bit():
    """Each order's kernel skips euclidean_distances' checks, not its arithmetic."""
    from sklearn.metrics.pairwise import euclidean_distances

    rng = np.random.default_rng(0)
    A, B = rng.normal(size=(50, 13)), rng.normal(size=(20, 13))
    assert np.array_equal(squared_distances(A), euclidean_distances(A, squared=True))
    assert np.array_equal(squared_distances(B, A), euclidean_distances(B, A, squared=True))
    assert (np.diag(squared_distances(A)) == 0).all() and squared_distances(B, A).min() > 0


def test_a_learnable_label_gets_the_smallest_p_value():
    X, y, groups = null_answers(5, 60, 3, signal=True)
    splits = make_splits(y, groups, 4, 0)
    assert episode_permutation_p(PRIMARY, X, y, groups, splits, 19, 0) == 0.05


NULL_LAKES = 40


@pytest.mark.slow
def test_on_null_lakes_p_is_at_most_005_no_more_often_than_the_binomial_bound():
    """40 null lakes (fixed seeds), 19 permutations: P(p <= 0.05) is 1/20 for an exact test;
    the count of p <= 0.05 must stay within Binomial(40, 0.05)'s 99% quantile."""
    ps = []
    for seed in range(NULL_LAKES):
        X, y, groups = null_answers(100 + seed, 32, 3)
        splits = make_splits(y, groups, 4, seed)
        ps.append(episode_permutation_p(PRIMARY, X, y, groups, splits, 19, seed))
    ps = np.array(ps)
    bound = binom.ppf(0.99, NULL_LAKES, 0.05)
    assert np.sum(ps <= 0.05) <= bound, (np.sum(ps <= 0.05), bound)
    assert 0.3 < np.median(ps) < 0.7  # not stuck at one end either
