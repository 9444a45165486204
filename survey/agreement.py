"""``affordlake survey agreement``: how much people agree, and one label per episode.

Krippendorff's alpha (nominal) on the canonical label and on each valid label
(ticked or not), over episodes with at least two answers that passed the
quality checks; per episode, the majority canonical label and, where it has
at least three answers, the Dawid-Skene estimate (which weighs each
participant by how consistent they are with the others).
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa

from affordlake.atomic import write_csv
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.queries.connection import add_label_rank, add_quality, connect
from affordlake.queries.runner import run_query
from affordlake.schemas.quality_policy import DEFAULT_QUALITY_POLICY
from affordlake.survey.dawid_skene import dawid_skene
from affordlake.survey.shown_vocabulary import load_labels

MIN_FOR_ALPHA = 2
MIN_FOR_DAWID_SKENE = 3


@dataclass
class EpisodeLabel:
    episode_id: str
    responses: int
    majority: str
    majority_share: float
    tie: bool
    dawid_skene: str | None
    dawid_skene_p: float | None
    valid_majority: list[str]  # labels ticked by more than half of the answers


@dataclass
class AgreementReport:
    source: str | None
    responses: int
    episodes: int  # episodes with >= 2 answers (the ones alpha is computed on)
    alpha_canonical: float | None
    alpha_valid: dict[str, float | None]
    per_episode: list[EpisodeLabel] = field(default_factory=list)
    sources: dict[str, int] = field(default_factory=dict)  # answers per source

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=1)


def _alpha(value_counts: np.ndarray) -> float | None:
    """Nominal alpha from units x values counts; None where it is undefined (one value only)."""
    import krippendorff

    if value_counts.shape[0] == 0 or (value_counts.sum(axis=0) > 0).sum() < 2:
        return None
    value = float(krippendorff.alpha(value_counts=value_counts, level_of_measurement="nominal"))
    return None if np.isnan(value) else value


def _responses(lake: Lake, source: str | None) -> list[dict]:

    return passing_answers(connect(lake), source)


def passing_answers(
    con, source: str | None = None, quality_policy: str = DEFAULT_QUALITY_POLICY
) -> list[dict]:
    """The rows :func:`agreement` takes, from any DuckDB connection with ``responses``,
    ``response_labels`` and ``judged_responses`` (a lake's views, or a release's tables):
    the answers ``quality_policy`` keeps with a canonical label and an episode."""
    sql = (
        "SELECT r.response_id, r.episode_id, r.participant_id, r.canonical_label, r.source,"
        " coalesce((SELECT list(l.label) FROM response_labels l"
        "  WHERE l.response_id = r.response_id), []) AS valid"
        " FROM judged_responses(?) r WHERE r.passes AND r.canonical_label IS NOT NULL"
        " AND r.episode_id IS NOT NULL"
        + (" AND r.source = ?" if source else "")
        + " ORDER BY r.episode_id, r.response_id"
    )
    cur = con.execute(sql, [quality_policy, source] if source else [quality_policy])
    names = [d[0] for d in cur.description]
    return [dict(zip(names, row, strict=True)) for row in cur.fetchall()]


def _majority_vote(rows: list[dict], labels: list[str]) -> dict[str, dict]:
    """Episode id -> its ``episode_labels`` row: the lake's majority vote, run on these rows.

    The rows stand in for the lake's tables in an in-memory DuckDB, so the vote
    is the one ``queries/episode_labels.sql`` defines (strict majority of the
    answers; canonical ties go to the earlier label in survey order).
    """
    import duckdb

    ids = [f"r{i}" for i in range(len(rows))]
    con = duckdb.connect(":memory:")
    con.register(
        "responses",
        pa.table(
            {
                "response_id": ids,
                "episode_id": [r["episode_id"] for r in rows],
                "canonical_label": [r["canonical_label"] for r in rows],
                "passed_quality_checks": [True] * len(rows),
                "quality_reason": pa.nulls(len(rows), pa.string()),
            }
        ),
    )
    ticks = [(rid, lb) for rid, r in zip(ids, rows, strict=True) for lb in r["valid"]]
    con.register(
        "response_labels",
        pa.table(
            {"response_id": [t[0] for t in ticks], "label": [t[1] for t in ticks]},
            schema=pa.schema([("response_id", pa.string()), ("label", pa.string())]),
        ),
    )
    con.register("labels", pa.table({"label_id": labels, "label_order": list(range(len(labels)))}))
    con.register(
        "episodes",
        pa.table({"episode_id": pa.array([], pa.string()), "object_id": pa.array([], pa.string())}),
    )
    add_label_rank(con)
    add_quality(con)
    result = run_query(None, "episode_labels", {"passed_only": True}, con=con)
    return {r["episode_id"]: r for r in result.to_pylist()}


def agreement(rows: list[dict], labels: list[str], source: str | None = None) -> AgreementReport:
    """The report for answer rows (episode_id, participant_id, canonical_label, valid)."""
    by_episode: dict[str, list[dict]] = defaultdict(list)
    for row in rows:
        by_episode[row["episode_id"]].append(row)
    multi = sorted(e for e, rs in by_episode.items() if len(rs) >= MIN_FOR_ALPHA)
    index = {lb: i for i, lb in enumerate(labels)}
    canon = np.zeros((len(multi), len(labels)))
    for u, eid in enumerate(multi):
        for row in by_episode[eid]:
            canon[u, index[row["canonical_label"]]] += 1
    alpha_valid = {}
    for lb in labels:
        ticked = np.array(
            [[sum(lb in r["valid"] for r in by_episode[e]), 0] for e in multi], dtype=float
        ).reshape(-1, 2)
        ticked[:, 1] = [len(by_episode[e]) for e in multi] - ticked[:, 0]
        alpha_valid[lb] = _alpha(ticked)
    ds_rows = [
        (r["episode_id"], r["participant_id"], r["canonical_label"])
        for e, rs in by_episode.items()
        if len(rs) >= MIN_FOR_DAWID_SKENE
        for r in rs
    ]
    ds = dawid_skene(ds_rows, labels) if ds_rows else None
    majority = _majority_vote(rows, labels)
    per_episode = []
    for eid in sorted(by_episode):
        rs = by_episode[eid]
        voted = majority[eid]
        top = voted["canonical_votes"]
        in_ds = ds is not None and eid in ds.labels
        per_episode.append(
            EpisodeLabel(
                episode_id=eid,
                responses=len(rs),
                majority=voted["canonical_label"],
                majority_share=top / len(rs),
                tie=sum(n == top for n in Counter(r["canonical_label"] for r in rs).values()) > 1,
                dawid_skene=ds.labels[eid] if in_ds else None,
                dawid_skene_p=ds.posteriors[eid][ds.labels[eid]] if in_ds else None,
                valid_majority=voted["labels"],
            )
        )
    return AgreementReport(
        source=source,
        responses=len(rows),
        episodes=len(multi),
        alpha_canonical=_alpha(canon),
        alpha_valid=alpha_valid,
        per_episode=per_episode,
        sources=dict(Counter(r.get("source", "unknown") for r in rows)),
    )


def agreement_report(
    lake_root: Path | str, source: str | None = None, out: Path | str | None = None
) -> AgreementReport:
    """Agreement over the lake's responses (optionally one source); ``out``: per-episode CSV."""
    lake = Lake.of(lake_root)
    rows = _responses(lake, source)
    if not rows:
        raise AffordlakeError(
            f"{lake.root}: no responses{f' of source {source}' if source else ''}"
        )
    report = agreement(rows, [lb.label_id for lb in load_labels(lake)], source)
    if out is not None:
        rows = [
            asdict(ep) | {"valid_majority": ";".join(ep.valid_majority)}
            for ep in report.per_episode
        ]
        write_csv(Path(out), list(rows[0]), rows)
    return report


