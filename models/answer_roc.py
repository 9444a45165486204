"""ROC curves and AUROCs over answers, computed from one count per distinct score.

An episode's answers share their feature vector, hence their scores, so a
curve over 20,000 answers on 540 episodes has at most a few thousand distinct
points. sklearn's ``roc_curve`` checks and stably sorts every answer (and
``roc_auc_score`` adds its own checks): at 20,000 answers that was a tenth of
`train`. Counting each label per distinct score gives the same numbers, bit
for bit (``tests/test_answer_roc.py``): the counts are whole numbers, so every
cumulative sum is exact, and the curve's points, the dropped collinear ones,
the rates and the trapezoids are sklearn's.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import trapezoid  # what sklearn's auc integrates with
from sklearn.metrics import roc_auc_score, roc_curve


def answer_roc(y: np.ndarray, scores: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``roc_curve(y, scores)`` for 0/1 labels, the same (fpr, tpr, thresholds), bit for bit,
    from the counts of each label per distinct score.

    An episode's answers share their scores, so a curve over answers has one
    point per distinct score: counting them (one sort of the scores) instead of
    ``roc_curve``'s checks and its stable sort of every answer keeps its cost
    near the episodes'. The counts are whole numbers, so the cumulative sums,
    the dropped collinear points and the rates are sklearn's exactly (tested).
    Anything else (non-finite scores, labels not 0/1) goes to ``roc_curve``.
    """
    y, scores = np.asarray(y).reshape(-1), np.asarray(scores, dtype=float).reshape(-1)
    positive = y == 1
    if len(y) == 0 or not np.isfinite(scores).all() or not (positive | (y == 0)).all():
        return roc_curve(y, scores)
    values, inverse = np.unique(scores, return_inverse=True)
    inverse = inverse.reshape(-1)
    pos = np.bincount(inverse, weights=positive, minlength=len(values))[::-1]
    neg = np.bincount(inverse, minlength=len(values))[::-1] - pos
    tps, fps, thresholds = np.cumsum(pos), np.cumsum(neg), values[::-1]
    if len(fps) > 2:  # roc_curve's drop_intermediate: keep the corners
        keep = np.flatnonzero(np.r_[True, np.logical_or(np.diff(fps, 2), np.diff(tps, 2)), True])
        tps, fps, thresholds = tps[keep], fps[keep], thresholds[keep]
    tps, fps, thresholds = np.r_[0.0, tps], np.r_[0.0, fps], np.r_[np.inf, thresholds]
    if fps[-1] <= 0 or tps[-1] <= 0:  # one class: roc_curve's warning and NaN rates
        return roc_curve(y, scores)
    return fps / fps[-1], tps / tps[-1], thresholds


def curve_auc(fpr: np.ndarray, tpr: np.ndarray) -> float:
    """The area under :func:`answer_roc`'s curve as ``roc_auc_score`` computes it (trapezoids)."""
    return float(trapezoid(tpr, fpr))


def answer_auroc(y: np.ndarray, scores: np.ndarray) -> float:
    """``roc_auc_score(y, scores)`` for 0/1 labels, bit for bit (:func:`answer_roc`)."""
    y = np.asarray(y)
    if not ((y == 1).any() and (y == 0).any()):
        return float(roc_auc_score(y, scores))  # one class: its warning (and NaN)
    fpr, tpr, _ = answer_roc(y, scores)
    return curve_auc(fpr, tpr)
