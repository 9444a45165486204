"""Cross-validation of the labeling functions: folds, out-of-fold scores, AUROC, p-values.

An episode has several responses with the same features. Ungrouped folds (the
paper's protocol) put copies of one feature vector in both the training and
the test fold, so a classifier can score by remembering episodes; the primary
folds are grouped by ``episode_id`` (``StratifiedGroupKFold``) so every test
answer is about an episode the model never saw. Every fitted step (the SVM,
and in the standardised option the scaler and the gamma search) is fitted on
the training folds only: it is a clone per fold.

With ``collapse`` (the default) a collapsible estimator is fitted per fold
on the fold's training rows collapsed to (feature vector, label) rows
weighted by their counts (``models/collapse.py``): the same folds, the same
problem, a cost that grows with episodes. Scores and AUROCs stay per answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from sklearn.base import clone
from sklearn.metrics import accuracy_score, roc_auc_score
from sklearn.model_selection import StratifiedGroupKFold, StratifiedKFold, permutation_test_score
from sklearn.utils import check_random_state

from affordlake.models.answer_roc import answer_roc, curve_auc
from affordlake.models.collapse import (
    DistinctRows,
    apply_rows,
    collapsible,
    fit_rows,
    mapped_rows,
)
from affordlake.models.fold_kernels import fold_mean_aurocs, kernel_svm

Splits = list[tuple[np.ndarray, np.ndarray]]
MACRO_GRID = np.linspace(0.0, 1.0, 101)


def make_splits(
    y: np.ndarray, groups: np.ndarray | None, n_splits: int, seed: int, grouped: bool = True
) -> Splits:
    """Stratified folds, grouped by ``groups`` (episode ids) unless ``grouped`` is False."""
    X = np.zeros((len(y), 1))
    if grouped:
        cv = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
        return [(tr, te) for tr, te in cv.split(X, y, groups)]
    cv = StratifiedKFold(n_splits=n_splits, shuffle=True, random_state=seed)
    return [(tr, te) for tr, te in cv.split(X, y)]


@dataclass
class LabelCV:
    """Out-of-fold results of one binary labeling function."""

    scores: np.ndarray  # (n,) out-of-fold decision values
    auroc: float  # from the pooled out-of-fold scores
    fold_auroc: list[float]
    fpr: np.ndarray
    tpr: np.ndarray
    threshold: float  # decision value at the ROC's Youden point (max tpr - fpr)
    estimators: list  # the per-fold fitted clones (to inspect what each saw)
    # (n_splits, len(MACRO_GRID)): each test fold's ROC on the grid, NaN where the fold
    # holds one class only (what macro_roc's per-fold macro average is made of)
    fold_tpr: np.ndarray | None = None

    def to_json(self, digits: int = 6) -> dict:
        folds = np.array(self.fold_auroc, float)
        return {
            "auroc": round(self.auroc, digits),
            "fold_auroc_mean": round(float(np.nanmean(folds)), digits),
            "fold_auroc_sd": round(float(np.nanstd(folds, ddof=1)), digits)
            if len(folds) > 1
            else 0.0,
            "fold_auroc": [round(float(a), digits) for a in folds],
            "roc": {
                "fpr": [round(float(v), digits) for v in self.fpr],
                "tpr": [round(float(v), digits) for v in self.tpr],
            },
        }


def distinct_rows(estimator, X: np.ndarray, collapse: bool) -> DistinctRows | None:
    """The rows' distinct vectors when ``estimator`` is to be fitted collapsed, else None."""
    return DistinctRows.of(X) if collapse and collapsible(estimator) else None


def fold_rows(estimator, X: np.ndarray, collapse: bool) -> DistinctRows | None:
    """The distinct vectors cross-validation fits and scores ``estimator`` on: collapsed
    (:func:`distinct_rows`), or each mapped once by a Nystroem pipeline (``mapped_rows``)."""
    distinct = distinct_rows(estimator, X, collapse)
    return distinct if distinct is not None else mapped_rows(estimator, X)


