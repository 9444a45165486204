"""``affordlake demo``: the whole pipeline on the embedded default, end to end."""

from __future__ import annotations

import argparse


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="run the pipeline end to end on the embedded default")
    p.add_argument("--lake", default="demo-lake", help="lake folder to create or resume")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    raise NotImplementedError
