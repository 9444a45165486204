"""Answers collapsed to weighted rows: an SVM's cost grows with episodes, not answers.

An episode's answers share its feature vector. For a C-SVM, n identical rows
with the same label are the same problem as one row with ``sample_weight = n``:
their dual variables only enter through their sum, whose box [0, nC] is the
sum of the n boxes [0, C]; libsvm's per-row C is ``C * sample_weight``. The
StandardScaler's weighted mean and variance are those of the repeated rows.
So a fold's training rows become one row per (feature vector, label) with
its count as weight, and each distinct test vector is scored once; the
decision function is the same, up to libsvm's stopping tolerance (``tol``
1e-3 on the KKT gap), which both ways of writing the problem share
(docs/models.md: what holds and what does not).

Only estimators whose fit is exactly a weighted sum over rows are collapsed
(:func:`collapsible`): the exact SVC, alone or behind the scaler, and the
gamma search over it (:func:`tuned_fit`: its inner folds are made on the
answers, as ``GridSearchCV`` makes them, then each is collapsed; being
ungrouped, they hold margin ties, see docs/models.md). The Nystroem
approximation samples its basis from the rows, 1-NN breaks distance ties by
row and the forest bootstraps rows; those keep one row per answer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.stats import rankdata
from sklearn.base import clone
from sklearn.kernel_approximation import Nystroem
from sklearn.model_selection import GridSearchCV, ParameterGrid, StratifiedKFold
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import StandardScaler

from affordlake.models.answer_roc import answer_auroc
from affordlake.models.estimators import scaled_svc
from affordlake.models.fold_kernels import FoldDistances, kernel_svm


def collapsible(estimator) -> bool:
    """True when ``estimator`` fitted on weighted distinct rows equals it on the repeated rows."""
    if isinstance(estimator, GridSearchCV):  # the tuned_gamma search, as standardized_svm makes it
        return (
            collapsible(estimator.estimator)
            and isinstance(estimator.cv, StratifiedKFold)
            and estimator.scoring == "roc_auc"
            and estimator.refit is True
        )
    return scaled_svc(estimator) is not None


def weight_params(estimator, weights: np.ndarray) -> dict:
    """``fit`` keyword arguments that give every fitted step the rows' weights."""
    if isinstance(estimator, Pipeline):
        return {f"{name}__sample_weight": weights for name, _ in estimator.steps}
    return {"sample_weight": weights}


