"""The episode-level permutation test: answer sets move whole between episodes.

An episode's answers share its feature vector and come from one clip, so
they are not independent draws. Under the null hypothesis (a label does not
depend on the features) the episodes' answer sets are exchangeable: giving
each episode the whole answer set of another (its answers, their labels and
their number) is the exact randomisation test for answers clustered by
episode. The answer-level test (``validation.permutation_p``) instead deals
single answers out over all rows, which splits an episode's answers between
labels; it treats clustered answers as independent, and each of its
permuted folds holds about two collapsed rows per episode.

The statistic is the answer-level test's: over the fixed grouped folds, the
mean of the test fold's AUROC over its answers, each fold's model fitted on
its training episodes' answers. An exact RBF SVC (alone or behind its
scaler) is fitted on one row per (episode, label) weighted by its answers,
on a kernel among the fold's training episodes; the scaler is weighted by
each episode's answers, as a fit on the answers would be. Any other
estimator is fitted on the permuted answers themselves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn import config_context
from sklearn.base import clone

from affordlake.models.collapse import DistinctRows, apply_rows, collapsible, fit_rows
from affordlake.models.fold_kernels import kernel_svm, precomputed_svc_scores
from affordlake.models.validation import Splits, weighted_auroc

PERMUTATION_SEED_TAG = 0xE915  # the permutations' stream, apart from the bootstrap's


@dataclass(frozen=True)
class EpisodeAnswers:
    """One label's answers counted per episode, and the grouped test fold holding each."""

    first_row: np.ndarray  # (E,) a row of each episode: its feature vector
    positive: np.ndarray  # (E,) answers with the label
    negative: np.ndarray  # (E,) answers without it
    fold: np.ndarray  # (E,) the test fold holding the episode's answers

    @classmethod
    def of(cls, X: np.ndarray, y: np.ndarray, groups: np.ndarray, splits: Splits) -> EpisodeAnswers:
        _, first, inverse = np.unique(
            np.asarray(groups).astype(str), return_index=True, return_inverse=True
        )
        inverse = inverse.reshape(-1)
        if not np.array_equal(X, X[first][inverse]):
            raise ValueError("episode permutation: an episode's answers have different features")
        fold_of_row = np.full(len(y), -1, dtype=np.int64)
        for k, (_, test) in enumerate(splits):
            fold_of_row[test] = k
        fold = fold_of_row[first]
        if (fold < 0).any() or not np.array_equal(fold_of_row, fold[inverse]):
            raise ValueError("episode permutation needs folds grouped by episode (k-fold)")
        is_positive = np.asarray(y) == 1
        positive = np.bincount(inverse, weights=is_positive, minlength=len(first)).astype(int)
        answers = np.bincount(inverse, minlength=len(first))
        return cls(first_row=first, positive=positive, negative=answers - positive, fold=fold)

    @property
    def n_episodes(self) -> int:
        return len(self.first_row)


def episode_permutation_p(
    estimator,
    X: np.ndarray,
    y: np.ndarray,
    groups: np.ndarray,
    splits: Splits,
    n_permutations: int,
    seed: int,
) -> float:
    """p-value of the fold-mean AUROC against episode permutations, (C + 1) / (N + 1).

    ``splits`` are the fixed folds grouped by ``groups`` (episode ids);
    permutation i gives episode e the answers of episode ``order_i[e]``.
    """
    episodes = EpisodeAnswers.of(X, y, groups, splits)
    rng = np.random.default_rng([seed, PERMUTATION_SEED_TAG])
    orders = [np.arange(episodes.n_episodes)]
    orders += [rng.permutation(episodes.n_episodes) for _ in range(n_permutations)]
    score, *permuted = fold_mean_aurocs(estimator, X, episodes, orders)
    return float((np.sum(np.array(permuted) >= score) + 1.0) / (n_permutations + 1))


def fold_mean_aurocs(
    estimator, X: np.ndarray, episodes: EpisodeAnswers, orders: list[np.ndarray]
) -> np.ndarray:
    """Per order of the answer sets, the mean over folds of the test fold's AUROC."""
    if kernel_svm(estimator) is None:
        return np.array([_answers_fold_mean(estimator, X, episodes, order) for order in orders])
    folds = [_KernelFold.of(estimator, X, episodes, k) for k in range(int(episodes.fold.max()) + 1)]
    with config_context(assume_finite=True):  # the kernels are finite (see fold_kernels.py)
        return np.array(
            [
                np.nanmean(
                    [
                        fold.auroc(episodes.positive[order], episodes.negative[order])
                        for fold in folds
                    ]
                )
                for order in orders
            ]
        )


