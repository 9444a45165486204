"""The episode bootstrap behind metrics.json's intervals, against a plain scikit-learn loop.

For 1,000 resamples of episodes, one label's AUROC per resample, three ways
on the same resamples and scores:

- baseline: per resample, repeat each row by its weight and call
  ``roc_auc_score`` (what a reader would write first);
- ``weighted_auroc`` on all resamples' weights at once (one (1000, n) matrix);
- ``EpisodeBootstrap.auroc``: the same arithmetic 100 resamples at a time
  (what ``train`` runs).

Prints seconds (best of 3), ratios against the baseline, the peak memory
numpy allocates for each (tracemalloc), and whether the three agree. Sizes:
the demo lake (90 episodes, ~5 answers each) and ``bench_train``'s 20,000
answers on 1,800 episodes.

    .venv/bin/python benchmarks/bench_bootstrap.py
"""

from __future__ import annotations

import sys
import tracemalloc
from pathlib import Path

import numpy as np
from sklearn.metrics import roc_auc_score

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_queries import best  # noqa: E402

from affordlake.models.validation import EpisodeBootstrap, weighted_auroc  # noqa: E402

RESAMPLES = 1000


def rows(n_episodes: int, answers: int, seed: int = 0):
    """Labels per answer, one out-of-fold score per episode (grouped folds), episode ids."""
    rng = np.random.default_rng(seed)
    score = rng.normal(size=n_episodes)
    groups = np.repeat(np.arange(n_episodes), answers)
    y = (rng.random(len(groups)) < 1 / (1 + np.exp(-2 * score[groups]))).astype(int)
    return y, np.round(score[groups], 3), groups  # rounded: ties, as SVM scores have


def sklearn_loop(y, scores, weights) -> np.ndarray:
    out = np.empty(len(weights))
    for i, w in enumerate(weights.astype(int)):
        yy = np.repeat(y, w)
        out[i] = roc_auc_score(yy, np.repeat(scores, w)) if 0 < yy.sum() < len(yy) else np.nan
    return out


def peak_mb(fn) -> float:
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 1e6


def measure(y: np.ndarray, scores: np.ndarray, boot: EpisodeBootstrap) -> bool:
    """Print the three ways' times, ratios and peaks; whether they agree."""
    weights = boot.row_weights()
    runs = {
        "sklearn loop (baseline)": lambda: sklearn_loop(y, scores, weights),
        "weighted_auroc, all at once": lambda: weighted_auroc(y, scores, weights),
        "EpisodeBootstrap.auroc (chunks of 100)": lambda: boot.auroc(y, scores),
    }
    results = {name: fn() for name, fn in runs.items()}
    base = results["sklearn loop (baseline)"]
    agree = all(np.allclose(r, base, equal_nan=True) for r in results.values())
    t_base = best(runs["sklearn loop (baseline)"], 3)
    for name, fn in runs.items():
        t = t_base if name.startswith("sklearn") else best(fn, 3)
        print(f"  {name:40s} {t:8.3f} s  {t_base / t:6.1f}x baseline  peak {peak_mb(fn):7.1f} MB")
    print(f"  the three agree: {agree}")
    return agree


def main() -> int:
    ok = True
    for n_episodes, answers in ((90, 5), (1_800, 11)):
        y, scores, groups = rows(n_episodes, answers)
        print(f"{len(y):,} answers on {n_episodes:,} episodes, {RESAMPLES} resamples:")
        ok &= measure(y, scores, EpisodeBootstrap.draw(groups, RESAMPLES, seed=0))
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
