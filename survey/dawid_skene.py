"""Dawid-Skene (1979) label aggregation by EM, compactly in numpy.

Why not a library: ``crowd-kit`` (the well-kept one) still requires
``transformers`` unconditionally (checked: crowd-kit 1.4.2, Requires-Dist
transformers, nltk, pandas, scikit-learn, tqdm); the other Dawid-Skene
packages on the index need Python >= 3.12 (judgepanel) or CmdStan and Jupyter
(crowdnalysis). The algorithm is forty lines: a class prior, one confusion
matrix per worker, alternate posterior (E) and counts (M) until stable.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class DawidSkeneResult:
    labels: dict[str, str]  # item -> most probable true label
    posteriors: dict[str, dict[str, float]]  # item -> label -> probability
    iterations: int


def dawid_skene(
    answers: Sequence[tuple[str, str, str]],
    classes: Sequence[str],
    *,
    max_iter: int = 100,
    tol: float = 1e-6,
    smoothing: float = 0.01,
) -> DawidSkeneResult:
    """Aggregate (item, worker, label) answers; ``classes`` fixes the label order (ties: first).

    Initialised with per-item vote shares (soft majority vote); ``smoothing``
    is a small Dirichlet count so a worker seen once gets no zero probability.
    """
    items = sorted({a[0] for a in answers})
    workers = sorted({a[1] for a in answers})
    k = len(classes)
    item_of = {x: i for i, x in enumerate(items)}
    worker_of = {w: i for i, w in enumerate(workers)}
    class_of = {c: i for i, c in enumerate(classes)}
    ii = np.array([item_of[a[0]] for a in answers], dtype=int)
    ww = np.array([worker_of[a[1]] for a in answers], dtype=int)
    cc = np.array([class_of[a[2]] for a in answers], dtype=int)
    n_items, n_workers = len(items), len(workers)

    post = np.zeros((n_items, k))
    np.add.at(post, (ii, cc), 1.0)
    post /= np.maximum(post.sum(axis=1, keepdims=True), 1e-12)
    iterations = 0
    while iterations < max_iter:
        iterations += 1
        prior = (post.sum(axis=0) + smoothing) / (n_items + k * smoothing)
        # conf[w, true, given]: how worker w answers when the truth is `true`.
        conf = np.full((n_workers, k, k), smoothing)
        np.add.at(conf, (ww, slice(None), cc), post[ii])
        conf /= conf.sum(axis=2, keepdims=True)
        log_post = np.tile(np.log(prior), (n_items, 1))
        np.add.at(log_post, ii, np.log(conf[ww, :, cc]))
        new = np.exp(log_post - log_post.max(axis=1, keepdims=True))
        new /= new.sum(axis=1, keepdims=True)
        done = np.abs(new - post).max() < tol
        post = new
        if done:
            break
    best = post.argmax(axis=1) if n_items else np.zeros(0, int)
    return DawidSkeneResult(
        labels={items[i]: classes[int(best[i])] for i in range(n_items)},
        posteriors={
            items[i]: {classes[j]: float(post[i, j]) for j in range(k)} for i in range(n_items)
        },
        iterations=iterations,
    )
