"""``affordlake demo``: the whole pipeline on the embedded default, end to end.

Simulate episodes of the 9 catalog objects, ingest them, let the simulated
crowd label them, run every query, draw the paper's figures, measure
agreement, train the labeling functions, choose the next episodes to ask
about, and build and verify a release of the lake. Each step resumes: re-running the demo on the same lake adds
nothing and re-prints the summary.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from affordlake.errors import AffordlakeError

# The embedded default: 9 objects x 10 episodes, labelled by ~448 simulated answers
# (the paper's count), so Dawid-Skene has episodes with >= 3 answers.
EPISODES_PER_OBJECT = 10
RESPONSES = 448
SUMMARY_ROWS = 12
RELEASE_VERSION = "1.0.0"
NEXT_ROUND = 5  # episodes `survey next` picks in the demo


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "demo",
        help="run the pipeline end to end on the embedded default",
        description="Simulate, ingest, label (simulated crowd), query and plot, into one lake.",
    )
    p.add_argument("--lake", default="demo-lake", help="lake folder to create or resume")
    p.add_argument(
        "--episodes-per-object",
        type=int,
        default=EPISODES_PER_OBJECT,
        help="episodes simulated of each of the 9 objects",
    )
    p.add_argument(
        "--responses", type=int, default=RESPONSES, help="simulated answers (paper: 448)"
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the episodes and of the crowd")
    p.add_argument(
        "--workers",
        type=int,
        default=min(2, os.cpu_count() or 1),
        help="simulation worker processes",
    )
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from rich.console import Console

    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.lake import Lake
    from affordlake.sim_logger.batch import simulate
    from affordlake.survey.agreement import agreement_report, format_report
    from affordlake.survey.crowd import simulate_crowd
    from affordlake.survey.crowd_stats import format_stats

    console = Console()
    lake = Path(args.lake)
    reports = lake / "reports"

    console.rule("1. simulate episodes (PyBullet, MCAP + MP4)")
    batch = simulate(
        lake, episodes_per_object=args.episodes_per_object, seed=args.seed, workers=args.workers
    )
    console.print(
        f"{len(batch.finished)} simulated, {len(batch.skipped)} already there,"
        f" {len(batch.failed)} failed"
    )
    for episode_id, reason in batch.failed:
        console.print(f"  failed {episode_id}: {reason}", markup=False)

    console.rule("2. ingest episodes into Parquet")
    print(ingest_episodes(lake).summary())

    console.rule("3. labels from a simulated crowd (a stand-in for people)")
    crowd = simulate_crowd(lake, responses=args.responses, seed=args.seed)
    print(f"{crowd.accepted} new responses ingested from {crowd.path}")
    print(format_stats(crowd.stats))

    console.rule("4. label analysis in SQL (queries/*.sql)")
    _print_queries(lake, reports)

    console.rule("5. agreement between answers")
    print(format_report(agreement_report(lake, out=reports / "agreement.csv"), per_episode=False))
    print(f"per-episode majority vote and Dawid-Skene: {reports / 'agreement.csv'}")

    console.rule("6. labeling functions (models/: Fig. 9, Table III)")
    model_dir, report_html = _train_and_report(lake, args.seed)

    console.rule("7. the next episodes to ask people about (survey next, one round)")
    _next_round(lake, model_dir, args.seed)

    console.rule("8. a dataset release of the lake (BagIt + Hugging Face + Croissant), verified")
    release = _release(lake)
    from affordlake.release.lerobot import demo_export  # issue 19: the LeRobot v3.0 export

    demo_export(lake)

    first = Lake(lake).episode_files()[0]
    console.rule("where things are")
    print(f"lake:     {lake}/  (tables/, episodes/, videos/, meta/info.json)")
    print(f"reports:  {reports}/  (every query as CSV, Figs. 5-8 as PNG and SVG)")
    print(f"an episode in Rerun:  .venv/bin/rerun {first}")
    print(f"release:  {release}/  (verify: .venv/bin/affordlake release verify {release})")
    print(
        f"view one with its arm, object and labels:  .venv/bin/affordlake view {first.stem}"
        f" --lake {release} --model {model_dir}"
    )
    print(f'ad-hoc SQL:           .venv/bin/affordlake sql --lake {lake} "SELECT * FROM episodes"')
    print(f"model:    {model_dir}/  (skops models, model.json, metrics.json, README.md)")
    print(f"report:   {report_html}")
    return 1 if batch.failed else 0


def _train_and_report(lake: Path, seed: int) -> tuple[Path, Path]:
    """`affordlake train` then `affordlake report` on the demo lake (step 6)."""
    from affordlake.models.report import write_report
    from affordlake.models.train import TrainParams, train

    model_dir = lake / "model"
    result = train(lake, model_dir, TrainParams(seed=seed))
    print(result.summary())
    html, _ = write_report(lake, model_dir, lake / "reports" / "results")
    print(f"results report: {html}")
    return model_dir, html


def _next_round(lake: Path, model_dir: Path, seed: int) -> None:
    """One round of `affordlake survey next` with the demo's model (no new answers are made).

    ``lmu``, not the default ``balanced`` (which ranks by answer counts first: every demo
    episode has about 5), so the round shows the model's scores.
    """
    from affordlake.active.next_round import format_selection, next_episodes
    from affordlake.survey.selection_file import write_selection

    selection = next_episodes(lake, model_dir, NEXT_ROUND, strategy="lmu", seed=seed)
    print(format_selection(selection))
    out = write_selection(lake / "reports" / "next-round.json", selection)
    print(
        f"selection: {out} (answer it with `affordlake survey simulate --lake {lake}"
        f" --episodes-from {out}`, `survey serve --queue` or `survey hit --episodes-from`)"
    )


def _release(lake: Path) -> Path:
    """Build ``LAKE/releases/<version>`` once (a rerun reuses it) and verify it."""
    import shutil

    from affordlake.lake import Lake
    from affordlake.release.build import build_release, read_release_state
    from affordlake.release.verify import verify_release
    from affordlake.tables import lake_state

    out = lake / "releases" / f"affordlake-demo-{RELEASE_VERSION}"
    info = out / "release.json"
    if info.exists() and read_release_state(info) != lake_state(Lake(lake)):
        shutil.rmtree(out)  # the demo's own release of an older state of the lake
    if not out.exists():
        result = build_release(lake, out, RELEASE_VERSION)
        print(f"built {out}: {result.episodes} episodes, {result.payload_files} payload files")
    report = verify_release(out)
    print(report.text())
    if not report.ok:
        raise AffordlakeError(f"{out}: the release does not verify")
    return out


def _print_queries(lake: Path, reports: Path) -> None:
    """Every query's result written to ``reports/``; a readable excerpt of each printed."""
    import pyarrow as pa
    import pyarrow.compute as pc

    from affordlake.queries.all_outputs import run_all, write_report
    from affordlake.queries.named_queries import list_queries
    from affordlake.queries.output import format_text, to_wide

    results = run_all(lake)
    write_report(lake, reports, results=results)
    for query in list_queries():
        table = results[query.name]
        print(f"\n== {query.name}: {query.summary} ({table.num_rows} rows)")
        if query.matrix_value:
            table = to_wide(table.select(["a", "b", query.matrix_value]), query.matrix_value)
        elif query.name == "hierarchy":
            table = table.filter(pc.field("relation") != "none")
        elif query.name == "label_frequencies":
            # canonical and valid counts side by side, one row per label (Fig. 5b, 5c)
            given = table.filter(pc.field("kind") != "freeform")
            given = pa.table({"a": given["label"], "b": given["kind"], "count": given["count"]})
            table = to_wide(given, "count")
            table = table.rename_columns(["label", *table.column_names[1:]])
        elif table.num_rows > SUMMARY_ROWS:
            print(f"(first {SUMMARY_ROWS}; all in {reports / query.name}.csv)")
            table = table.slice(0, SUMMARY_ROWS)
        if query.name == "training_set":
            table = table.select(table.column_names[:8])
        rounded = {
            name: pc.round(col, 2) if pa.types.is_floating(col.type) else col
            for name, col in zip(table.column_names, table.columns, strict=True)
        }
        print(format_text(pa.table(rounded)))
