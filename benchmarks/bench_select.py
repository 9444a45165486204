"""Action selection, verified: success of the chosen actions over the label's base rate.

On a labelled lake of physics-only episodes (see bench_train.py for how to
build one), train a model (or use ``--model``), then for push, tip, knock and
every modelled label whose base rate is >= 2% on some object: on
``--objects`` objects per label, select ``--n`` actions (CEM over the
forward model) and simulate each ``--trials`` times in PyBullet with new
random yaws. Which objects (``--pick``): by default those where 3x is
possible at all, that is base rate <= 1/3 (a label seen in 70% of random
episodes can at best be 1.4x), most common first; ``most`` takes the objects
where the label is most common whatever its rate, ``least`` the rarest with
base >= 2%. Judged by the simulated crowd's perception
(independent of the model) and by the effect classifier; the base rate is
the same judges on the lake's random-action episodes of that object.
Goal: crowd-judged success >= 3x the base rate for each. Exits 1 when a
goal is missed.

    .venv/bin/python benchmarks/bench_select.py --lake L [--model M]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from affordlake.lake import Lake
from affordlake.models.predict import load_model
from affordlake.models.select import _is_round, select_action
from affordlake.models.train import TrainParams, train
from affordlake.models.verify import base_rates

ALWAYS = ("push", "tip", "knock")
MIN_BASE = 0.02
GOAL = 3.0


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lake", type=Path, required=True)
    parser.add_argument("--model", type=Path, help="a trained model of the lake (else trained)")
    parser.add_argument("--labels", type=int, default=11, help="labels to train when no --model")
    parser.add_argument("--objects", type=int, default=1, help="objects per label")
    parser.add_argument(
        "--pick",
        choices=("attainable", "most", "least"),
        default="attainable",
        help="per label: objects with 2%% <= base <= 1/3 (most common first), the objects"
        " where it is most common, or the rarest with base >= 2%%",
    )
    parser.add_argument("--only", help="comma-separated labels (default: all that qualify)")
    parser.add_argument("--n", type=int, default=5)
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    lake = Lake(args.lake)
    tmp = tempfile.TemporaryDirectory()
    model_dir = args.model
    if model_dir is None:
        model_dir = Path(tmp.name) / "model"
        t = time.perf_counter()
        for k in range(args.labels, 0, -1):  # as many labels as the lake supports
            try:
                train(
                    lake.root,
                    model_dir,
                    TrainParams(labels=k, n_permutations=0, variants=False),
                )
                break
            except Exception as exc:  # noqa: BLE001 - a label too rare: one fewer
                print(f"--labels {k}: {exc}")
        print(f"trained in {time.perf_counter() - t:.0f} s")
    model = load_model(model_dir)
    from affordlake.tables import read_table

    objects = sorted(
        set(read_table(lake, "episodes", ["object_id"]).column("object_id").to_pylist())
    )
    print(f"modelled labels: {', '.join(model.labels)}; {len(objects)} objects")
    t = time.perf_counter()
    rates = {
        (label, obj): base_rates(lake, model, obj, label, args.seed, _is_round(lake, obj))
        for label in model.labels
        for obj in objects
    }
    print(f"base rates of every (label, object) in {time.perf_counter() - t:.0f} s")
    chosen = []
    only = set(args.only.split(",")) if args.only else None
    for label in model.labels:
        if only is not None and label not in only:
            continue
        chosen += [(label, o) for o in pick(label, objects, rates, args.pick)[: args.objects]]
    print(f"{'label':8s} {'object':22s} {'base crowd':>10s} {'chosen':>7s} {'lift':>6s}"
          f" {'base eff':>8s} {'chosen':>7s} {'lift':>6s} {'episodes':>8s} {'s':>5s}")  # fmt: skip
    ok = True
    lifts = []
    for label, obj in chosen:
        t = time.perf_counter()
        result = select_action(model_dir, lake.root, obj, label, n=args.n, seed=args.seed,
                               verify=True, trials=args.trials)  # fmt: skip
        v = result["verify"]
        base = v["base_rate"]
        lift = v["lift_crowd"]
        good = (lift or 0) >= GOAL or (base["crowd"] == 0 and (v["success_crowd"] or 0) > 0)
        ok &= good
        lifts.append(lift or 0.0)
        print(f"{label:8s} {obj:22s} {_f(base['crowd'], 10)} {_f(v['success_crowd'], 7)}"
              f" {_x(lift)} {_f(base['effect_classifier'], 8)} {_f(v['success_effect_classifier'], 7)}"
              f" {_x(v['lift_effect_classifier'])} {v['episodes']:8d} {time.perf_counter() - t:5.0f}"
              f"  {'ok' if good else 'below 3x' + _ceiling(base['crowd'])}")  # fmt: skip
    print(
        f"median crowd-judged lift {np.median(lifts):.1f}x over {len(lifts)} (label, object) pairs"
    )
    print("machine shared with other jobs: the rates do not depend on it, the seconds do")
    tmp.cleanup()
    return 0 if ok else 1


def pick(label: str, objects: list[str], rates: dict, how: str) -> list[str]:
    """The objects to select ``label`` on, best first ([] when the label does not qualify)."""

    def base(o: str) -> float:
        return rates[(label, o)]["crowd"] or 0.0

    ranked = sorted(objects, key=lambda o: -base(o))
    if label not in ALWAYS and base(ranked[0]) < MIN_BASE:
        return []
    seen = [o for o in ranked if base(o) >= MIN_BASE] or ranked
    if how == "most":
        return ranked
    if how == "least":
        return seen[::-1]
    attainable = [o for o in seen if base(o) <= 1 / GOAL]
    return attainable or seen[::-1]  # none: the rarest, whose ceiling is the highest


def _ceiling(base) -> str:
    """Where even always succeeding cannot reach 3x: the best lift there is."""
    return f" (ceiling {1 / base:.1f}x)" if base and base > 1 / GOAL else ""


def _f(v, width: int) -> str:
    """A rate, or '-' when no episode could be judged (none started clear of the object)."""
    return f"{'-':>{width}s}" if v is None else f"{v:{width}.3f}"


def _x(v) -> str:
    return f"{'-':>5s}x" if v is None else f"{v:5.1f}x"


if __name__ == "__main__":
    sys.exit(main())
