"""One RBF kernel per fold, shared by every fit of a permutation test.

A permutation moves the labels, not the features: a fold's scaler (fitted on
the fold's training rows whatever their labels) and the RBF kernel among its
distinct training vectors are the same for every permutation. So both are
computed once per fold, and each permuted fit is an SVC on the precomputed
kernel of its collapsed rows: the problem the RBF SVC solves on the same
rows, with kernel values equal to rounding (1e-16), at about half the cost
per fit (``benchmarks/bench_train.py`` measures `train` with it).

Each of those fits calls libsvm as ``SVC.fit`` and ``SVC.decision_function``
call it (:func:`precomputed_svc_scores`), without their per-call input checks
and parameter validation: about 2 ms a fit, most of a small lake's fit and a
fixed cost the permutations pay thousands of times.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from sklearn.base import clone
from sklearn.metrics import roc_auc_score
from sklearn.metrics.pairwise import euclidean_distances
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from affordlake.models.estimators import scaled_svc

if TYPE_CHECKING:  # collapse.py imports this module
    from affordlake.models.collapse import DistinctRows

try:  # libsvm as SVC calls it; the same fit and decision values, bit for bit (tested)
    from sklearn.svm import _libsvm
except ImportError:  # a scikit-learn that moved it: SVC's own fit and decision_function
    _libsvm = None


def kernel_svm(estimator) -> tuple[StandardScaler | None, SVC] | None:
    """(the scaler or None, the RBF SVC) when ``estimator`` is one, alone or behind a scaler."""
    found = scaled_svc(estimator)
    if found is None or found[1].kernel != "rbf" or not isinstance(found[1].gamma, float):
        return None
    return found


@dataclass(frozen=True)
class FoldDistances:
    """A fold's squared distances (scaled as its scaler would): among its distinct training
    vectors, and from its distinct test vectors to them; each gamma's kernel is one exp."""

    train_vectors: np.ndarray  # (m,) distinct-vector ids of the training rows, ascending
    train: np.ndarray  # (m, m)
    test: np.ndarray  # (t, m), one row per distinct test vector
    test_back: np.ndarray  # (test rows,) test row -> its row of ``test``

    @classmethod
    def of(
        cls,
        scaler: StandardScaler | None,
        X: np.ndarray,
        train: np.ndarray,
        test: np.ndarray,
        distinct: DistinctRows,
    ) -> FoldDistances:
        train_rows, _ = distinct.once(train)
        test_rows, test_back = distinct.once(test)
        Z_train, Z_test = X[train_rows], X[test_rows]
        if scaler is not None:  # what a fit on these rows, collapsed, gives
            scaler = clone(scaler).fit(X[train])
            Z_train, Z_test = scaler.transform(Z_train), scaler.transform(Z_test)
        return cls(
            train_vectors=distinct.inverse[train_rows],
            train=euclidean_distances(Z_train, squared=True),
            test=euclidean_distances(Z_test, Z_train, squared=True),
            test_back=test_back,
        )

    def kernel(self, gamma: float) -> FoldKernel:
        """The RBF kernel exp(-gamma d^2), as ``rbf_kernel`` computes it."""
        return FoldKernel(self.train_vectors, np.exp(-gamma * self.train),
                          np.exp(-gamma * self.test), self.test_back)  # fmt: skip


@dataclass(frozen=True)
class FoldKernel:
    """A fold's kernels: among its distinct training vectors, and from its test vectors to them."""

    train_vectors: np.ndarray  # (m,) distinct-vector ids of the training rows, ascending
    train: np.ndarray  # (m, m)
    test: np.ndarray  # (t, m)
    test_back: np.ndarray  # (test rows,) test row -> its row of ``test``

    @classmethod
    def of(
        cls,
        estimator,
        X: np.ndarray,
        train: np.ndarray,
        test: np.ndarray,
        distinct: DistinctRows,
    ) -> FoldKernel:
        scaler, svc = kernel_svm(estimator)
        return FoldDistances.of(scaler, X, train, test, distinct).kernel(svc.gamma)

    def scores(
        self, svc: SVC, y: np.ndarray, train: np.ndarray, distinct: DistinctRows
    ) -> np.ndarray:
        """Decision values of the fold's test rows, the SVC fitted on its collapsed training rows."""
        keep, weights = distinct.collapse(train, y)
        at = np.searchsorted(self.train_vectors, distinct.inverse[keep])
        scores = precomputed_svc_scores(
            svc,
            self.train.take(at, axis=0).take(at, axis=1),
            np.asarray(y)[keep],
            weights,
            self.test.take(at, axis=1),
        )
        return scores[self.test_back]