def label_cv(
    estimator, X: np.ndarray, y: np.ndarray, splits: Splits, collapse: bool = True
) -> LabelCV:
    """Fit a clone per fold on its training rows; score its test rows."""
    distinct = fold_rows(estimator, X, collapse)
    scores = np.full(len(y), np.nan)
    fold_auroc, fold_tpr, fitted = [], [], []
    for train, test in splits:
        model = fit_rows(clone(estimator), X, y, train, distinct)
        scores[test] = apply_rows(model, "decision_function", X, test, distinct)
        fitted.append(model)
        both = len(np.unique(y[test])) == 2
        if both:
            curve_fpr, curve_tpr, _ = answer_roc(y[test], scores[test])
            fold_auroc.append(curve_auc(curve_fpr, curve_tpr))
            fold_tpr.append(grid_roc(curve_fpr, curve_tpr))
        else:
            fold_auroc.append(np.nan)
            fold_tpr.append(np.full(len(MACRO_GRID), np.nan))
    fpr, tpr, thresholds = answer_roc(y, scores)
    best = int(np.argmax(tpr - fpr))
    threshold = float(thresholds[best]) if np.isfinite(thresholds[best]) else float(scores.max())
    return LabelCV(
        scores=scores,
        auroc=curve_auc(fpr, tpr),
        fold_auroc=[float(a) for a in fold_auroc],
        fpr=fpr,
        tpr=tpr,
        threshold=threshold,
        estimators=fitted,
        fold_tpr=np.array(fold_tpr),
    )


def grid_roc(fpr: np.ndarray, tpr: np.ndarray) -> np.ndarray:
    """One ROC curve's true positive rate on MACRO_GRID (0 at fpr 0, as sklearn's example
    of averaged k-fold curves), so curves of different folds and labels can be averaged."""
    on_grid = np.interp(MACRO_GRID, fpr, tpr)
    on_grid[0] = 0.0
    return on_grid


def permutation_p(
    estimator,
    X: np.ndarray,
    y: np.ndarray,
    splits: Splits,
    n_permutations: int,
    seed: int,
    collapse: bool = True,
) -> float:
    """p-value of the fold-mean AUROC against label permutations, (C + 1) / (N + 1).

    The folds are fixed (the grouped ones) and the labels are permuted across
    all rows (``groups`` is not passed: sklearn would permute within groups).
    Collapsed, it is ``permutation_test_score``'s loop over the same
    permutations (one ``RandomState(seed)``, drawn in the same order), each
    permuted fold collapsed anew: a permutation splits an episode's answers
    between labels, and the weights follow. An RBF SVC (behind its scaler or
    not) fits every labeling on its fold's one precomputed kernel
    (``models/fold_kernels.py``).
    """
    distinct = distinct_rows(estimator, X, collapse)
    if distinct is not None:
        rng = check_random_state(seed)
        labelings = [y] + [y[rng.permutation(len(y))] for _ in range(n_permutations)]
        if kernel_svm(estimator) is not None:  # one kernel per fold for every permutation
            score, *permuted = fold_mean_aurocs(estimator, X, labelings, splits, distinct)
        else:
            score, *permuted = [_fold_mean_auroc(estimator, X, yp, splits, distinct)
                                for yp in labelings]  # fmt: skip
        return float((np.sum(np.array(permuted) >= score) + 1.0) / (n_permutations + 1))
    _, _, p = permutation_test_score(
        estimator,
        X,
        y,
        cv=splits,
        n_permutations=n_permutations,
        random_state=seed,
        scoring="roc_auc",
    )
    return float(p)


def _fold_mean_auroc(estimator, X, y, splits: Splits, distinct: DistinctRows) -> float:
    """The mean over folds of the test fold's AUROC (``permutation_test_score``'s score)."""
    aurocs = []
    for train, test in splits:
        model = fit_rows(clone(estimator), X, y, train, distinct)
        aurocs.append(
            roc_auc_score(y[test], apply_rows(model, "decision_function", X, test, distinct))
        )
    return float(np.mean(aurocs))


