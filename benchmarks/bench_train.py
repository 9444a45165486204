"""Training at scale: the exact RBF SVM against its Nystroem approximation, and `train` on the demo lake.

Part 1, on the first ``--responses`` rows (default 20,000) of a labelled
lake's ``training_set``: for the top ``--labels`` valid labels, 4-fold CV
grouped by episode on the combined features, the exact SVC (gamma = 2, C = 1)
and ``Nystroem`` (300 components) + linear SVM fitted on the same folds.
Prints each one's out-of-fold AUROC and total fit time, and the ratio.
Targets: |AUROC difference| <= 0.01 per label, fit time >= 10x less.

Part 2 (``--demo-lake``): the whole `affordlake train` on the demo lake
(default parameters, 2 worker processes), wall seconds. Target: < 60 s.

Part 3 (``--train-lakes A B ...``): `train` on each lake twice in this
invocation, on one row per answer (the old path, ``collapse=False``) and on
collapsed (feature vector, label) rows weighted by their answer counts (the
default), in this process (1 worker, 1 BLAS thread: CPU seconds, robust to
the machine's load; wall seconds beside them). Prints CPU seconds, the
old/new ratio, each lake's time over the first lake's (give the demo lake
first), and how far the metrics moved: the largest |AUROC difference| in the
grouped blocks (collapsed), in the paper's ungrouped block (kept on the old
rows: 0), and p-values / canonical accuracies that differ. ``--permutations``
(default 49, `train`'s) and ``--no-variants`` keep a run short; both paths
get the same settings; ``--metrics-out DIR`` keeps each run's metrics.json
(run it on two trees to compare them byte for byte).
Target: the second lake (3,000 answers on 540 episodes) <= 2.5x the first (the
demo lake), new path.

Part 4 (``--blocks A B ...``): where that time goes: CPU seconds of each block
of `train`'s evaluation (the primary protocol with its permutations, the
paper's, each variant, Table III's three blocks) and of the final fits, per
lake, with each block's ratio to the first lake.

A labelled lake of this size: ``affordlake simulate --lake L --episodes-per-object
200 --no-video`` then ``affordlake ingest episodes --lake L`` and ``affordlake
survey simulate --lake L --responses 20000``. Exits 1 when a target is missed.

    .venv/bin/python benchmarks/bench_train.py --lake L [--demo-lake demo-lake]
        [--train-lakes demo-lake L3000 L20000 [--permutations N]] [--blocks demo-lake L3000]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from sklearn.base import clone
from sklearn.metrics import roc_auc_score
from threadpoolctl import threadpool_limits

from affordlake.models.estimators import SVMParams, approximate_svm, exact_svm
from affordlake.models.features import FEATURE_SETS, load_training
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


METRICS_OUT: Path | None = None  # --metrics-out: each timed train's metrics.json is kept here


def _timed_train(lake: Path, params: TrainParams) -> tuple[float, float, dict, int]:
    """(CPU s, wall s, metrics, training rows) of one `train` in this process."""
    with tempfile.TemporaryDirectory() as tmp, threadpool_limits(1):
        cpu, wall = time.process_time(), time.perf_counter()
        result = train(lake, Path(tmp) / "model", params)
        cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
        if METRICS_OUT is not None and params.n_permutations:  # not the warm-up's
            METRICS_OUT.mkdir(parents=True, exist_ok=True)
            name = f"{lake.name}-{'collapsed' if params.collapse else 'rows'}.json"
            (METRICS_OUT / name).write_bytes((Path(tmp) / "model" / "metrics.json").read_bytes())
    return cpu, wall, result.metrics, result.info["lake"]["training_rows"]


def _warm_up(lake: Path) -> None:
    """An untimed short `train`: the first in a process pays its imports and first calls
    (~10 CPU-s), which would count against the first lake only and understate every ratio."""
    _timed_train(lake, TrainParams(n_jobs=1, n_permutations=0, variants=False, bootstrap=10))


def _grouped_blocks(metrics: dict) -> dict[str, dict]:
    return {
        "primary": metrics["valid_labels"],
        **{name: v["valid_labels"] for name, v in metrics.get("variants", {}).items()},
    }


def _auroc_moves(old: dict, new: dict) -> float:
    """The largest |per-label AUROC difference| between two valid_labels blocks."""
    return max(
        abs(new[s]["per_label"][lb]["auroc"] - e["auroc"])
        for s in FEATURE_SETS
        for lb, e in old[s]["per_label"].items()
    )


def part3(lakes: list[Path], permutations: int, variants: bool, old_lakes: int) -> bool:
    print(f"train, old rows (one per answer) vs collapsed rows; {permutations} permutations,"
          f" variants {'on' if variants else 'off'}, 1 worker, 1 BLAS thread")  # fmt: skip
    print(f"{'lake':28s} {'answers':>7s} {'old cpu s':>9s} {'new cpu s':>9s} {'old/new':>7s}"
          f" {'new/first':>9s} {'old/first':>9s}  metric moves (max |dAUROC|; p, canonical differing)")  # fmt: skip
    _warm_up(lakes[0])
    first, ok = None, True
    for i, lake in enumerate(lakes):
        runs = {}
        for collapse in (False, True) if i < old_lakes else (True,):
            runs[collapse] = _timed_train(
                lake,
                TrainParams(
                    n_jobs=1, n_permutations=permutations, variants=variants, collapse=collapse
                ),
            )
        new_cpu, new_wall, new, rows = runs[True]
        first = first or (float("nan"), new_cpu)
        if False not in runs:  # the old path skipped (too slow to repeat on a shared machine)
            print(f"{str(lake)[-28:]:28s} {rows:7d} {'-':>9s} {new_cpu:9.1f} {'-':>7s}"
                  f" {new_cpu / first[1]:8.2f}x  (old path not run; wall {new_wall:.0f} s)")  # fmt: skip
            if i == 1:
                ok &= new_cpu / first[1] <= 2.5
            continue
        old_cpu, old_wall, old, _ = runs[False]
        first = (old_cpu, new_cpu) if i == 0 else first
        moves = {
            name: _auroc_moves(block, _grouped_blocks(new)[name])
            for name, block in _grouped_blocks(old).items()
        }
        paper = _auroc_moves(old["paper_protocol"]["valid_labels"],
                             new["paper_protocol"]["valid_labels"])  # fmt: skip
        p_differ = sum(
            e["p_value"] != new["valid_labels"][s]["per_label"][lb]["p_value"]
            for s in FEATURE_SETS
            for lb, e in old["valid_labels"][s]["per_label"].items()
        )
        canon_differ = sum(
            old["canonical"][s][m] != new["canonical"][s][m]
            for s in FEATURE_SETS
            for m in old["canonical"][s]
        )
        grows = new_cpu / first[1]
        print(f"{str(lake)[-28:]:28s} {rows:7d} {old_cpu:9.1f} {new_cpu:9.1f} {old_cpu / new_cpu:6.1f}x"
              f" {grows:8.2f}x {old_cpu / first[0]:8.2f}x  "
              + ", ".join(f"{k} {v:.1e}" for k, v in moves.items())
              + f", paper {paper:.1e}; p {p_differ}/{len(FEATURE_SETS) * len(old['valid_labels']['effects']['per_label'])},"
              f" canonical {canon_differ}  (wall {old_wall:.0f} / {new_wall:.0f} s)")  # fmt: skip
        if i == 1:
            ok &= grows <= 2.5
            print(f"  second lake / first, new path: {grows:.2f}x {'ok' if grows <= 2.5 else 'MISSED'}"
                  " (target <= 2.5x)")  # fmt: skip
    return ok


def _blocks(lake: Path, permutations: int) -> dict[str, float]:
    """CPU seconds of each block of `train`'s evaluation and of the final fits, as `train` runs them."""
    from affordlake.models import train as T
    from affordlake.models.estimators import PAPER_PROTOCOL, PRIMARY_PROTOCOL, VARIANTS
    from affordlake.models.validation import EpisodeBootstrap
    from affordlake.progress import Bar

    params = TrainParams(n_jobs=1, n_permutations=permutations)
    data = load_training(lake, params.source, params.action_type)
    labels = top_labels(data, params.labels, params.n_splits)
    canonical = T.top_canonical(data, params.labels, params.n_splits)
    bootstrap = EpisodeBootstrap.draw(data.episode_ids, params.bootstrap, params.seed)
    folds = T.label_folds(data, labels, params)  # made once per run, as `train` makes them
    valid = {"primary + permutations": (PRIMARY_PROTOCOL, True), "paper": (PAPER_PROTOCOL, False),
             **{name: (protocol, False) for name, protocol in VARIANTS.items()}}  # fmt: skip

    def table_iii() -> list[dict]:
        made: dict = {}  # one fold set per kind for the three blocks, as `evaluate` keeps
        return [T._canonical_metrics(data, canonical, params, p, made)
                for p in (PRIMARY_PROTOCOL, PAPER_PROTOCOL, VARIANTS["raw_units"])]  # fmt: skip

    steps = {
        **{name: lambda p=p, perm=perm: T._valid_label_metrics(
            data, labels, params, p, bootstrap, folds, Bar(None, None), permute=perm)
           for name, (p, perm) in valid.items()},
        "Table III (3 blocks)": table_iii,
        "final fits": lambda: T.fit_final(data, labels, canonical, params, folds),
    }  # fmt: skip
    seconds = {}
    with threadpool_limits(1):
        for name, step in steps.items():
            t = time.process_time()
            step()
            seconds[name] = time.process_time() - t
    return seconds


