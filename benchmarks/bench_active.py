"""Active labeling: learning curves of each `survey next` strategy against random.

Macro AUROC against the number of paid answers, for ``random``, ``margin``,
``lmu`` and ``balanced`` from the same starting answers, over ``--seeds`` seeds, scored on a
fixed held-out set of episodes that no strategy may pick, judged against the
simulated crowd's labels for those episodes (the per-label majority of
``--truth-answers`` fresh simulated answers each). Prints the mean and a 95%
interval (t, over seeds) at each budget, each strategy's paired difference to
random at each budget, the area under each mean curve, and the answers each
strategy needs to reach random's final macro AUROC (with a seed-bootstrap interval).

    .venv/bin/python benchmarks/bench_active.py [--quick] [--cache DIR] [--seeds 10]
        [--strategies balanced margin lmu]

The pool is simulated once (physics only, no video) into ``--cache`` and
reused. The per-label models are the project's (``protocol_svm`` under the
primary protocol: StandardScaler + RBF SVC, gamma 2, C 1), fitted directly in
a loop, not through `affordlake train`. An episode's answers share its
features, so each label is fitted on (episode, 0/1) rows weighted by their
counts (scaler and SVC alike): the same problem as the duplicated rows (the
SVC's box constraints add up), at a fraction of the cost. The strategies are
``active/strategies.py``'s ``choose``, as `survey next` runs them; the crowd is
``survey/crowd_model.py``'s people, one fresh person per answer.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

DEFAULT_CACHE = Path(
    os.environ.get("AFFORDLAKE_BENCH_CACHE", Path.home() / ".cache/affordlake-bench")
)
POOL_SEED = 7
HELD_OUT_SEED = 20_261_217
STRATEGY_ORDER = ("random", "margin", "lmu", "balanced")
BOOTSTRAP = 2000  # resamples of seeds for the interval of the answers needed


@dataclass(frozen=True)
class Setup:
    episodes_per_object: int
    held_out: int
    start: int
    batch: int
    budget: int
    seeds: int
    truth_answers: int
    labels: int
    cap: int


FULL = Setup(40, 120, 100, 100, 2000, 10, 15, 7, 10)
QUICK = Setup(24, 54, 54, 54, 1080, 10, 11, 5, 10)


@dataclass(frozen=True)
class Pool:
    ids: list[str]
    X: np.ndarray  # (episodes, 13) combined features
    cues: list  # EpisodeCues per episode
    round_object: np.ndarray  # (episodes,) bool
    vocabulary: list[str]


def pool_lake(cache: Path, episodes_per_object: int, workers: int) -> Pool:
    """The pool's episodes (simulated once, physics only), their features and crowd cues."""
    from affordlake.active.next_round import lake_episodes
    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.lake import Lake
    from affordlake.sim_logger.batch import simulate
    from affordlake.survey.crowd import object_dims
    from affordlake.survey.crowd_model import is_round
    from affordlake.survey.perception import episode_cues
    from affordlake.survey.shown_vocabulary import load_labels
    from affordlake.tables import read_table

    root = cache / "active" / f"pool-s{POOL_SEED}"
    t = time.perf_counter()
    result = simulate(root, episodes_per_object=episodes_per_object, seed=POOL_SEED,
                      workers=workers, video=False, progress=True)  # fmt: skip
    if result.failed:
        raise SystemExit(f"{len(result.failed)} pool episodes failed: {result.failed[:3]}")
    lake = Lake(root)
    ingest_episodes(root)
    print(f"pool: {len(result.finished)} simulated, {len(result.skipped)} cached"
          f" ({time.perf_counter() - t:.1f} s) in {root}")  # fmt: skip
    ids, objects, X, _ = lake_episodes(lake)
    index = dict(zip(*(read_table(lake, "episodes", ["episode_id", "episode_index"])
                       .to_pydict().values()), strict=True))  # fmt: skip
    keep = [i for i, e in enumerate(ids) if index[e] < episodes_per_object]
    files = {p.stem: p for p in lake.episode_files()}
    dims = object_dims(lake)
    return Pool(
        ids=[ids[i] for i in keep],
        X=X[keep],
        cues=[episode_cues(files[ids[i]]) for i in keep],
        round_object=np.array([is_round(dims.get(objects[i])) for i in keep]),
        vocabulary=[lb.label_id for lb in load_labels(lake)],
    )


