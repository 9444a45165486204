"""``affordlake survey next`` (registered by affordlake.cli; models load inside the handler)."""

from __future__ import annotations

import argparse
from pathlib import Path

from affordlake.cli_args import add_lake, add_summary, print_summary, subcommands
from affordlake.schemas.strategy_names import (
    DEFAULT_CAP,
    DEFAULT_DIVERSITY,
    DEFAULT_STRATEGY,
    STRATEGIES,
)


def register(subparsers: argparse._SubParsersAction) -> None:
    """``survey next``, added to the ``survey`` group that survey.commands made."""
    sub = subcommands(subparsers.choices["survey"])
    p = sub.add_parser(
        "next",
        help="choose the episodes to ask people about next (active labeling)",
        description="Score the lake's episodes by a strategy and write the N to ask about"
        " next: a selection file that `survey serve --queue`, `survey hit --episodes-from`"
        " and `survey simulate --episodes-from` take.",
    )
    add_lake(p)
    p.add_argument(
        "--model", type=Path, required=True, metavar="DIR", help="a model folder `train` wrote"
    )
    p.add_argument("--n", type=int, required=True, metavar="N", help="episodes to choose")
    p.add_argument(
        "--strategy",
        choices=STRATEGIES,
        default=DEFAULT_STRATEGY,
        help="balanced (the default: fewest answers first, then the episodes whose labels their"
        " own and similar episodes' answers leave least certain; docs/active-labeling.md),"
        " random (uniform), margin (model uncertainty), lmu (label and model uncertainty)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the random draw (the random strategy; ties elsewhere)",
    )
    p.add_argument(
        "--cap",
        type=int,
        default=DEFAULT_CAP,
        metavar="K",
        help="episodes with K answers or more are not chosen",
    )
    p.add_argument(
        "--held-out",
        type=Path,
        metavar="FILE",
        default=None,
        help="episode ids, one a line, never chosen (an evaluation set)",
    )
    p.add_argument(
        "--diversity",
        type=float,
        default=DEFAULT_DIVERSITY,
        metavar="W",
        help="0..1: how much similarity to an episode already chosen lowers a score"
        " (margin, lmu; 0: plain top N)",
    )
    p.add_argument(
        "--out", type=Path, metavar="FILE", default=None, help="write the selection here (JSON)"
    )
    add_summary(p)
    p.set_defaults(func=_next)


def _next(args: argparse.Namespace) -> int:
    from affordlake.active.next_round import format_selection, next_episodes, read_episode_ids
    from affordlake.survey.selection_file import write_selection

    held = read_episode_ids(args.held_out) if args.held_out else []
    selection = next_episodes(
        args.lake,
        args.model,
        args.n,
        strategy=args.strategy,
        seed=args.seed,
        cap=args.cap,
        held_out=held,
        diversity=args.diversity,
    )
    text = format_selection(selection)
    if args.out is not None:
        write_selection(args.out, selection)
        text += f"\nwrote {args.out}"
    data = {**selection.body(), "selection_id": selection.selection_id, "out": args.out}
    print_summary(args, text, data)
    return 0
