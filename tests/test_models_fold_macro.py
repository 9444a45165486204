"""Fig. 9's per-fold macro-average curves (the paper's "k-fold macro-average"), by hand.

A scorer whose decision value is the first feature, on folds given explicitly,
so every fold's ROC and AUROC can be worked out on paper.
"""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import BaseEstimator, ClassifierMixin

from affordlake.models.validation import MACRO_GRID, fold_macro_roc, label_cv, macro_roc


class FirstFeature(ClassifierMixin, BaseEstimator):
    """Scores a row by its first feature; fitting learns nothing."""

    def fit(self, X, y):
        self.classes_ = np.unique(y)
        return self

    def decision_function(self, X):
        return np.asarray(X, float)[:, 0]


SCORES = np.array([0.1, 0.9, 0.8, 0.2, 0.1, 0.9, 0.2, 0.8])
X = SCORES[:, None]
SPLITS = [(np.arange(4, 8), np.arange(0, 4)), (np.arange(0, 4), np.arange(4, 8))]
# fold 1 (rows 0-3) / fold 2 (rows 4-7), worked by hand:
#   touch: AUROC 3/4 and 1; TPR at FPR 0.25: 0.5 and 1
#   push:  AUROC 0 and 1/2; TPR at FPR 0.25: 0 and 0.5
Y = {
    "touch": np.array([0, 1, 0, 1, 0, 1, 0, 1]),
    "push": np.array([1, 0, 0, 1, 1, 1, 0, 0]),
}
QUARTER = int(np.flatnonzero(np.isclose(MACRO_GRID, 0.25))[0])


def _results(y: dict[str, np.ndarray]) -> dict:
    return {label: label_cv(FirstFeature(), X, v, SPLITS, collapse=False) for label, v in y.items()}


def test_each_fold_s_auroc_and_curve_are_the_hand_computed_ones():
    results = _results(Y)
    assert results["touch"].fold_auroc == pytest.approx([0.75, 1.0])
    assert results["push"].fold_auroc == pytest.approx([0.0, 0.5])
    assert results["touch"].fold_tpr[:, QUARTER] == pytest.approx([0.5, 1.0])
    assert results["push"].fold_tpr[:, QUARTER] == pytest.approx([0.0, 0.5])


def test_the_per_fold_macro_is_the_mean_over_labels_within_each_fold_then_over_folds():
    folds = fold_macro_roc(_results(Y))
    # fold macro AUROCs: (3/4 + 0) / 2 and (1 + 1/2) / 2
    assert folds["fold_auroc"] == pytest.approx([0.375, 0.75])
    assert folds["auroc"] == pytest.approx(0.5625)
    assert folds["auroc_sd"] == pytest.approx(0.375 / np.sqrt(2), abs=1e-6)
    # the curve at FPR 0.25: folds (0.5 + 0) / 2 and (1 + 0.5) / 2, mean 0.5, sd 0.5 / sqrt 2
    assert folds["tpr"][QUARTER] == pytest.approx(0.5)
    assert folds["tpr_sd"][QUARTER] == pytest.approx(0.5 / np.sqrt(2), abs=1e-6)
    assert folds["fpr"] == pytest.approx(list(MACRO_GRID))
    assert folds["tpr"][0] == 0.0 and folds["tpr"][-1] == pytest.approx(1.0)


def test_macro_roc_carries_the_per_fold_block_beside_the_pooled_one():
    results = _results(Y)
    block = macro_roc(results)
    assert block["fold_macro"] == fold_macro_roc(results)
    # pooled over the 8 rows (ties count a half): touch 14/16, push 4/16
    assert (results["touch"].auroc, results["push"].auroc) == pytest.approx((0.875, 0.25))
    assert block["macro_auroc"] == pytest.approx(0.5625)


def test_a_perfect_classifier_scores_one_in_every_fold():
    perfect = {"touch": (SCORES > 0.5).astype(int), "push": (SCORES > 0.15).astype(int)}
    folds = fold_macro_roc(_results(perfect))
    assert folds["fold_auroc"] == [1.0, 1.0]
    assert (folds["auroc"], folds["auroc_sd"]) == (1.0, 0.0)
    assert folds["tpr"][1:] == [1.0] * (len(MACRO_GRID) - 1)
    assert folds["tpr_sd"] == [0.0] * len(MACRO_GRID)


def test_a_fold_with_one_class_of_a_label_leaves_that_label_out_of_the_fold():
    y = dict(Y, tip=np.array([0, 0, 0, 0, 0, 1, 0, 1]))  # fold 1 has no tip
    results = _results(y)
    assert np.isnan(results["tip"].fold_auroc[0]) and np.isnan(results["tip"].fold_tpr[0]).all()
    folds = fold_macro_roc(results)
    tip_fold2 = results["tip"].fold_auroc[1]
    assert folds["fold_auroc"] == pytest.approx([0.375, (1.0 + 0.5 + tip_fold2) / 3])