class Crowd:
    """Simulated answers on demand: one fresh person per answer, drawn from one seeded stream."""

    def __init__(self, pool: Pool, seed: int, people: int):
        from affordlake.survey.crowd_model import draw_people

        self.pool = pool
        self.rng = np.random.default_rng([seed, 0xC0FFEE, 20])
        self.people = draw_people(self.rng, people)
        self.next = 0

    def fork(self) -> Crowd:
        """A crowd that goes on exactly as this one would (same people, same draws), independently."""
        import copy

        other = copy.copy(self)
        other.rng = copy.deepcopy(self.rng)
        return other

    def answer(self, episode: int) -> np.ndarray:
        """One answer about ``episode``: 0/1 per vocabulary label (the valid labels ticked)."""
        from affordlake.survey.crowd_model import canonical, perceive, tick

        person = self.people[self.next % len(self.people)]
        self.next += 1
        cue = self.pool.cues[episode]
        seen = perceive(cue, person, self.rng, round_object=bool(self.pool.round_object[episode]))
        chosen = canonical(seen, person, self.rng)
        ticked = set(tick(seen, chosen, person, self.rng, self.pool.vocabulary))
        return np.array([v in ticked for v in self.pool.vocabulary], np.int8)


def held_out_truth(pool: Pool, setup: Setup):
    """(held-out episode indices, their (episodes, labels) majority truth, the modelled labels)."""
    rng = np.random.default_rng(HELD_OUT_SEED)
    held = np.sort(rng.choice(len(pool.ids), setup.held_out, replace=False))
    crowd = Crowd(pool, HELD_OUT_SEED, setup.held_out * setup.truth_answers)
    votes = np.array(
        [sum(crowd.answer(int(e)) for _ in range(setup.truth_answers)) for e in held], float
    )
    truth = (votes > setup.truth_answers / 2).astype(int)
    positives = truth.sum(axis=0)
    usable = [k for k in range(len(pool.vocabulary))
              if 5 <= positives[k] <= len(held) - 5]  # fmt: skip
    labels = sorted(usable, key=lambda k: (-positives[k], k))[: setup.labels]
    return held, truth[:, labels], labels


def fit_label(X: np.ndarray, episodes: np.ndarray, y: np.ndarray, seed: int):
    """The primary protocol's per-label SVM on (episode, y) rows weighted by their counts."""
    from affordlake.models.estimators import PRIMARY_PROTOCOL, SVMParams, protocol_svm

    pairs, weight = np.unique(np.column_stack([episodes, y]), axis=0, return_counts=True)
    model = protocol_svm(PRIMARY_PROTOCOL, SVMParams(), len(y), seed)
    w = weight.astype(float)
    return model.fit(X[pairs[:, 0]], pairs[:, 1], scale__sample_weight=w, clf__sample_weight=w)


def decisions(models, X: np.ndarray) -> np.ndarray:
    return np.column_stack([m.decision_function(X) for m in models])


def macro_auroc(models, X: np.ndarray, truth: np.ndarray) -> float:
    from sklearn.metrics import roc_auc_score

    f = decisions(models, X)
    return float(np.mean([roc_auc_score(truth[:, k], f[:, k]) for k in range(truth.shape[1])]))


