"""Training at scale: the exact RBF SVM against its Nystroem approximation, and `train` on the demo lake.

Part 1, on the first ``--responses`` rows (default 20,000) of a labelled
lake's ``training_set``: for the top ``--labels`` valid labels, 4-fold CV
grouped by episode on the combined features, the exact SVC (gamma = 2, C = 1)
and ``Nystroem`` (300 components) + linear SVM fitted on the same folds.
Prints each one's out-of-fold AUROC and total fit time, and the ratio.
Targets: |AUROC difference| <= 0.01 per label, fit time >= 10x less.

Part 2 (``--demo-lake``): the whole `affordlake train` on the demo lake
(default parameters, 2 worker processes), wall seconds. Target: < 60 s.

A labelled lake of this size: ``affordlake simulate --lake L --episodes-per-object
200 --no-video`` then ``affordlake ingest episodes --lake L`` and ``affordlake
survey simulate --lake L --responses 20000``. Exits 1 when a target is missed.

    .venv/bin/python benchmarks/bench_train.py --lake L [--demo-lake demo-lake]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from sklearn.base import clone
from sklearn.metrics import roc_auc_score
from threadpoolctl import threadpool_limits

from affordlake.models.estimators import SVMParams, approximate_svm, exact_svm
from affordlake.models.features import load_training
from affordlake.models.train import TrainParams, top_labels, train
from affordlake.models.validation import make_splits


def oof(estimator, X, y, splits) -> tuple[float, float]:
    """(pooled out-of-fold AUROC, CPU seconds spent in fit).

    One BLAS thread and process CPU time: on a machine shared with other jobs,
    wall time measures the neighbours; both estimators get the same single core.
    """
    scores = np.empty(len(y))
    fit_s = 0.0
    with threadpool_limits(1):
        for tr, te in splits:
            model = clone(estimator)
            t = time.process_time()
            model.fit(X[tr], y[tr])
            fit_s += time.process_time() - t
            scores[te] = model.decision_function(X[te])
    return float(roc_auc_score(y, scores)), fit_s


def part1(lake: Path, responses: int, k: int) -> bool:
    data = load_training(lake)
    n = min(responses, data.n_rows)
    X = data.X("combined")[:n]
    groups = data.episode_ids[:n]
    labels = top_labels(data, k, 4)
    params = SVMParams()
    print(f"{n} responses on {len(set(groups))} episodes, combined features (13), 4 grouped folds")
    print(f"{'label':8s} {'n+':>6s} {'exact AUROC':>11s} {'approx':>7s} {'diff':>7s}"
          f" {'exact cpu s':>11s} {'approx s':>8s} {'ratio':>6s}")  # fmt: skip
    ok = True
    for label in labels:
        y = data.y(label)[:n]
        splits = make_splits(y, groups, 4, 0)
        a_exact, t_exact = oof(exact_svm(params), X, y, splits)
        a_approx, t_approx = oof(approximate_svm(params, 0), X, y, splits)
        diff, ratio = a_approx - a_exact, t_exact / t_approx
        good = abs(diff) <= 0.01 and ratio >= 10
        ok &= good
        print(f"{label:8s} {int(y.sum()):6d} {a_exact:11.4f} {a_approx:7.4f} {diff:+7.4f}"
              f" {t_exact:11.2f} {t_approx:8.2f} {ratio:5.1f}x {'ok' if good else 'MISSED' + (' (approx higher)' if diff > 0.01 else '')}")  # fmt: skip
    return ok


def part2(demo: Path) -> bool:
    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        result = train(demo, Path(tmp) / "model", TrainParams())
        wall = time.perf_counter() - t
    print(
        f"train on {demo} ({result.info['lake']['training_rows']} responses, default parameters,"
        f" {TrainParams().n_permutations} permutations, 2 workers): {wall:.1f} s"
        f" {'ok' if wall < 60 else 'MISSED'} (target < 60 s)"
    )
    return wall < 60


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lake", type=Path, help="labelled lake with >= --responses responses")
    parser.add_argument("--responses", type=int, default=20_000)
    parser.add_argument("--labels", type=int, default=3)
    parser.add_argument("--demo-lake", type=Path, help="time `train` on this lake")
    args = parser.parse_args()
    if not args.lake and not args.demo_lake:
        parser.error("give --lake (part 1) and/or --demo-lake (part 2)")
    ok = True
    if args.lake:
        ok &= part1(args.lake, args.responses, args.labels)
    if args.demo_lake:
        ok &= part2(args.demo_lake)
    print("machine shared with other jobs: ratios are in-process, wall times are not")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