@dataclass(frozen=True)
class DistinctRows:
    """Which rows of a feature matrix are the same vector (an episode's answers, mostly)."""

    inverse: np.ndarray  # (n,) row -> index of its distinct feature vector

    @classmethod
    def of(cls, X: np.ndarray) -> DistinctRows:
        _, inverse = np.unique(np.ascontiguousarray(X), axis=0, return_inverse=True)
        return cls(inverse=inverse.reshape(-1))

    @property
    def n_distinct(self) -> int:
        return int(self.inverse.max()) + 1 if len(self.inverse) else 0

    def collapse(
        self, rows: np.ndarray, y: np.ndarray, part: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(one row of ``rows`` per distinct (part, vector, label), how many rows it stands for).

        ``y`` is indexed by row (the whole column); ``part`` (per row, e.g. the
        test fold) keeps rows of different parts apart.
        """
        rows = np.asarray(rows)
        _, codes = np.unique(np.asarray(y)[rows], return_inverse=True)
        key = self.inverse[rows].astype(np.int64) * (int(codes.max(initial=0)) + 1) + codes
        if part is not None:
            key = key + np.asarray(part)[rows].astype(np.int64) * (int(key.max(initial=0)) + 1)
        _, first, counts = np.unique(key, return_index=True, return_counts=True)
        order = np.argsort(first, kind="stable")  # the rows' own order, first answers first
        return rows[first[order]], counts[order].astype(float)

    def once(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(one row per distinct vector among ``rows``, row -> its representative's position)."""
        rows = np.asarray(rows)
        _, first, back = np.unique(self.inverse[rows], return_index=True, return_inverse=True)
        return rows[first], back.reshape(-1)


def feature_map_steps(estimator) -> list | None:
    """The steps of a Nystroem approximation (behind a StandardScaler or not, as
    ``scaled(approximate_svm(...))`` nests them): [scaler?, Nystroem, final], else None."""
    steps, current = [], estimator
    while isinstance(current, Pipeline):
        *head, (_, last) = current.steps
        steps += [step for _, step in head]
        current = last
    steps.append(current)
    rest = steps[1:] if len(steps) == 3 and isinstance(steps[0], StandardScaler) else steps
    return steps if len(rest) == 2 and isinstance(rest[0], Nystroem) else None


def mapped_rows(estimator, X: np.ndarray) -> DistinctRows | None:
    """The rows' distinct vectors when ``estimator`` maps features row by row before a fit on
    every row (the Nystroem approximation): :func:`fit_rows` maps each vector once."""
    return DistinctRows.of(X) if feature_map_steps(estimator) is not None else None


def _fit_feature_map_once(
    estimator, X: np.ndarray, y: np.ndarray, rows: np.ndarray, vectors: DistinctRows
):
    """``estimator.fit(X[rows], y[rows])`` for a Nystroem pipeline, its feature map applied once
    per distinct vector: the scaler and the Nystroem basis (sampled by row position) are fitted
    on the rows as the Pipeline fits them, and the final classifier on every row, each row's
    features those of its vector (a row's map does not depend on the other rows: the same
    bits on one BLAS thread, tested)."""
    *transformers, final = feature_map_steps(estimator)
    *scaler, nystroem = transformers
    Z = X[rows]
    for step in scaler:  # elementwise: what fit_transform gives, cheap on every row
        Z = step.fit(Z).transform(Z)
    nystroem.fit(Z)  # its basis: rows drawn by position among all the rows
    keep, back = vectors.once(rows)
    Z_keep = X[keep]
    for step in scaler:
        Z_keep = step.transform(Z_keep)
    final.fit(nystroem.transform(Z_keep)[back], np.asarray(y)[rows])
    return estimator


def fit_rows(
    estimator, X: np.ndarray, y: np.ndarray, rows: np.ndarray, distinct: DistinctRows | None
):
    """``estimator`` fitted on ``rows`` (it is changed and returned). With ``distinct``: a
    collapsible estimator on weighted distinct rows, a Nystroem pipeline on every row with
    its feature map computed once per distinct vector; without: on the rows as they are."""
    if distinct is not None and feature_map_steps(estimator) is not None:
        return _fit_feature_map_once(estimator, X, y, rows, distinct)
    if distinct is not None and isinstance(estimator, GridSearchCV):
        return tuned_fit(estimator, X, y, rows, distinct)
    keep, weights = (rows, None) if distinct is None else distinct.collapse(rows, y)
    if len(keep) == len(rows):  # nothing repeats: the rows as they are, unweighted
        return estimator.fit(X[rows], np.asarray(y)[rows])
    return estimator.fit(X[keep], np.asarray(y)[keep], **weight_params(estimator, weights))


def apply_rows(model, method: str, X: np.ndarray, rows: np.ndarray, distinct: DistinctRows | None):
    """``model.<method>`` on ``rows``; with ``distinct``, once per distinct vector, repeated."""
    if distinct is None:
        return getattr(model, method)(X[rows])
    keep, back = distinct.once(rows)
    if len(keep) == len(rows):
        return getattr(model, method)(X[rows])
    return getattr(model, method)(X[keep])[back]


def collapse_folds(
    distinct: DistinctRows, y: np.ndarray, splits: list[tuple[np.ndarray, np.ndarray]]
) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, np.ndarray]]]:
    """All rows collapsed within each test fold: (rows kept, weights, the splits on them).

    For a fit whose own cross-validation runs on ``splits`` (the calibration's
    out-of-fold scores): rows of one test fold stay apart from the others', so
    each kept row lies in one fold, and a fold's training rows collapse to what
    the fold's training rows would. Needs k-fold splits (each fold's training
    rows are all the other rows).
    """
    n = len(y)
    part = np.full(n, -1, dtype=np.int64)
    for k, (_, test) in enumerate(splits):
        part[test] = k
    for k, (train, _) in enumerate(splits):
        if (part < 0).any() or not np.array_equal(np.sort(train), np.flatnonzero(part != k)):
            raise ValueError("collapse_folds needs k-fold splits: test folds partitioning the rows")
    keep, weights = distinct.collapse(np.arange(n), y, part)
    fold = part[keep]
    return (
        keep,
        weights,
        [(np.flatnonzero(fold != k), np.flatnonzero(fold == k)) for k in range(len(splits))],
    )


