"""Action selection over every (object, label) pair: chosen vs base rate, by search.

On a labelled lake (the demo's: ``affordlake demo --lake L``, or give its
path), train a model (or use ``--model``), then for every object and every
modelled label whose crowd-judged base rate on that object is at most 0.5:
select ``--n`` actions with each search (``--searches model,sim``), simulate
each ``--trials`` times in PyBullet and judge the episodes by the simulated
crowd's perception and by the effect classifier. The base rate is the same
judges on ``--base-episodes`` fresh random episodes of the object; the verified
and the base-rate episodes have seeds none of the lake's or the search's
rollouts had (``models.verify.verify_seeds``). Printed per pair: both lifts
beside the ceiling (1 / base rate), the search's wall time (without the
verification); then per search the median crowd-judged lift and the share of
pairs at 2x or more where the ceiling allows 2x, and the median over the pairs
whose ceiling allows 3x (the 900-episode lake's goal).

    .venv/bin/python benchmarks/bench_select.py --lake L [--model M] [--only mug/tip,...]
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
from affordlake.models.select import _episodes, _is_round, _verify, select_action
from affordlake.models.train import TrainParams, train
from affordlake.models.verify_actions import base_rates, lake_seeds, verify_seeds

MAX_BASE = 0.5
GOAL = 2.0
LARGE_LAKE_GOAL = 3.0  # issue 31: the 900-episode lake's median where the ceiling allows it


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lake", type=Path, required=True, help="a labelled lake (the demo's)")
    parser.add_argument("--model", type=Path, help="a trained model of the lake (else trained)")
    parser.add_argument("--labels", type=int, default=7, help="labels to train when no --model")
    parser.add_argument("--searches", default="model,sim", help="comma-separated: model, sim")
    parser.add_argument("--only", help="comma-separated object/label pairs (default: every pair)")
    parser.add_argument("--objects", help="comma-separated objects (default: the lake's)")
    parser.add_argument("--n", type=int, default=3, help="actions chosen per pair")
    parser.add_argument("--trials", type=int, default=3, help="verified episodes per action")
    parser.add_argument("--base-episodes", type=int, default=20, help="per object")
    parser.add_argument("--rollouts", type=int, default=None, help="sim's budget (its default)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--feature-set",
        default=None,
        help="the classifier that scores a search's effects (default: select-action's)",
    )
    args = parser.parse_args()
    lake = Lake(args.lake)
    tmp = tempfile.TemporaryDirectory()
    model_dir = args.model or _train(lake, Path(tmp.name) / "model", args.labels)
    model = load_model(model_dir)
    searches = args.searches.split(",")
    objects_in_lake, _, _, sim_params = _episodes(lake, model)
    objects = args.objects.split(",") if args.objects else sorted(set(objects_in_lake.tolist()))
    only = set(args.only.split(",")) if args.only else None
    print(
        f"{lake.root}: {len(objects_in_lake)} {model.action_type} episodes"
        f" ({model.action_frame} frame); labels {', '.join(model.labels)}; n {args.n} x trials"
        f" {args.trials} verified episodes per pair, {args.base_episodes} base-rate episodes per"
        " object"
    )
    head = (
        f"{'object':20s} {'label':8s} {'base':>5s} {'ceil':>5s} {'search':6s}"
        f" {'crowd':>6s} {'lift':>6s} {'effect':>6s} {'base':>5s} {'lift':>6s} {'s':>5s}"
    )
    print(head)
    rows = []
    for obj in objects:
        first = int(np.flatnonzero(objects_in_lake == obj)[0])
        round_object = _is_round(lake, obj)
        seeds = verify_seeds(lake_seeds(lake, obj), [], args.seed)
        for label in model.labels:
            if only is not None and f"{obj}/{label}" not in only:
                continue
            base = base_rates(
                lake, model, obj, label, args.seed, round_object, sim_params[first],
                seeds.base_rate, args.base_episodes,
            )  # fmt: skip
            if base["crowd"] is None or base["crowd"] > MAX_BASE:
                continue
            for search in searches:
                t = time.perf_counter()
                result = select_action(
                    model_dir, lake.root, obj, label, n=args.n, seed=args.seed, search=search,
                    rollouts=args.rollouts, workers=args.workers, feature_set=args.feature_set,
                )  # fmt: skip
                wall = time.perf_counter() - t
                top = np.array([a["action"] for a in result["actions"]], float)
                excluded = [result["rollouts"]["seed"]] if search == "sim" else []
                v = _verify(
                    lake, model, obj, label, top, args.trials, args.seed, False, excluded,
                    sim_params[first], args.base_episodes,
                )  # fmt: skip
                row = _row(obj, label, search, v, wall)
                rows.append(row)
                print(_line(row), flush=True)
    print()
    for search in searches:
        mine = [r for r in rows if r["search"] == search]
        lifts = [r["lift_crowd"] for r in mine if r["lift_crowd"] is not None]
        allow = [r for r in mine if r["ceiling"] is not None and r["ceiling"] >= GOAL]
        at_goal = [r for r in allow if (r["lift_crowd"] or 0) >= GOAL]
        walls = [r["wall_s"] for r in mine]
        print(
            f"{search}: median crowd lift {np.median(lifts) if lifts else float('nan'):.2f}x"
            f" over {len(lifts)} pairs with base > 0; effect-classifier median"
            f" {_median(r['lift_effect'] for r in mine):.2f}x; >= {GOAL:.0f}x in"
            f" {len(at_goal)}/{len(allow)} pairs whose ceiling allows it; below 1.0x:"
            f" {sum(1 for x in lifts if x < 1.0)}; search wall time median"
            f" {np.median(walls) if walls else float('nan'):.1f} s"
        )
        roomy = [
            r["lift_crowd"] or 0.0
            for r in mine
            if r["ceiling"] is not None and r["ceiling"] >= LARGE_LAKE_GOAL
        ]
        print(
            f"{search}: median crowd lift {np.median(roomy) if roomy else float('nan'):.2f}x"
            f" over the {len(roomy)} pairs whose ceiling allows {LARGE_LAKE_GOAL:.0f}x"
        )
    print("machine shared with other jobs: the rates do not depend on it, the seconds do")
    tmp.cleanup()
    return 0


def _train(lake: Lake, model_dir: Path, labels: int) -> Path:
    t = time.perf_counter()
    for k in range(labels, 0, -1):  # as many labels as the lake supports
        try:
            train(lake.root, model_dir, TrainParams(labels=k, n_permutations=0, variants=False))
            break
        except Exception as exc:  # noqa: BLE001 - a label too rare: one fewer
            print(f"--labels {k}: {exc}")
    print(f"trained in {time.perf_counter() - t:.0f} s")
    return model_dir


def _row(obj: str, label: str, search: str, v: dict, wall: float) -> dict:
    base = v["base_rate"]
    return {
        "object": obj,
        "label": label,
        "search": search,
        "base_crowd": base["crowd"],
        "ceiling": (1 / base["crowd"]) if base["crowd"] else None,
        "crowd": v["success_crowd"],
        "lift_crowd": v["lift_crowd"],
        "effect": v["success_effect_classifier"],
        "base_effect": base["effect_classifier"],
        "lift_effect": v["lift_effect_classifier"],
        "wall_s": wall,
    }


def _line(r: dict) -> str:
    return (
        f"{r['object']:20s} {r['label']:8s} {_f(r['base_crowd'], 5)} {_x(r['ceiling'], 5)}"
        f" {r['search']:6s} {_f(r['crowd'], 6)} {_x(r['lift_crowd'], 6)} {_f(r['effect'], 6)}"
        f" {_f(r['base_effect'], 5)} {_x(r['lift_effect'], 6)} {r['wall_s']:5.0f}"
    )


def _median(values) -> float:
    xs = [x for x in values if x is not None]
    return float(np.median(xs)) if xs else float("nan")


def _f(v, width: int) -> str:
    """A rate, or '-' when no episode could be judged."""
    return f"{'-':>{width}s}" if v is None else f"{v:{width}.2f}"


def _x(v, width: int) -> str:
    return f"{'-':>{width - 1}s}x" if v is None else f"{v:{width - 1}.1f}x"


if __name__ == "__main__":
    sys.exit(main())