def macro_roc(results: dict[str, LabelCV], digits: int = 6) -> dict:
    """The labels' mean AUROC (the paper's 'mean across all labels') and mean ROC curve,
    both from each label's pooled out-of-fold scores; and ``fold_macro``, the paper's
    "k-fold macro-average curves" (Fig. 9) as :func:`fold_macro_roc` computes them."""
    tprs = [np.interp(MACRO_GRID, r.fpr, r.tpr) for r in results.values()]
    mean_tpr = np.mean(tprs, axis=0) if tprs else MACRO_GRID
    if tprs:
        mean_tpr[0] = 0.0
    return {
        "macro_auroc": round(float(np.mean([r.auroc for r in results.values()])), digits),
        "macro_roc": {
            "fpr": [round(float(v), digits) for v in MACRO_GRID],
            "tpr": [round(float(v), digits) for v in mean_tpr],
        },
        "fold_macro": fold_macro_roc(results, digits),
    }


def fold_macro_roc(results: dict[str, LabelCV], digits: int = 6) -> dict:
    """Per fold, the labels' mean ROC curve (on MACRO_GRID) and mean AUROC; then the mean
    and sd of those over the folds.

    Fold k of every label is the k-th test fold of that label's own split (the
    folds are stratified per label, so fold k holds different answers for two
    labels). A fold with one class of a label leaves that label out of the
    fold's mean. Averaging is linear, so the mean curve is also the labels' mean
    of each label's fold-mean curve; the sd across folds is what the pairing adds.
    """
    if not results:
        return {"fpr": [], "tpr": [], "tpr_sd": [], "fold_auroc": [], "auroc": None,
                "auroc_sd": None}  # fmt: skip
    curves = np.stack([r.fold_tpr for r in results.values()])  # (labels, folds, grid)
    aurocs = np.array([r.fold_auroc for r in results.values()], float)  # (labels, folds)
    with np.errstate(invalid="ignore"):
        per_fold_curve = np.nanmean(curves, axis=0)  # (folds, grid)
        per_fold_auroc = np.nanmean(aurocs, axis=0)  # (folds,)
    n = len(per_fold_auroc)

    def r(values) -> list[float]:
        return [round(float(v), digits) for v in values]

    return {
        "fpr": r(MACRO_GRID),
        "tpr": r(np.nanmean(per_fold_curve, axis=0)),
        "tpr_sd": r(
            np.nanstd(per_fold_curve, axis=0, ddof=1) if n > 1 else np.zeros(len(MACRO_GRID))
        ),
        "fold_auroc": r(per_fold_auroc),
        "auroc": round(float(np.nanmean(per_fold_auroc)), digits),
        "auroc_sd": round(float(np.nanstd(per_fold_auroc, ddof=1)), digits) if n > 1 else 0.0,
    }


def canonical_accuracy(
    estimator, X: np.ndarray, y: np.ndarray, splits: Splits, collapse: bool = True
) -> float:
    """Accuracy of out-of-fold predictions (each row predicted by the fold that held it out)."""
    distinct = fold_rows(estimator, X, collapse)
    predicted = np.empty(len(y), dtype=object)
    for train, test in splits:
        model = fit_rows(clone(estimator), X, y, train, distinct)
        predicted[test] = apply_rows(model, "predict", X, test, distinct)
    return float(accuracy_score(y.astype(str), predicted.astype(str)))


BOOTSTRAP_RESAMPLES = 1000