def precomputed_svc_scores(
    svc: SVC, kernel: np.ndarray, y: np.ndarray, weights: np.ndarray, kernel_test: np.ndarray
) -> np.ndarray:
    """``clone(svc).set_params(kernel="precomputed").fit(kernel, y, sample_weight=weights)
    .decision_function(kernel_test)``, the same numbers, without the per-call checks.

    ``kernel`` (n, n) and ``kernel_test`` (t, n) are finite float64 C arrays (the
    callers build them so); ``y`` holds two classes. A class-weighted SVC, or a
    scikit-learn without ``_libsvm``, goes through SVC itself.
    """
    classes, y_index = np.unique(y, return_inverse=True)
    if _libsvm is None or svc.class_weight is not None or len(classes) != 2:
        model = clone(svc).set_params(kernel="precomputed")
        return model.fit(kernel, y, sample_weight=weights).decision_function(kernel_test)
    common = dict(kernel="precomputed", degree=svc.degree, gamma=0.0, coef0=svc.coef0,
                  cache_size=svc.cache_size)  # fmt: skip
    _libsvm.set_verbosity_wrap(int(svc.verbose))  # global in libsvm: SVC sets it per fit too
    support, vectors, n_support, dual_coef, intercept, prob_a, prob_b, status, _ = _libsvm.fit(
        np.ascontiguousarray(kernel, dtype=np.float64),
        y_index.reshape(-1).astype(np.float64),
        svm_type=0,  # c_svc
        tol=svc.tol,
        C=svc.C,
        nu=svc.nu,
        epsilon=svc.epsilon,
        class_weight=np.ones(2),  # compute_class_weight(None): SVC's class_weight_
        sample_weight=np.asarray(weights, dtype=np.float64),
        shrinking=int(svc.shrinking),
        probability=0,
        max_iter=svc.max_iter,
        random_seed=0,  # used by libsvm for probability estimates only
        **common,
    )
    if status != 0:  # max_iter reached: what SVC would warn about; let it
        model = clone(svc).set_params(kernel="precomputed")
        return model.fit(kernel, y, sample_weight=weights).decision_function(kernel_test)
    values = _libsvm.decision_function(
        np.ascontiguousarray(kernel_test, dtype=np.float64),
        support, vectors, n_support, dual_coef, intercept, prob_a, prob_b,
        svm_type=0, **common,
    )  # fmt: skip
    return -values.ravel()  # SVC flips a binary problem's sign (classes_[1] positive)


def fold_mean_aurocs(
    estimator,
    X: np.ndarray,
    labelings: list[np.ndarray],
    splits: list[tuple[np.ndarray, np.ndarray]],
    distinct: DistinctRows,
) -> np.ndarray:
    """Per labeling of the rows, the mean over folds of the test fold's AUROC."""
    from sklearn import config_context

    _, svc = kernel_svm(estimator)
    # euclidean_distances refuses NaN and infinity in the (scaled) features, so the
    # kernels are finite: the fits below skip that check (a tenth of their time)
    kernels = [FoldKernel.of(estimator, X, train, test, distinct) for train, test in splits]
    with config_context(assume_finite=True):
        return np.array(
            [
                np.mean(
                    [
                        roc_auc_score(y[test], kernel.scores(svc, y, train, distinct))
                        for kernel, (train, test) in zip(kernels, splits, strict=True)
                    ]
                )
                for y in labelings
            ]
        )
