"""``affordlake survey next``: the lake's episodes to ask people about next, chosen by a strategy.

Eligible: episodes of the lake in the model's action frame, not in the
held-out set, with fewer than ``cap`` answers (every answer counts towards the
cap: each was paid for). Label uncertainty uses the answers that passed the
quality checks. Model uncertainty uses the model's per-label SVMs on the
combined features (action and effect), as ``predict`` does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from affordlake.active.strategies import choose
from affordlake.atomic import write_text
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.models.features import FEATURE_SETS
from affordlake.models.predict import check_vocabulary, load_model
from affordlake.schemas.action_frame import action_frame_of
from affordlake.schemas.strategy_names import (
    DECISION_STRATEGIES,
    DEFAULT_CAP,
    DEFAULT_DIVERSITY,
    DEFAULT_STRATEGY,
    check_strategy,
)
from affordlake.survey.selection_file import Pick, Selection
from affordlake.tables import lake_state, read_table


def read_episode_ids(path: Path | str) -> list[str]:
    """A file of episode ids, one a line (blank lines and ``#`` comments skipped)."""
    path = Path(path)
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise AffordlakeError(f"{path}: cannot read it ({exc})") from None
    ids = []
    for line in lines:
        text = line.split("#", 1)[0].strip()
        if text:
            ids.append(text)
    return ids


def write_episode_ids(path: Path | str, ids: list[str]) -> None:
    """The pair of ``read_episode_ids`` (atomically)."""

    write_text(Path(path), "".join(f"{e}\n" for e in ids))


def answer_tallies(lake: Lake, episode_ids: list[str], labels: list[str]):
    """(answers per episode, answers that passed checks, (episodes, labels) ticks among those)."""

    index = {e: i for i, e in enumerate(episode_ids)}
    col = {label: j for j, label in enumerate(labels)}
    answers = np.zeros(len(episode_ids), int)
    passed = np.zeros(len(episode_ids), int)
    ticked = np.zeros((len(episode_ids), len(labels)), int)
    table = read_table(lake, "responses", ["episode_id", "valid_labels", "passed_quality_checks"])
    for row in table.to_pylist():
        i = index.get(row["episode_id"])
        if i is None:
            continue
        answers[i] += 1
        if row["passed_quality_checks"]:
            passed[i] += 1
            for label in row["valid_labels"]:
                if label in col:
                    ticked[i, col[label]] += 1
    return answers, passed, ticked


def lake_episodes(lake: Lake):
    """(ids, object ids, (n, 13) combined features, action frames) of every lake episode, by id."""

    names = list(FEATURE_SETS["combined"])
    table = read_table(lake, "episodes", ["episode_id", "object_id", "sim_params", *names])
    table = table.sort_by("episode_id")
    ids = [str(e) for e in table.column("episode_id").to_pylist()]
    objects = [str(o) for o in table.column("object_id").to_pylist()]
    X = np.column_stack(
        [np.asarray(table.column(c).to_numpy(zero_copy_only=False), float) for c in names]
    ) if ids else np.zeros((0, len(names)))  # fmt: skip
    frames = {s: action_frame_of(s, f"{lake.root}: episodes.sim_params") for s in
              set(table.column("sim_params").to_pylist())}  # fmt: skip
    return ids, objects, X, [frames[s] for s in table.column("sim_params").to_pylist()]


def next_episodes(
    lake_root: Path | str,
    model_dir: Path | str,
    n: int,
    strategy: str = DEFAULT_STRATEGY,
    seed: int = 0,
    cap: int = DEFAULT_CAP,
    held_out: list[str] | None = None,
    diversity: float = DEFAULT_DIVERSITY,
) -> Selection:
    """The ``n`` episodes to ask about next (fewer when fewer are eligible)."""

    check_strategy(strategy, "--strategy")
    if n < 1:
        raise AffordlakeError(f"--n must be >= 1, not {n}")
    if cap < 1:
        raise AffordlakeError(f"--cap must be >= 1, not {cap}")
    if not 0 <= diversity <= 1:
        raise AffordlakeError(f"--diversity must be in [0, 1], not {diversity}")
    lake = Lake.of(lake_root)
    model = load_model(model_dir)
    check_vocabulary(model, lake.root)
    state = lake_state(lake)
    ids, objects, X, frames = lake_episodes(lake)
    if not ids:
        raise AffordlakeError(f"{lake.root}: no episodes (run `affordlake ingest episodes`)")
    held = set(held_out or ())
    unknown = sorted(held - set(ids))
    if unknown:
        raise AffordlakeError(
            f"--held-out: episode {unknown[0]!r} is not in {lake.root}"
            + (f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else "")
        )
    answers, passed, ticked = answer_tallies(lake, ids, model.labels)
    in_frame = np.array(
        [f == model.action_frame and e not in held for e, f in zip(ids, frames, strict=True)], bool
    )
    rows = np.flatnonzero(in_frame)  # the evidence; the eligible among them are under the cap
    eligible = answers[rows] < cap
    decisions = (
        model.decision_values(X[rows], "combined")
        if strategy in DECISION_STRATEGIES and eligible.any()
        else np.zeros((len(rows), len(model.labels)))
    )
    chosen, score = choose(
        strategy, decisions, passed[rows], ticked[rows], X[rows], n, seed, diversity, eligible
    )
    picks = [
        Pick(
            episode_id=ids[rows[i]],
            object_id=objects[rows[i]],
            score=round(float(score[i]), 6),
            strategy=strategy,
            answer="first" if answers[rows[i]] == 0 else "another",
            answers=int(answers[rows[i]]),
        )
        for i in chosen
    ]
    provenance = {
        "model": {
            "path": str(model_dir),
            "training_rows_sha256": model.info["lake"]["training_rows_sha256"],
            "labels": model.labels,
        },
        "lake": {"path": str(lake.root), **state.to_json()},
        "held_out": {"episodes": len(held), "ids_sha256": _ids_sha256(sorted(held))},
    }
    return Selection(
        strategy=strategy,
        seed=seed,
        cap=cap,
        diversity=diversity,
        eligible=int(eligible.sum()),
        episodes=picks,
        provenance=provenance,
    )


def _ids_sha256(ids: list[str]) -> str:
    import hashlib

    return hashlib.sha256("\n".join(ids).encode()).hexdigest()


def format_selection(selection: Selection) -> str:
    """What ``survey next`` prints: one line per episode, then what it was chosen from."""
    lines = [f"{'rank':>4}  {'episode':28s} {'score':>8}  answer (had)"]
    for rank, p in enumerate(selection.episodes, 1):
        lines.append(f"{rank:4d}  {p.episode_id:28s} {p.score:8.4f}  {p.answer} ({p.answers})")
    lines.append(
        f"{len(selection.episodes)} of {selection.eligible} eligible episodes by"
        f" {selection.strategy} (seed {selection.seed}, cap {selection.cap} answers,"
        f" {selection.provenance['held_out']['episodes']} held out),"
        f" selection {selection.selection_id}"
    )
    return "\n".join(lines)