@dataclass
class _KernelFold:
    """One grouped fold's episodes, and the SVC refitted on it for every order of answer sets."""

    train: np.ndarray  # (E,) bool: a training episode of this fold
    test: np.ndarray  # (E,) bool
    V_train: np.ndarray  # the training episodes' feature vectors
    V_test: np.ndarray
    scaled: bool  # behind a StandardScaler (the scale is refitted per order: weighted by answers)
    gamma: float
    svc: object  # the SVC, fitted on a precomputed kernel for each order

    @classmethod
    def of(cls, estimator, X: np.ndarray, episodes: EpisodeAnswers, k: int) -> _KernelFold:
        scaler, svc = kernel_svm(estimator)
        train, test = episodes.fold != k, episodes.fold == k
        return cls(
            train=train,
            test=test,
            V_train=X[episodes.first_row[train]],
            V_test=X[episodes.first_row[test]],
            scaled=scaler is not None,
            gamma=svc.gamma,
            svc=svc,
        )

    def auroc(self, positive: np.ndarray, negative: np.ndarray) -> float:
        """The test episodes' AUROC over their answers (NaN without both labels on a side)."""
        pos, neg = positive[self.train], negative[self.train]
        if not pos.any() or not neg.any():
            return np.nan
        V_train, V_test = self.V_train, self.V_test
        if self.scaled:  # distances do not move with the mean: only the scale matters
            scale = answer_weighted_scale(V_train, (pos + neg).astype(float))
            V_train, V_test = V_train / scale, V_test / scale
        kernel = rbf_of(squared_distances(V_train), self.gamma)
        kernel_test = rbf_of(squared_distances(V_test, V_train), self.gamma)
        at = np.r_[np.flatnonzero(pos), np.flatnonzero(neg)]
        labels = np.r_[np.ones(np.count_nonzero(pos)), np.zeros(np.count_nonzero(neg))]
        weights = np.r_[pos[pos > 0], neg[neg > 0]].astype(float)
        scores = precomputed_svc_scores(
            self.svc,
            kernel.take(at, axis=0).take(at, axis=1),
            labels,
            weights,
            kernel_test.take(at, axis=1),
        )
        return float(
            weighted_auroc(
                np.r_[np.ones(len(scores)), np.zeros(len(scores))],
                np.r_[scores, scores],
                np.r_[positive[self.test], negative[self.test]].astype(float),
            )[0]
        )


def squared_distances(A: np.ndarray, B: np.ndarray | None = None) -> np.ndarray:
    """``euclidean_distances(A, B, squared=True)`` on float64 arrays: its arithmetic, step
    for step (the same bits), without its input checks (a fixed cost paid per order)."""
    A_norms = np.einsum("ij,ij->i", A, A)[:, np.newaxis]
    B_norms = A_norms.T if B is None else np.einsum("ij,ij->i", B, B)[np.newaxis, :]
    distances = -2 * (A @ (A if B is None else B).T)
    distances += A_norms
    distances += B_norms
    np.maximum(distances, 0, out=distances)
    if B is None:
        np.fill_diagonal(distances, 0)
    return distances


def rbf_of(squared: np.ndarray, gamma: float) -> np.ndarray:
    """exp(-gamma d^2), in place."""
    squared *= -gamma
    return np.exp(squared, out=squared)


def answer_weighted_scale(V: np.ndarray, answers: np.ndarray) -> np.ndarray:
    """StandardScaler's ``scale_`` fitted on the answers (each vector repeated per answer)."""
    mean = np.average(V, axis=0, weights=answers)
    scale = np.sqrt(np.average((V - mean) ** 2, axis=0, weights=answers))
    return np.where(scale < 10 * np.finfo(float).eps, 1.0, scale)  # constant: as sklearn, 1


def _answers_fold_mean(
    estimator, X: np.ndarray, episodes: EpisodeAnswers, order: np.ndarray
) -> float:
    """The statistic on the permuted answers themselves (estimators without a kernel path)."""
    positive, negative = episodes.positive[order], episodes.negative[order]
    answers = positive + negative
    rows = np.repeat(episodes.first_row, answers)
    Xp = X[rows]
    within = np.arange(len(rows)) - np.repeat(np.cumsum(answers) - answers, answers)
    yp = (within < np.repeat(positive, answers)).astype(float)  # an episode's yeses first
    fold = np.repeat(episodes.fold, answers)
    distinct = DistinctRows.of(Xp) if collapsible(estimator) else None
    aurocs = []
    for k in range(int(episodes.fold.max()) + 1):
        train, test = np.flatnonzero(fold != k), np.flatnonzero(fold == k)
        if len(np.unique(yp[train])) < 2 or len(np.unique(yp[test])) < 2:
            aurocs.append(np.nan)
            continue
        model = fit_rows(clone(estimator), Xp, yp, train, distinct)
        scores = apply_rows(model, "decision_function", Xp, test, distinct)
        aurocs.append(weighted_auroc(yp[test], scores, np.ones(len(test)))[0])
    return float(np.nanmean(aurocs))