def one_seed(pool: Pool, setup: Setup, held, truth, labels, seed: int, strategies) -> dict:
    """Every strategy's curve for one seed, all from the same random starting answers.

    Each strategy's answers come from its own copy of the seed's crowd, taken
    after the starting answers: the k-th answer is by the same simulated person,
    with the same random draws, whichever strategy asked and whichever others ran.
    """
    from affordlake.active.strategies import choose
    from affordlake.schemas.strategy_names import DECISION_STRATEGIES

    candidates = np.setdiff1d(np.arange(len(pool.ids)), held)
    start_crowd = Crowd(pool, seed, setup.budget)
    rng = np.random.default_rng([seed, 1])
    start_eps = list(rng.permutation(candidates)[: setup.start])
    start = [(int(e), start_crowd.answer(int(e))[labels]) for e in start_eps]
    order = iter(rng.permutation(np.setdiff1d(candidates, start_eps)))
    while any(len({a[k] for _, a in start}) < 2 for k in range(len(labels))):
        e = int(next(order))  # until every label has a positive and a negative answer
        start.append((e, start_crowd.answer(e)[labels]))
    curves, seconds = {}, {}
    for strategy in strategies:
        crowd = start_crowd.fork()
        t = time.perf_counter()
        answers = list(start)
        curve = []
        while True:
            eps = np.array([e for e, _ in answers])
            Y = np.array([a for _, a in answers])
            models = [fit_label(pool.X, eps, Y[:, k], seed) for k in range(len(labels))]
            curve.append((len(answers), macro_auroc(models, pool.X[held], truth)))
            if len(answers) >= setup.budget:
                break
            count = np.bincount(eps, minlength=len(pool.ids))
            ticked = np.zeros((len(pool.ids), len(labels)))
            np.add.at(ticked, eps, Y)
            f = (decisions(models, pool.X[candidates]) if strategy in DECISION_STRATEGIES
                 else np.zeros((len(candidates), len(labels))))  # fmt: skip
            n = min(setup.batch, setup.budget - len(answers))
            picked, _ = choose(
                strategy,
                f,
                count[candidates],
                ticked[candidates],
                pool.X[candidates],
                n,
                seed * 1000 + len(answers),
                eligible=count[candidates] < setup.cap,
            )
            answers += [(int(candidates[i]), crowd.answer(int(candidates[i]))[labels])
                        for i in picked]  # fmt: skip
        curves[strategy] = curve
        seconds[strategy] = time.perf_counter() - t
    return {"seed": seed, "curves": curves, "seconds": seconds, "start": len(start)}


def interval(values: np.ndarray) -> tuple[float, float, float]:
    """Mean and its 95% t-interval over seeds."""
    from scipy.stats import t

    m = float(np.mean(values))
    if len(values) < 2:
        return m, m, m
    half = float(t.ppf(0.975, len(values) - 1) * np.std(values, ddof=1) / np.sqrt(len(values)))
    return m, m - half, m + half


def reach(x: np.ndarray, y: np.ndarray, target: float) -> float | None:
    """The first number of answers at which the curve reaches ``target`` (linear between points)."""
    for i in range(len(y)):
        if y[i] >= target:
            if i == 0:
                return float(x[0])
            return float(x[i - 1] + (target - y[i - 1]) / (y[i] - y[i - 1]) * (x[i] - x[i - 1]))
    return None


def reach_share(x: np.ndarray, auc: dict, strategy: str) -> float:
    """The share of the last budget at which the mean curve reaches random's final mean (inf: never)."""
    need = reach(x, auc[strategy].mean(axis=0), float(np.mean(auc["random"][:, -1])))
    return np.inf if need is None else need / x[-1]