@dataclass
class TunedFit:
    """What ``GridSearchCV(refit=True)`` leaves that CV reads: the chosen params, the refit."""

    best_params_: dict
    best_estimator_: object
    mean_test_score: np.ndarray  # per candidate, in ParameterGrid order

    def decision_function(self, X: np.ndarray) -> np.ndarray:
        return self.best_estimator_.decision_function(X)


def tuned_fit(
    search: GridSearchCV, X: np.ndarray, y: np.ndarray, rows: np.ndarray, distinct: DistinctRows
) -> TunedFit:
    """``search.fit(X[rows], y[rows])`` with every fit on collapsed rows.

    The inner folds are ``search.cv`` split over the answers (as GridSearchCV
    splits them, so an episode's answers may sit on both sides, as they do
    there); each inner training part is collapsed, each inner test part is
    scored per answer (AUROC over its rows), the candidate with the highest
    mean wins (ties: the first, as GridSearchCV's rank), then is refitted on
    all ``rows`` collapsed. An inner fold's scaler and squared distances are
    computed once and each gamma's fit runs on its precomputed kernel
    (``models/fold_kernels.py``).
    """
    rows = np.asarray(rows)
    y = np.asarray(y)
    inner = list(search.cv.split(np.zeros((len(rows), 1)), y[rows]))
    candidates = list(ParameterGrid(search.param_grid))
    scores = np.zeros((len(candidates), len(inner)))
    for j, (train, test) in enumerate(inner):
        kernels = _inner_kernels(search.estimator, candidates, X, rows[train], rows[test], distinct)
        for i, params in enumerate(candidates):
            if kernels is not None:  # one scaler and distance matrix per inner fold, every gamma
                svc, kernel = kernels[i]
                values = kernel.scores(svc, y, rows[train], distinct)
            else:
                model = fit_rows(
                    clone(search.estimator).set_params(**params), X, y, rows[train], distinct
                )
                values = apply_rows(model, "decision_function", X, rows[test], distinct)
            scores[i, j] = answer_auroc(y[rows[test]], values)
    means = scores.mean(axis=1)
    best = int(np.argmin(rankdata(-means, method="min")))
    refit = fit_rows(clone(search.estimator).set_params(**candidates[best]), X, y, rows, distinct)
    return TunedFit(candidates[best], refit, means)


def _inner_kernels(estimator, candidates: list[dict], X, train, test, distinct):
    """Each candidate's (SVC, precomputed kernel) on one inner fold; None when one is not an
    RBF SVC behind the same scaler as the others."""
    svms = [kernel_svm(clone(estimator).set_params(**params)) for params in candidates]
    if any(svm is None for svm in svms):
        return None
    scalers = [None if scaler is None else scaler.get_params() for scaler, _ in svms]
    if any(scaler != scalers[0] for scaler in scalers):  # one scaling for every candidate
        return None
    distances = FoldDistances.of(svms[0][0], X, train, test, distinct)
    return [(svc, distances.kernel(svc.gamma)) for _, svc in svms]