@dataclass(frozen=True)
class EpisodeBootstrap:
    """Resamples of episodes, drawn once per training run and shared by every AUROC in it.

    The bootstrap's unit is the episode, not the answer: an episode's answers
    share one feature vector and one set of out-of-fold scores, so
    resampling answers would treat them as independent and narrow the
    interval. Sharing one draw across feature sets makes differences between
    them paired.
    """

    inverse: np.ndarray  # (n,) row -> episode
    counts: np.ndarray  # (n_resamples, n_episodes) how often each episode was drawn

    # resamples weighed at once: bounds the (chunk, n) temporaries (20,000 rows: 16 MB)
    CHUNK = 100

    @classmethod
    def draw(cls, groups: np.ndarray, n_resamples: int, seed: int) -> EpisodeBootstrap:
        _, inverse = np.unique(np.asarray(groups).astype(str), return_inverse=True)
        n_episodes = int(inverse.max()) + 1 if len(inverse) else 0
        rng = np.random.default_rng([seed, 0xB0075])
        draws = rng.integers(0, n_episodes, size=(n_resamples, n_episodes))
        counts = np.stack([np.bincount(d, minlength=n_episodes) for d in draws]).astype(float)
        return cls(inverse=inverse, counts=counts)

    def row_weights(self, resamples: slice = slice(None)) -> np.ndarray:
        """(resamples, n): each row counts as often as its episode was drawn."""
        return self.counts[resamples][:, self.inverse]

    def auroc(self, y: np.ndarray, scores: np.ndarray) -> np.ndarray:
        """(n_resamples,) AUROC of ``scores`` under each resample.

        Computed on one row per (episode, label, score) weighted by its rows:
        an episode's answers share its scores, so a resample's cost follows
        the episodes, not the answers. The weights are whole numbers, so every
        sum in :func:`weighted_auroc` is exact and the AUROCs are those of the
        rows, bit for bit.
        """
        episodes, labels, values, rows = self._collapsed(np.asarray(y) == 1, np.asarray(scores))
        n = len(self.counts)
        return np.concatenate(
            [
                weighted_auroc(labels, values, self.counts[i : i + self.CHUNK][:, episodes] * rows)
                for i in range(0, n, self.CHUNK)
            ]
        )

    def _collapsed(self, positive: np.ndarray, scores: np.ndarray):
        """(episode, label, score, how many rows) of each distinct (episode, label, score)."""
        order = np.lexsort((scores, positive, self.inverse))
        episode, label, value = self.inverse[order], positive[order], scores[order]
        starts = np.flatnonzero(
            np.r_[
                True,
                (episode[1:] != episode[:-1])
                | (label[1:] != label[:-1])
                | (value[1:] != value[:-1]),
            ]
        )
        rows = np.diff(np.r_[starts, len(order)]).astype(float)
        return episode[starts], label[starts].astype(float), value[starts], rows


def episode_resample_weights(groups: np.ndarray, n_resamples: int, seed: int) -> np.ndarray:
    """(n_resamples, n) row weights of :class:`EpisodeBootstrap`, all at once."""
    return EpisodeBootstrap.draw(groups, n_resamples, seed).row_weights()


def weighted_auroc(y: np.ndarray, scores: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """AUROC under each row of ``weights`` (one resample each); ties count a half.

    The Mann-Whitney form: with all weights 1 it equals ``roc_auc_score``.
    NaN where a resample has no positive or no negative row.
    """
    order = np.argsort(scores, kind="stable")
    s, yy, w = scores[order], np.asarray(y)[order] == 1, np.atleast_2d(weights)[:, order]
    starts = np.flatnonzero(np.r_[True, s[1:] != s[:-1]])  # one block per tied score
    pos = np.add.reduceat(w * yy, starts, axis=1)
    neg = np.add.reduceat(w * ~yy, starts, axis=1)
    below = np.cumsum(neg, axis=1) - neg  # negatives scored strictly lower
    total = pos.sum(axis=1) * neg.sum(axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(total > 0, (pos * (below + 0.5 * neg)).sum(axis=1) / total, np.nan)


def interval95(samples: np.ndarray, digits: int = 6) -> list[float]:
    """The 2.5 and 97.5 percentiles of bootstrap samples (NaN resamples left out)."""
    lo, hi = np.nanpercentile(samples, [2.5, 97.5])
    return [round(float(lo), digits), round(float(hi), digits)]
