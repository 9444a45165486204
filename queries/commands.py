"""CLI subcommands of this part: ``query``, ``sql`` and ``plot``.

Registered by affordlake.cli; nothing heavy is imported at module level (duckdb,
pyarrow, matplotlib load inside the handlers), so ``affordlake --help`` stays fast.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from affordlake.cli_args import add_format, add_lake, add_quality_policy, required_lake
from affordlake.errors import AffordlakeError
from affordlake.queries.named_queries import FIGURES
from affordlake.schemas.quality_policy import QUALITY_POLICIES


def _param(text: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    return key.strip(), value


def _params(args: argparse.Namespace) -> dict[str, str]:
    """``--param`` pairs, and ``--quality-policy`` as the quality_policy parameter."""
    params = dict(args.param or [])
    if args.quality_policy is not None:
        given = params.setdefault("quality_policy", args.quality_policy)
        if given != args.quality_policy:
            raise AffordlakeError(
                f"--quality-policy {args.quality_policy} and --param quality_policy={given}:"
                " give one"
            )
    return params


def _add_params(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--param",
        action="append",
        type=_param,
        metavar="KEY=VALUE",
        help="set a query parameter (repeatable)",
    )
    add_quality_policy(
        p, QUALITY_POLICIES, None, "which answers the query counts (default the query's: paper)"
    )


def _connection(args: argparse.Namespace):
    """A connection at ``--snapshot`` (None: the runner connects to the latest)."""
    if args.snapshot is None:
        return None
    from affordlake.queries.connection import connect

    return connect(required_lake(args), snapshot=args.snapshot)


def _output_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--snapshot",
        type=int,
        metavar="N",
        help="read the lake as of snapshot N (time travel; `affordlake lake snapshots`)",
    )
    add_format(p)
    p.add_argument("--out", type=Path, help="write to FILE (atomically) instead of stdout")


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add ``query``, ``plot`` and ``sql``."""
    p = subparsers.add_parser(
        "query",
        help="run a named label-analysis query (queries/*.sql) on a lake",
        description="Run a named query of queries/*.sql on the lake's tables. "
        "`affordlake query --list` shows the queries and their parameters.",
    )
    p.add_argument("name", nargs="?", help="query name (see --list)")
    add_lake(p, required=False)
    p.add_argument(
        "--list", action="store_true", help="list the queries, their parameters and defaults"
    )
    _add_params(p)
    p.add_argument(
        "--wide", action="store_true", help="matrix queries: one row per a, one column per b"
    )
    p.add_argument(
        "--show-sql", action="store_true", help="print the query's SQL instead of running it"
    )
    _output_options(p)
    p.set_defaults(func=run_query_command)

    p = subparsers.add_parser(
        "plot",
        help="plot label frequencies, co-occurrence, CP and the label hierarchy (PNG and SVG)",
        description="Figures of the paper's Sec. V-B from a lake: label_frequencies (Fig. 5), "
        "cooccurrence (Fig. 6), cp_matrix (Fig. 7), hierarchy (Fig. 8) or all.",
    )
    p.add_argument("name", choices=(*FIGURES, "all"), help="which figure (all: every one)")
    add_lake(p)
    p.add_argument("--out", type=Path, required=True, help="folder for NAME.png and NAME.svg")
    _add_params(p)
    p.add_argument(
        "--thresholds",
        default="0.5,0.7",
        help="hierarchy: the two CP thresholds t to draw, comma-separated (default 0.5,0.7)",
    )
    p.set_defaults(func=run_plot_command)

    p = subparsers.add_parser(
        "sql",
        help="ad-hoc DuckDB SQL on the lake's tables (one view per table)",
        description="Run SQL on an in-memory DuckDB with one view per lake table "
        "(episodes, responses, response_labels, labels, participants, objects, ...).",
    )
    p.add_argument("query", help='the SQL, e.g. "SELECT count(*) FROM episodes"')
    add_lake(p)
    _output_options(p)
    p.set_defaults(func=run_sql_command)


def _print_list() -> None:
    from affordlake.queries.named_queries import list_queries

    for q in list_queries():
        print(f"{q.name}{'  [matrix: --wide]' if q.matrix_value else ''}")
        print(f"    {q.summary}")
        for prm in q.params:
            default = prm.default if isinstance(prm.default, str) else str(prm.default).lower()
            print(f"    --param {prm.name}={default}  ({prm.type.lower()}) {prm.description}")


def run_query_command(args: argparse.Namespace) -> int:
    if args.list:
        _print_list()
        return 0
    if not args.name:
        raise AffordlakeError("query: give a query NAME or --list")
    from affordlake.queries.named_queries import get_query

    query = get_query(args.name)
    if args.show_sql:
        print(query.sql, end="")
        return 0
    from affordlake.queries.output import emit, to_wide
    from affordlake.queries.runner import run_query

    params = _params(args)
    if "quality_policy" in params and not any(p.name == "quality_policy" for p in query.params):
        raise AffordlakeError(f"query {args.name} has no quality policy (it counts no answers)")
    table = run_query(required_lake(args), args.name, params, con=_connection(args))
    if args.wide:
        if not query.matrix_value:
            raise AffordlakeError(
                f"query {args.name} is not a matrix; --wide is for matrix queries"
            )
        table = to_wide(table, query.matrix_value)
    emit(table, args.format, args.out)
    return 0


def run_sql_command(args: argparse.Namespace) -> int:
    from affordlake.queries.output import emit
    from affordlake.queries.runner import run_sql

    emit(run_sql(args.lake, args.query, con=_connection(args)), args.format, args.out)
    return 0


def run_plot_command(args: argparse.Namespace) -> int:
    from affordlake.queries.plots import write_plots

    try:
        thresholds = tuple(float(t) for t in args.thresholds.split(","))
    except ValueError:
        raise AffordlakeError(
            f"--thresholds {args.thresholds!r}: expected numbers like 0.5,0.7"
        ) from None
    written = write_plots(args.lake, args.name, args.out, _params(args), thresholds)
    for path in written:
        print(path)
    return 0