def report(results: list[dict], setup: Setup, held: int, labels: list[str], strategies) -> None:
    budgets = [n for n, _ in results[0]["curves"]["random"]]
    if any([n for n, _ in r["curves"]["random"]] != budgets for r in results):
        raise SystemExit("the curves' budgets differ between seeds (start answers differ)")
    x = np.array(budgets, float)
    # a strategy that has put most episodes at the cap asks fewer than a batch in its last
    # rounds: its curve is read at random's budgets (linear between its own points)
    auc = {s: np.array([np.interp(x, *np.array(r["curves"][s]).T) for r in results])
           for s in strategies}  # fmt: skip
    print(f"\nmacro AUROC on {held} held-out episodes ({', '.join(labels)}), mean [95% CI] over"
          f" {len(results)} seeds; start {budgets[0]} random answers, batches of {setup.batch},"
          f" cap {setup.cap} answers per episode")  # fmt: skip
    print(f"{'answers':>8}  " + "  ".join(f"{s:>22}" for s in strategies))
    for j, n in enumerate(budgets):
        cells = []
        for s in strategies:
            m, lo, hi = interval(auc[s][:, j])
            cells.append(f"{m:.3f} [{lo:.3f}, {hi:.3f}]".rjust(22))
        print(f"{n:8d}  " + "  ".join(cells))
    others = [s for s in strategies if s != "random"]
    print("\nminus random, paired by seed, mean [95% CI]:")
    print(f"{'answers':>8}  " + "  ".join(f"{s:>25}" for s in others))
    for j, n in enumerate(budgets[1:], 1):
        cells = []
        for s in others:
            m, lo, hi = interval(auc[s][:, j] - auc["random"][:, j])
            cells.append(f"{m:+.4f} [{lo:+.4f}, {hi:+.4f}]".rjust(25))
        print(f"{n:8d}  " + "  ".join(cells))
    width = x[-1] - x[0]
    print("\narea under the mean curve / answers spanned (= mean macro AUROC over the range):")
    final_random = float(np.mean(auc["random"][:, -1]))
    rng = np.random.default_rng(0)
    resamples = [rng.integers(0, len(results), len(results)) for _ in range(BOOTSTRAP)]
    for s in strategies:
        mean = auc[s].mean(axis=0)
        area = float(np.sum((mean[1:] + mean[:-1]) / 2 * np.diff(x)) / width) if width else mean[0]
        d = interval(auc[s][:, -1] - auc["random"][:, -1])
        need = reach(x, mean, final_random)
        boot = np.array([reach_share(x, {k: auc[k][i] for k in ("random", s)}, s)
                         for i in resamples])  # fmt: skip
        never = float(np.mean(np.isinf(boot)))
        lo, hi = np.percentile(np.where(np.isinf(boot), 9.99, boot), [2.5, 97.5])  # 999%: never
        share = "not reached" if need is None else f"{need:.0f} answers ({need / x[-1]:.0%})"
        print(f"  {s:9s} area {area:.4f}; at {budgets[-1]}: {mean[-1]:.4f},"
              f" minus random {d[0]:+.4f} [{d[1]:+.4f}, {d[2]:+.4f}] (paired);"
              f" reaches random's final {final_random:.4f} at {share},"
              f" seed bootstrap 95% [{lo:.0%}, {hi:.0%}]".replace("999%", "never")
              + (f" (never in {never:.0%})" if never else ""))  # fmt: skip
    secs = {s: sum(r["seconds"][s] for r in results) for s in strategies}
    print("fit-and-choose wall time, all seeds: "
          + ", ".join(f"{s} {v:.1f} s" for s, v in secs.items()))  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--quick", action="store_true", help="a smaller pool (216) and budget (1,080 answers)"
    )
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE, help="folder of the pool lake")
    ap.add_argument("--seeds", type=int, default=None, help="seeds (default 10)")
    ap.add_argument("--budget", type=int, default=None, help="answers at the end of each curve")
    ap.add_argument("--episodes-per-object", type=int, default=None, help="pool size per object")
    ap.add_argument("--held-out", type=int, default=None, help="held-out episodes (never picked)")
    ap.add_argument("--batch", type=int, default=None, help="answers per round")
    ap.add_argument("--features", choices=("combined", "effects", "actions"), default="combined",
                    help="the feature set the models use (`survey next` uses combined)")  # fmt: skip
    ap.add_argument("--workers", type=int, default=2, help="processes (seeds run in parallel)")
    ap.add_argument("--strategies", nargs="+", choices=STRATEGY_ORDER, default=STRATEGY_ORDER,
                    help="the strategies to run (random always runs: the baseline)")  # fmt: skip
    a = ap.parse_args(argv)
    setup = QUICK if a.quick else FULL
    from dataclasses import replace

    given = {"seeds": a.seeds, "budget": a.budget, "episodes_per_object": a.episodes_per_object,
             "held_out": a.held_out, "batch": a.batch}  # fmt: skip
    setup = replace(setup, **{k: v for k, v in given.items() if v is not None})
    print(f"setup: {setup}")
    pool = pool_lake(a.cache, setup.episodes_per_object, a.workers)
    if a.features != "combined":
        from affordlake.models.features import FEATURE_SETS

        columns = [FEATURE_SETS["combined"].index(c) for c in FEATURE_SETS[a.features]]
        pool = replace(pool, X=pool.X[:, columns])
    print(f"features: {a.features} ({pool.X.shape[1]})")
    held, truth, labels = held_out_truth(pool, setup)
    names = [pool.vocabulary[k] for k in labels]
    print(f"pool {len(pool.ids)} episodes, {len(held)} held out (never picked);"
          f" truth = majority of {setup.truth_answers} simulated answers each;"
          f" positives per label: {dict(zip(names, truth.sum(axis=0).tolist(), strict=True))}")  # fmt: skip
    from joblib import Parallel, delayed

    strategies = [s for s in STRATEGY_ORDER if s == "random" or s in a.strategies]
    t = time.perf_counter()
    results = Parallel(n_jobs=a.workers)(
        delayed(one_seed)(pool, setup, held, truth, labels, seed, strategies)
        for seed in range(setup.seeds)
    )
    print(f"{setup.seeds} seeds x {len(strategies)} strategies in"
          f" {time.perf_counter() - t:.1f} s")  # fmt: skip
    if results:
        report(results, setup, len(held), names, strategies)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
