"""CLI subcommands of models/: ``train``, ``predict``, ``select-action``, ``report``.

Registered by affordlake.cli; scikit-learn, skops and matplotlib load inside
the handlers, so ``affordlake --help`` stays fast.
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

from affordlake.cli_args import (
    add_format,
    add_lake,
    add_quality_policy,
    add_summary,
    print_summary,
)
from affordlake.schemas.quality_policy import DEFAULT_QUALITY_POLICY, QUALITY_POLICIES

PREDICT_FORMATS = ("table", "json")


def _model_dir(text: str) -> Path:
    path = Path(text)
    if not (path / "model.json").is_file():
        raise argparse.ArgumentTypeError(f"{path}: not a model folder (no model.json)")
    return path


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "train",
        help="cross-validate and fit the labeling functions (Fig. 9, Table III)",
        description="Train per-label SVMs and canonical-label classifiers from the lake's"
        " training_set query; write skops models, model.json, metrics.json and a model card.",
    )
    add_lake(p)
    p.add_argument("--out", type=Path, required=True, metavar="DIR", help="model folder to write")
    p.add_argument("--labels", type=int, default=7, metavar="K", help="K most common labels (7)")
    p.add_argument(
        "--seed", type=int, default=0, metavar="N", help="seed of the folds and permutations"
    )
    p.add_argument(
        "--permutations",
        type=int,
        default=None,
        metavar="N",
        help="label permutations per p-value (default 49, p >= 0.02; 999 reaches p = 0.001)",
    )
    p.add_argument(
        "--action-type",
        default=None,
        metavar="TYPE",
        help="train on the episodes of this action primitive only (line, poke, sweep, grasp or"
        " a registered one), its parameters as the action features (default: the lake's one"
        " type; a lake of several needs it)",
    )
    add_quality_policy(
        p,
        QUALITY_POLICIES,
        DEFAULT_QUALITY_POLICY,
        "the answers trained on (the other policy's Fig. 9 and Table III go in metrics.json too)",
    )
    add_summary(p)
    p.set_defaults(func=_train)

    p = subparsers.add_parser(
        "predict",
        help="P(label | action, effect) for every modelled label, and l_best",
        description="Calibrated label probabilities of one action and effect (Eqs. 3-4).",
    )
    p.add_argument(
        "--model", type=_model_dir, required=True, metavar="DIR", help="a folder train wrote"
    )
    add_lake(p, required=False)
    p.add_argument("--episode", metavar="ID", help="an episode of --lake")
    p.add_argument(
        "--action",
        metavar="A1,A2,...",
        help="the model's action features (model.json features.actions, in its action"
        " frame): a line's x0,y0,z0,xf,yf,zf in metres, a grasp's xg,yg,zg,yaw,lift_m, ..."
        " (a negative first number: --action=-0.1,...)",
    )
    p.add_argument("--effect", metavar="dx,dy,dz,qx,qy,qz,qw", help="metres, unit quaternion")
    p.add_argument(
        "--features",
        choices=("actions", "effects", "combined"),
        default="combined",
        help="which feature set's models (default combined: P(l | a, e))",
    )
    add_format(p, PREDICT_FORMATS)
    p.set_defaults(func=_predict)

    p = subparsers.add_parser(
        "select-action",
        help="choose actions likely to get a label (inverting the labeling function)",
        description="Search the action box (cross-entropy method) for actions whose effect"
        " e(a) gets the label: --search sim simulates e(a) in PyBullet with the lake's"
        " sim_params and scores it by P(label | e); --search model predicts e(a) with a"
        " forward model learned from the lake's episodes and scores P(label | a, e(a));"
        " --search auto picks by the lake's size. --verify simulates the chosen"
        " actions on episode seeds apart from the lake's and the search's.",
    )
    p.add_argument(
        "--model", type=_model_dir, required=True, metavar="DIR", help="a folder train wrote"
    )
    add_lake(p)
    p.add_argument("--object", required=True, metavar="ID", help="object id, e.g. 025_mug")
    p.add_argument("--label", required=True, metavar="L", help="the label to get")
    p.add_argument("--n", type=int, default=5, help="actions to print (and verify)")
    p.add_argument("--seed", type=int, default=0, help="seed of the search (and simulation)")
    p.add_argument("--verify", action="store_true", help="simulate the chosen actions")
    p.add_argument(
        "--trials", type=int, default=None, help="simulated episodes per action (default 4)"
    )
    p.add_argument(
        "--search",
        choices=("auto", "model", "sim"),
        default="auto",
        help="sim: simulate candidate actions; model: a learned forward model; auto (default):"
        " sim below 1000 episodes of the model's type, else model (it says which)",
    )
    p.add_argument(
        "--rollouts",
        type=int,
        default=None,
        metavar="N",
        help="--search sim's budget of physics-only episodes (default 120: under a minute on"
        " 2 cores; none is written to the lake)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=min(2, os.cpu_count() or 1),
        metavar="N",
        help="rollout worker processes (default: 2, or 1 on a one-core machine)",
    )
    p.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="run the rollouts as Ray tasks: 'local' starts a local Ray, 'auto' joins this"
        " machine's cluster, HOST:PORT another's (needs affordlake[ray])",
    )
    add_format(p, PREDICT_FORMATS)
    p.set_defaults(func=_select)

    p = subparsers.add_parser(
        "report",
        help="results report (HTML + Markdown): dataset, Figs. 5-9, Tables II-III",
        description="One self-contained HTML page (figures inline) and a Markdown file.",
    )
    add_lake(p)
    p.add_argument(
        "--model", type=_model_dir, required=True, metavar="DIR", help="a folder train wrote"
    )
    p.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="folder for the HTML and Markdown"
    )
    add_quality_policy(
        p,
        QUALITY_POLICIES,
        None,
        "the answers the lake's tables and Figs. 5-8 count (default: the model's policy)",
    )
    p.set_defaults(func=_report)


def _train(args: argparse.Namespace) -> int:
    from affordlake.models.card import protocol_blocks
    from affordlake.models.train import N_PERMUTATIONS, TrainParams, train

    params = TrainParams(
        labels=args.labels,
        seed=args.seed,
        n_permutations=N_PERMUTATIONS if args.permutations is None else args.permutations,
        action_type=args.action_type,
        quality_policy=args.quality_policy,
    )
    result = train(args.lake, args.out, params, progress=not args.quiet)
    m = result.metrics
    data = {
        "out": result.out,
        "labels": result.info["labels"],
        "training_rows": result.info["lake"]["training_rows"],
        "action_frame": result.info["action_frame"],
        "quality_policy": result.info["quality_policy"],
        "macro_auroc": {
            name: {s: block[s]["macro_auroc"] for s in ("actions", "effects", "combined")}
            for name, block in protocol_blocks(m)
        },
    }
    print_summary(args, result.summary(), data)
    return 0


def _predict(args: argparse.Namespace) -> int:
    from affordlake.errors import AffordlakeError
    from affordlake.models.features import EFFECT_FEATURES, parse_vector
    from affordlake.models.predict import check_vocabulary, episode_features, load_model

    model = load_model(args.model)
    if args.episode:
        if args.action or args.effect:
            raise AffordlakeError("give --episode (with --lake) or --action and --effect, not both")
        if not args.lake:
            raise AffordlakeError("--episode needs --lake DIR")
        check_vocabulary(model, args.lake)
        action, effect, _ = episode_features(args.lake, args.episode, model.action_frame, model)
    elif args.action and args.effect:
        option = "--action" if model.action_type == "line" else f"--action ({model.action_type})"
        action = parse_vector(args.action, model.action_features, option)
        effect = parse_vector(args.effect, EFFECT_FEATURES, "--effect")
    else:
        raise AffordlakeError("give --episode ID --lake DIR, or both --action and --effect")
    probs = {k: float(v[0]) for k, v in model.probabilities(action, effect, args.features).items()}
    best = model.best_label(probs)
    if args.format == "json":
        out = {"probabilities": probs, "best": best, "feature_set": args.features}
        if args.episode:
            out["episode_id"] = args.episode
        print(json.dumps(out, indent=1))
        return 0
    for label in sorted(probs, key=lambda k: -probs[k]):
        print(f"{label:10s} {probs[label]:.3f}{'   <- l_best' if label == best else ''}")
    return 0


def _select(args: argparse.Namespace) -> int:
    from affordlake.models.select import format_selection, select_action

    result = select_action(
        args.model,
        args.lake,
        args.object,
        args.label,
        n=args.n,
        seed=args.seed,
        verify=args.verify,
        trials=args.trials,
        progress=args.format != "json",
        search=args.search,
        rollouts=args.rollouts,
        workers=args.workers,
        ray_address=args.ray,
    )
    if args.format == "json":
        print(json.dumps(result, indent=1))
    else:
        print(format_selection(result))
    return 0


def _report(args: argparse.Namespace) -> int:
    from affordlake.models.report import write_report

    html, md = write_report(args.lake, args.model, args.out, args.quality_policy)
    print(f"report: {html}")
    print(f"markdown: {md}")
    return 0