def _fmt(value: float | None) -> str:
    return "   n/a" if value is None else f"{value:6.3f}"


def format_report(report: AgreementReport, per_episode: bool = True) -> str:
    """The agreement summary; ``per_episode`` adds one line per episode."""
    lines = [
        f"{report.responses} responses{f' (source {report.source})' if report.source else ''};"
        f" {report.episodes} episodes with >= {MIN_FOR_ALPHA} answers",
        "sources: " + ", ".join(f"{s} {n}" for s, n in sorted(report.sources.items())),
        f"Krippendorff's alpha (nominal), canonical label: {_fmt(report.alpha_canonical)}",
        "Krippendorff's alpha (nominal), per valid label (ticked or not):",
    ]
    lines += [f"  {lb:<8} {_fmt(a)}" for lb, a in report.alpha_valid.items()]
    if per_episode:
        lines.append(
            f"  {'episode':<34} {'n':>3} {'majority':<9} {'share':>5} {'dawid-skene':<11} {'p':>5}"
        )
    for ep in report.per_episode if per_episode else ():
        ds = ep.dawid_skene or "-"
        p = f"{ep.dawid_skene_p:5.2f}" if ep.dawid_skene_p is not None else "    -"
        tie = "*" if ep.tie else " "
        lines.append(
            f"  {ep.episode_id:<34} {ep.responses:>3} {ep.majority:<8}{tie} {ep.majority_share:5.2f}"
            f" {ds:<11} {p}"
        )
    if "simulated" in report.sources:
        lines.insert(
            1, "NOTE: includes simulated answers (a stand-in for people, source=simulated)"
        )
    if per_episode and any(ep.tie for ep in report.per_episode):
        lines.append("  * tie: the first label in survey order is shown")
    return "\n".join(lines)
