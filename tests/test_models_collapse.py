"""Answers collapsed to weighted rows: the same SVM as the repeated rows, real sklearn fits."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from models_helpers import rule_lake
from sklearn.base import clone
from sklearn.linear_model import RidgeClassifier
from sklearn.model_selection import GridSearchCV
from sklearn.neighbors import KNeighborsClassifier

from affordlake.models.collapse import DistinctRows, collapsible, fit_rows
from affordlake.models.estimators import (
    PAPER_PROTOCOL,
    PRIMARY_PROTOCOL,
    SVMParams,
    approximate_svm,
    canonical_model,
    exact_svm,
    fit_calibrated,
    protocol_svm,
    scaled,
    standardized_svm,
)
from affordlake.models.features import load_training
from affordlake.models.train import TrainParams, collapses, train
from affordlake.models.validation import canonical_accuracy, label_cv, make_splits, permutation_p

# libsvm stops within ``tol`` of the optimum; tight, the two ways of writing the
# problem must agree to the digits metrics.json keeps
TIGHT = SVMParams(tol=1e-9)


@pytest.fixture(scope="module")
def split_data(tmp_path_factory):
    """80 episodes, 4 answers each that disagree: (episode, label) rows carry weights 1-4."""
    lake = rule_lake(tmp_path_factory.mktemp("collapse") / "lake", "split", 80, 4, seed=3)
    return load_training(lake.root)


def test_collapsing_keeps_one_row_per_vector_and_label_with_its_count(split_data):
    X, y = split_data.X("effects"), split_data.y("push")
    distinct = DistinctRows.of(X)
    assert distinct.n_distinct == 80  # one vector per episode
    rows = np.arange(split_data.n_rows)
    keep, weights = distinct.collapse(rows, y)
    assert weights.sum() == split_data.n_rows and 80 < len(keep) < split_data.n_rows
    assert np.all(np.diff(keep) > 0)  # the rows' own order
    for k, w in zip(keep, weights, strict=True):
        same = (distinct.inverse == distinct.inverse[k]) & (y == y[k])
        assert same.sum() == w


def test_weighted_rows_give_the_decision_values_of_repeated_rows(split_data):
    X, y = split_data.X("combined"), split_data.y("push")
    distinct = DistinctRows.of(X)
    train = np.arange(0, split_data.n_rows, 1)[split_data.episode_ids < "ep0060"]
    for base in (exact_svm(TIGHT), scaled(exact_svm(TIGHT), "standard")):
        repeated = clone(base).fit(X[train], y[train])
        weighted = fit_rows(clone(base), X, y, train, distinct)
        svc = weighted[-1] if hasattr(weighted, "steps") else weighted
        assert svc.shape_fit_[0] < len(train)  # it did train on fewer rows
        np.testing.assert_allclose(
            weighted.decision_function(X), repeated.decision_function(X), atol=1e-6
        )
    # at libsvm's default tolerance both stop near the same optimum, not on it
    default = scaled(exact_svm(SVMParams()), "standard")
    a = clone(default).fit(X[train], y[train]).decision_function(X)
    b = fit_rows(clone(default), X, y, train, distinct).decision_function(X)
    assert np.abs(a - b).max() < 1e-2


def test_cross_validation_scores_and_auroc_are_those_of_the_repeated_rows(split_data):
    X, y = split_data.X("effects"), split_data.y("push")
    splits = make_splits(y, split_data.episode_ids, 4, 0)
    estimator = protocol_svm(PRIMARY_PROTOCOL, TIGHT, split_data.n_rows, 0)
    old = label_cv(estimator, X, y, splits, collapse=False)
    new = label_cv(estimator, X, y, splits)
    assert new.estimators[0][-1].shape_fit_[0] < len(splits[0][0])
    np.testing.assert_allclose(new.scores, old.scores, atol=1e-6)
    assert abs(new.auroc - old.auroc) < 1e-9 and new.auroc > 0.6
    np.testing.assert_allclose(new.fold_auroc, old.fold_auroc, atol=1e-9)


def test_ungrouped_folds_give_the_same_scores_but_not_the_same_ties(split_data):
    """The paper's folds: a test answer's episode is in training, its score sits on the margin.

    The decision values agree; their order among values that are +-1 in
    theory is the solver's rounding, so the AUROC is not reproducible and
    ``train`` keeps one row per answer for these folds.
    """
    X, y = split_data.X("effects"), split_data.y("push")
    splits = make_splits(y, split_data.episode_ids, 4, 0, grouped=False)
    estimator = protocol_svm(PRIMARY_PROTOCOL, TIGHT, split_data.n_rows, 0)
    old = label_cv(estimator, X, y, splits, collapse=False)
    new = label_cv(estimator, X, y, splits)
    np.testing.assert_allclose(new.scores, old.scores, atol=1e-6)
    on_margin = np.isclose(np.abs(old.scores), 1.0, atol=1e-6)
    assert on_margin.mean() > 0.3
    assert not collapses(TrainParams(), PAPER_PROTOCOL) and collapses(
        TrainParams(), PRIMARY_PROTOCOL
    )


def test_a_folds_precomputed_kernel_gives_the_rbf_svms_decision_values(split_data):
    """What every permutation reuses: one scaler and kernel per fold, any labels on them."""
    from affordlake.models.fold_kernels import FoldKernel, kernel_svm

    X, y = split_data.X("combined"), split_data.y("push")
    distinct = DistinctRows.of(X)
    rng = np.random.default_rng(0)
    for base in (exact_svm(TIGHT), scaled(exact_svm(TIGHT), "standard")):
        _, svc = kernel_svm(base)
        for rows, test in make_splits(y, split_data.episode_ids, 4, 0):
            kernel = FoldKernel.of(base, X, rows, test, distinct)
            for labels in (y, y[rng.permutation(len(y))]):
                rbf = fit_rows(clone(base), X, labels, rows, distinct).decision_function(X[test])
                precomputed = kernel.scores(svc, labels, rows, distinct)
                np.testing.assert_allclose(precomputed, rbf, atol=1e-6)
    assert kernel_svm(approximate_svm(TIGHT, 0)) is None  # Nystroem: fitted as it is


def test_each_labels_folds_are_made_once_per_fold_kind(split_data):
    """evaluate's folds: one label's, per fold kind, are the folds make_splits makes (grouped
    ones keep each episode in one fold), and other labels or kinds get their own."""
    from affordlake.models.train import TrainParams, label_folds

    params = TrainParams()
    groups = split_data.episode_ids
    folds = label_folds(split_data, ["push", "tip"], params)
    assert set(folds) == {("push", True), ("push", False), ("tip", True), ("tip", False)}
    for (label, grouped), splits in folds.items():
        fresh = make_splits(split_data.y(label), groups, params.n_splits, params.seed, grouped)
        assert all(np.array_equal(a[1], b[1]) for a, b in zip(splits, fresh, strict=True))
    for rows, test in folds["push", True]:
        assert not set(groups[rows]) & set(groups[test])
    ungrouped = folds["push", False]
    assert any(set(groups[rows]) & set(groups[test]) for rows, test in ungrouped)


def test_libsvm_called_directly_gives_svcs_decision_values_bit_for_bit():
    """precomputed_svc_scores skips SVC's checks, not its arithmetic: the same numbers exactly
    (fails if a scikit-learn release changes how SVC calls libsvm)."""
    from sklearn.svm import SVC

    from affordlake.models.fold_kernels import precomputed_svc_scores

    rng = np.random.default_rng(3)
    V = rng.normal(size=(80, 5))
    kernel = np.exp(-0.5 * ((V[:, None] - V[None]) ** 2).sum(-1))
    labels = (V[:, 0] + rng.normal(size=80) > 0).astype(float)
    weights = rng.integers(1, 6, 80).astype(float)
    train, test = np.arange(60), np.arange(60, 80)
    K, K_test = kernel[np.ix_(train, train)], kernel[np.ix_(test, train)]
    for svc in (SVC(kernel="rbf", gamma=0.5), SVC(kernel="rbf", gamma=0.5, C=3.0, tol=1e-5)):
        model = clone(svc).set_params(kernel="precomputed")
        expected = model.fit(K, labels[train], sample_weight=weights[train]).decision_function(
            K_test
        )
        fast = precomputed_svc_scores(svc, K, labels[train], weights[train], K_test)
        assert np.array_equal(fast, expected)
        assert len(np.unique(np.sign(fast))) == 2  # a real fit, not a constant


@pytest.mark.slow
def test_the_permutation_p_value_is_sklearns_on_the_same_permutations(split_data):
    X, y = split_data.X("effects"), split_data.y("push")
    splits = make_splits(y, split_data.episode_ids, 4, 0)
    estimator = protocol_svm(PRIMARY_PROTOCOL, TIGHT, split_data.n_rows, 0)
    # a weak signal (0.8/0.2 answers): p lands inside the range, not at its floor
    noisy = y.copy()
    noisy[::3] = 1 - noisy[::3]
    for labels in (y, noisy):
        old = permutation_p(estimator, X, labels, splits, 19, 5, collapse=False)
        assert permutation_p(estimator, X, labels, splits, 19, 5) == old
    assert permutation_p(estimator, X, y, splits, 19, 5) == 0.05


def test_canonical_svm_accuracy_is_that_of_the_repeated_rows(split_data):
    X, y = split_data.X("effects"), split_data.canonical.astype(str)
    splits = make_splits(y, split_data.episode_ids, 4, 0)
    model = canonical_model("svm", TIGHT, 0, len(y), "standard")
    assert canonical_accuracy(model, X, y, splits) == canonical_accuracy(
        model, X, y, splits, collapse=False
    )


def test_calibrated_probabilities_are_those_of_the_repeated_rows(split_data):
    X, y = split_data.X("effects"), split_data.y("push")
    splits = make_splits(y, split_data.episode_ids, 4, 0)
    base = protocol_svm(PRIMARY_PROTOCOL, TIGHT, split_data.n_rows, 0)
    old = fit_calibrated(base, X, y, splits, collapse=False)
    new = fit_calibrated(base, X, y, splits)
    assert new.calibrated_classifiers_[0].estimator[-1].shape_fit_[0] < len(y)
    np.testing.assert_allclose(new.predict_proba(X), old.predict_proba(X), atol=1e-6)
    a, b = (m.calibrated_classifiers_[0].calibrators[0] for m in (old, new))
    assert abs(a.a_ - b.a_) < 1e-5 and abs(a.b_ - b.b_) < 1e-5


def test_what_does_not_collapse_keeps_one_row_per_answer(split_data):
    """Nystroem samples rows, 1-NN breaks ties by row, the forest bootstraps rows."""
    params = SVMParams()
    assert collapsible(exact_svm(params)) and collapsible(scaled(exact_svm(params), "standard"))
    for estimator in (
        approximate_svm(params, 0),
        scaled(approximate_svm(params, 0), "standard"),
        KNeighborsClassifier(1),
        canonical_model("random_forest", params, 0),
    ):
        assert not collapsible(estimator)
    X, y = split_data.X("effects"), split_data.y("push")
    splits = make_splits(y, split_data.episode_ids, 4, 0)
    nystroem = approximate_svm(params, 0)
    assert np.array_equal(
        label_cv(nystroem, X, y, splits).scores, label_cv(nystroem, X, y, splits, False).scores
    )


def test_nystroem_maps_each_vector_once_and_fits_every_row(split_data):
    """The approximation stays on one row per answer (its basis sampled among them, its
    classifier fitted on each); only its feature map is computed once per distinct vector.
    A row's map is the same arithmetic whatever rows come with it, but BLAS may block a
    batch differently, and the map (the basis kernel to the power -1/2) amplifies that: the
    values agree to 1e-10 here, not always to the bit."""
    from threadpoolctl import threadpool_limits

    from affordlake.models.collapse import apply_rows, mapped_rows

    X, y = split_data.X("combined"), split_data.y("push")
    params = SVMParams()
    assert mapped_rows(exact_svm(params), X) is None
    for grouped in (True, False):
        splits = make_splits(y, split_data.episode_ids, 4, 0, grouped)
        for base in (approximate_svm(params, 0), scaled(approximate_svm(params, 0), "standard")):
            vectors = mapped_rows(base, X)
            assert vectors is not None and vectors.n_distinct == 80
            with threadpool_limits(1):
                for rows, test in splits:
                    plain = clone(base).fit(X[rows], y[rows])
                    mapped = fit_rows(clone(base), X, y, rows, vectors)
                    np.testing.assert_allclose(
                        mapped.decision_function(X), plain.decision_function(X), rtol=0, atol=1e-8
                    )
                    np.testing.assert_allclose(
                        apply_rows(mapped, "decision_function", X, test, vectors),
                        plain.decision_function(X[test]),
                        rtol=0,
                        atol=1e-8,
                    )
    canonical_y = split_data.canonical.astype(str)
    splits = make_splits(canonical_y, split_data.episode_ids, 4, 0, False)
    svm = canonical_model("svm", params, 0, n_rows=10**6, scaling="standard")
    assert mapped_rows(svm, X) is not None
    with threadpool_limits(1):
        for rows, _ in splits:
            plain = clone(svm).fit(X[rows], canonical_y[rows])
            mapped = fit_rows(clone(svm), X, canonical_y, rows, mapped_rows(svm, X))
            assert np.array_equal(mapped.predict(X), plain.predict(X))


def test_the_gamma_search_on_collapsed_rows_chooses_as_gridsearchcv(split_data):
    """The same inner folds and chosen gammas; inner AUROCs only up to the margin ties.

    The inner folds are ungrouped (over answers), so they hold the ties of
    ``test_ungrouped_folds_...``: an inner mean AUROC may move by ~1e-3 and,
    where two gammas are that close, the choice could flip (not here).
    """
    X, y = split_data.X("effects"), split_data.y("push")
    splits = make_splits(y, split_data.episode_ids, 4, 0)
    search = standardized_svm(TIGHT, 0)
    assert collapsible(search)
    old = label_cv(search, X, y, splits, collapse=False)
    new = label_cv(search, X, y, splits)
    assert isinstance(old.estimators[0], GridSearchCV)
    for a, b in zip(old.estimators, new.estimators, strict=True):
        assert a.best_params_ == b.best_params_
        np.testing.assert_allclose(b.mean_test_score, a.cv_results_["mean_test_score"], atol=5e-3)
        assert b.best_estimator_[-1].shape_fit_[0] < a.best_estimator_[-1].shape_fit_[0]
    np.testing.assert_allclose(new.scores, old.scores, atol=1e-6)
    assert abs(new.auroc - old.auroc) < 1e-9


def test_with_one_answer_per_episode_nothing_changes_bit_for_bit(tmp_path):
    data = load_training(rule_lake(tmp_path / "lake", "threshold", 60, 1).root)
    X, y = data.X("effects"), data.y("push")
    splits = make_splits(y, data.episode_ids, 4, 0)
    estimator = protocol_svm(PRIMARY_PROTOCOL, SVMParams(), data.n_rows, 0)
    assert np.array_equal(
        label_cv(estimator, X, y, splits).scores, label_cv(estimator, X, y, splits, False).scores
    )


def _aurocs(block: dict) -> dict[str, float]:
    return {
        f"{name}/{label}": entry["auroc"]
        for name in ("actions", "effects", "combined")
        for label, entry in block["valid_labels"][name]["per_label"].items()
    }


@pytest.mark.slow  # two trainings with every protocol (~40 s on 2 cores)
def test_train_metrics_are_unchanged_where_the_problem_is_the_same(tmp_path):
    lake = rule_lake(tmp_path / "lake", "split", 60, 4, seed=3).root
    params = TrainParams(labels=2, n_permutations=9, bootstrap=50, svm=TIGHT)
    old = train(lake, tmp_path / "old", replace(params, collapse=False))
    new = train(lake, tmp_path / "new", params)
    assert new.info["params"]["collapse"] and not old.info["params"]["collapse"]
    a, b = old.metrics, new.metrics
    for x, y in [(a, b), (a["variants"]["raw_units"], b["variants"]["raw_units"])]:
        old_auroc, new_auroc = _aurocs(x), _aurocs(y)  # grouped folds: collapsed, the same
        assert old_auroc.keys() == new_auroc.keys()
        for key, value in old_auroc.items():
            assert abs(new_auroc[key] - value) <= 1e-6, key
    tuned = [
        v["valid_labels"] for v in (a["variants"]["tuned_gamma"], b["variants"]["tuned_gamma"])
    ]
    same_gammas = 0
    for name in ("actions", "effects", "combined"):  # the same gammas: the same AUROC
        for label, entry in tuned[0][name]["per_label"].items():
            other = tuned[1][name]["per_label"][label]
            if other["gamma_per_fold"] == entry["gamma_per_fold"]:
                same_gammas += 1
                assert abs(other["auroc"] - entry["auroc"]) <= 1e-6
    assert same_gammas >= 4  # of 6
    # the episode-level test fits one row per (episode, label) either way: the same p
    for name in ("actions", "effects", "combined"):
        for label, entry in a["valid_labels"][name]["per_label"].items():
            assert b["valid_labels"][name]["per_label"][label]["p_value"] == entry["p_value"]
    assert a["canonical"] == b["canonical"]
    assert a["paper_protocol"] == b["paper_protocol"]  # ungrouped: the old rows, bit for bit


def test_the_nystroem_switch_counts_the_rows_the_exact_svm_would_fit(split_data):
    """80 episodes x 4 answers: 320 answers, at most 160 collapsed rows per label."""
    from sklearn.svm import SVC

    from affordlake.models.train import fit_final, svm_rows, top_canonical, top_labels

    assert svm_rows(split_data.episode_ids, collapse=False) == 320
    assert svm_rows(split_data.episode_ids, collapse=True) == 160
    assert svm_rows(split_data.episode_ids, collapse=True, n_classes=5) == 320  # capped by answers
    params = TrainParams(labels=1, svm=replace(SVMParams(), nystroem_above=200))
    labels, canonical = top_labels(split_data, 1, 4), top_canonical(split_data, 2, 4)
    for collapse, exact in [(True, True), (False, False)]:
        valid, _ = fit_final(split_data, labels, canonical, replace(params, collapse=collapse))
        final = valid["effects"][labels[0]].estimator.steps[-1][1]  # behind the scaler
        assert isinstance(final, SVC) == exact
        assert exact or isinstance(final.steps[-1][1], RidgeClassifier)  # Nystroem + ridge