def part4(lakes: list[Path], permutations: int) -> None:
    """Where `train`'s time goes, per block, and how each block grows from the first lake."""
    _warm_up(lakes[0])
    per_lake = {lake: _blocks(lake, permutations) for lake in lakes}
    first = per_lake[lakes[0]]
    print(f"CPU s per block of train ({permutations} permutations, 1 process, 1 BLAS thread);"
          " in brackets, over the first lake")  # fmt: skip
    print(f"{'block':24s} " + " ".join(f"{str(lake)[-20:]:>20s}" for lake in lakes))
    for name in [*first, "total"]:
        cells = []
        for lake in lakes:
            s = per_lake[lake]
            value = sum(s.values()) if name == "total" else s[name]
            base = sum(first.values()) if name == "total" else first[name]
            cells.append(f"{value:8.1f} ({value / base:5.2f}x)".rjust(20))
        print(f"{name:24s} " + " ".join(cells))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lake", type=Path, help="labelled lake with >= --responses responses")
    parser.add_argument("--responses", type=int, default=20_000)
    parser.add_argument("--labels", type=int, default=3)
    parser.add_argument("--demo-lake", type=Path, help="time `train` on this lake")
    parser.add_argument("--train-lakes", type=Path, nargs="+", help="part 3: old vs new rows")
    parser.add_argument("--permutations", type=int, default=TrainParams().n_permutations)
    parser.add_argument(
        "--old-lakes", type=int, help="part 3: the old path on the first K lakes only"
    )
    parser.add_argument("--blocks", type=Path, nargs="+", help="part 4: CPU s per block")
    parser.add_argument("--metrics-out", type=Path,
                        help="part 3: keep each train's metrics.json here (to compare two trees)")  # fmt: skip
    parser.add_argument("--no-variants", action="store_true",
                        help="part 3 without the variant protocols (raw units, tuned gamma)")  # fmt: skip
    args = parser.parse_args()
    if not (args.lake or args.demo_lake or args.train_lakes or args.blocks):
        parser.error("give --lake (part 1), --demo-lake (part 2), --train-lakes (part 3)"
                     " and/or --blocks (part 4)")  # fmt: skip
    global METRICS_OUT
    METRICS_OUT = args.metrics_out
    ok = True
    if args.lake:
        ok &= part1(args.lake, args.responses, args.labels)
    if args.demo_lake:
        ok &= part2(args.demo_lake)
    if args.train_lakes:
        old_lakes = len(args.train_lakes) if args.old_lakes is None else args.old_lakes
        ok &= part3(args.train_lakes, args.permutations, not args.no_variants, old_lakes)
    if args.blocks:
        part4(args.blocks, args.permutations)
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print("machine shared with other jobs: ratios are in-process, wall times are not")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
