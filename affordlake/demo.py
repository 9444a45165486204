"""``affordlake demo``: the whole pipeline on the embedded default, end to end.

Simulate episodes of the 9 catalog objects, ingest them, let the simulated
crowd label them, run every query, draw the paper's figures and measure
agreement. Each step resumes: re-running the demo on the same lake adds
nothing and re-prints the summary.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

# The embedded default: 9 objects x 10 episodes, labelled by ~448 simulated answers
# (the paper's count), so Dawid-Skene has episodes with >= 3 answers.
EPISODES_PER_OBJECT = 10
RESPONSES = 448
SUMMARY_ROWS = 12


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo",
        help="run the pipeline end to end on the embedded default",
        description="Simulate, ingest, label (simulated crowd), query and plot, into one lake.",
    )
    p.add_argument("--lake", default="demo-lake", help="lake folder to create or resume")
    p.add_argument("--episodes-per-object", type=int, default=EPISODES_PER_OBJECT)
    p.add_argument("--responses", type=int, default=RESPONSES)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.queries.catalog import list_queries
    from affordlake.queries.connection import connect
    from affordlake.queries.output import format_text
    from affordlake.queries.plots import write_plots
    from affordlake.queries.runner import run_query
    from affordlake.sim_logger.batch import simulate
    from affordlake.survey.agreement import agreement_report, format_report
    from affordlake.survey.crowd import simulate_crowd
    from affordlake.survey.crowd_stats import format_stats

    console = Console()
    lake = Path(args.lake)

    console.rule("1. simulate episodes (PyBullet, MCAP + MP4)")
    batch = simulate(
        lake, episodes_per_object=args.episodes_per_object, seed=args.seed, workers=args.workers
    )
    console.print(
        f"{len(batch.finished)} simulated, {len(batch.skipped)} already there,"
        f" {len(batch.failed)} failed"
    )
    for episode_id, reason in batch.failed:
        console.print(f"  failed {episode_id}: {reason}")

    console.rule("2. ingest episodes into Parquet")
    console.print(ingest_episodes(lake).summary())

    console.rule("3. labels from a simulated crowd (a stand-in for people)")
    crowd = simulate_crowd(lake, responses=args.responses, seed=args.seed)
    console.print(f"{crowd.accepted} new responses ingested from {crowd.path}")
    console.print(format_stats(crowd.stats), highlight=False, markup=False)

    console.rule("4. label analysis in SQL (queries/*.sql)")
    con = connect(lake)
    for query in list_queries():
        table = run_query(lake, query.name, con=con)
        console.print(f"[bold]{query.name}[/bold] ({table.num_rows} rows): {query.summary}")
        console.print(format_text(table.slice(0, SUMMARY_ROWS)), highlight=False, markup=False)
        if table.num_rows > SUMMARY_ROWS:
            console.print(f"  ... {table.num_rows - SUMMARY_ROWS} more rows")

    console.rule("5. agreement between answers")
    console.print(format_report(agreement_report(lake)), highlight=False, markup=False)

    console.rule("6. figures")
    plots = write_plots(lake, "all", lake / "plots")
    console.print(f"{len(plots)} files in {lake / 'plots'}")

    first = sorted(lake.glob("episodes/*/*.mcap"))[0]
    console.rule("where things are")
    console.print(f"lake:      {lake}/ (tables/, episodes/, videos/, meta/info.json)")
    console.print(f"open one episode in Rerun:  .venv/bin/rerun {first}")
    console.print(f'ad-hoc SQL:  .venv/bin/affordlake sql --lake {lake} "SELECT * FROM episodes"')
    return 1 if batch.failed else 0
