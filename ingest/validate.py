"""One vectorised judgement of a batch of interchange rows (DuckDB, no per-row Python).

The SQL is ``validate.sql`` (one statement per step) and the rules are data
(``RULES``). Each row gets at most one reason, the first rule it breaks, in
the order of ``RULES``; rows with none are then checked for duplicate response ids (in the
lake, then earlier in the batch). Accepted rows become ``responses``,
``response_labels`` and new ``participants``; the others become
``rejected_responses`` rows naming line, field and reason.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from functools import cache
from importlib import resources

import duckdb
import pyarrow as pa

from affordlake.ingest.interchange_rows import ID_RAW, RAW, RawBatch
from affordlake.schemas.demographics import ROBOT_FAMILIARITY, SEX
from affordlake.schemas.interchange import CROWD_VERSIONS, FALSE_WORDS, SOURCES, TRUE_WORDS
from affordlake.schemas.quality_policy import (
    CANONICAL_OUTSIDE_VALID,
    OVER_CAP,
    SURVEYS_PER_PARTICIPANT,
)
from affordlake.schemas.vocabulary import NOTHING


@dataclass
class Judged:
    """The batch split into what the lake gains and what it refuses."""

    responses: pa.Table
    response_labels: pa.Table
    participants: pa.Table
    rejected: pa.Table  # line, field, reason, raw


def _lit(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


@dataclass(frozen=True)
class Rule:
    """One check: a row breaks it where ``when`` holds (SQL over validate.sql's ``n``).

    ``field`` is an interchange field; messages name it as the input does.
    ``reason`` is a SQL expression in which ``{field}`` stands for that name.
    """

    field: str
    when: str
    reason: str


IN_THE_WILD = "source = 'in_the_wild'"
_QUOTED = "printf('''%s''', {})"  # a value in quotes, as messages show it


def _required(field: str, column: str | None = None) -> Rule:
    return Rule(field, f"{column or field} IS NULL AND NOT {IN_THE_WILD}", "'{field} missing'")


def _enum(field: str, allowed: tuple[str, ...], column: str | None = None) -> Rule:
    """Values outside ``allowed`` (a contract's constant, written into the SQL as a list)."""
    column = column or field
    return Rule(
        field,
        f"{column} IS NOT NULL AND {column} NOT IN ({', '.join(_lit(v) for v in allowed)})",
        f"'bad enum value ' || {_QUOTED.format(column)}"
        f" || {_lit(' (expected ' + ' | '.join(allowed) + ')')}",
    )


# The one home of "the canonical label must be one of the valid labels" (``nothing``
# excepted: ticking no box and calling it nothing is an answer). It flags, never
# rejects: a file's row (csv, jsonl, mturk) is kept with passed_quality_checks =
# false and this reason (schemas/quality_policy.CANONICAL_OUTSIDE_VALID); the web
# survey refuses the answer with a 422 instead. The quality policy ``paper`` keeps
# such an answer, ``strict`` drops it (queries/_quality.sql).
_CANONICAL_OUTSIDE_SQL = (
    f"canonical_label IS NOT NULL AND canonical_label <> {_lit(NOTHING)}"
    " AND NOT list_contains(labels, canonical_label)"
)


def canonical_outside_valid(canonical: str | None, valid_labels: Iterable[str]) -> bool:
    """The rule above for one answer (the web survey's check), as the SQL judges a batch."""
    return bool(canonical) and canonical != NOTHING and canonical not in set(valid_labels)


RULES: tuple[Rule, ...] = (
    Rule("source", "source IS NULL", "'source missing (no source value and no default --source)'"),
    _enum("source", SOURCES),
    _enum("crowd_version", CROWD_VERSIONS),
    Rule(
        "crowd_version",
        "crowd_version IS NOT NULL AND source <> 'simulated'",
        "'a crowd_version on a ' || source || ' answer (only simulated answers have one)'",
    ),
    Rule("participant_id", "participant_raw IS NULL", "'{field} missing'"),
    _required("episode_id"),
    Rule(
        "episode_id",
        "episode_id IS NOT NULL AND NOT known_episode",
        f"'unknown episode ' || {_QUOTED.format('episode_id')}",
    ),
    Rule(
        "valid_labels",
        "len(unknown_labels) > 0",
        f"'unknown label ' || {_QUOTED.format('unknown_labels[1]')} || ' (not in the labels table)'",
    ),
    Rule(
        "canonical_label",
        f"canonical_label IS NULL AND NOT {IN_THE_WILD}",
        "'canonical label missing'",
    ),
    Rule(
        "canonical_label",
        "canonical_label IS NOT NULL AND NOT list_contains($vocab, canonical_label)",
        f"'unknown label ' || {_QUOTED.format('canonical_label')} || ' (not in the labels table)'",
    ),
    Rule(
        "freeform",
        f"freeform IS NULL AND {IN_THE_WILD}",
        "'freeform missing (an in_the_wild row carries the freeform sentence)'",
    ),
    _required("robot_familiarity"),
    _enum("robot_familiarity", ROBOT_FAMILIARITY),
    _required("sex"),
    _enum("sex", SEX),
    _required("english_first", "english_first_text"),
    _enum("english_first", (*TRUE_WORDS, *FALSE_WORDS), "english_first_text"),
    Rule("submitted_at", "submitted_text IS NULL", "'{field} missing'"),
    Rule(
        "submitted_at",
        "submitted IS NULL OR NOT isfinite(submitted)",
        f"'unparseable date ' || {_QUOTED.format('submitted_text')} || ' (expected ISO 8601)'",
    ),
    Rule(
        "work_time_s",
        "work_time_text IS NOT NULL AND (work_time IS NULL OR work_time < 0 OR isnan(work_time))",
        f"'bad number ' || {_QUOTED.format('work_time_text')} || ' (expected seconds >= 0)'",
    ),
    _enum("passed_quality_checks", (*TRUE_WORDS, *FALSE_WORDS), "quality_text"),
)


@cache
def _steps() -> dict[str, str]:
    """validate.sql's statements by step name."""
    text = resources.files("affordlake.ingest").joinpath("validate.sql").read_text("utf-8")
    steps: dict[str, list[str]] = {}
    current: list[str] | None = None
    for line in text.splitlines():
        if line.startswith("-- step: "):
            current = steps.setdefault(line.removeprefix("-- step: ").strip(), [])
        elif current is not None:
            current.append(line)
    return {name: "\n".join(lines).strip().rstrip(";") for name, lines in steps.items()}


def _rule_cases(name: Callable[[str], str]) -> tuple[str, str]:
    """The CASE arms giving each row its field and reason: the first rule it breaks."""
    fields = " ".join(f"WHEN {r.when} THEN {_lit(name(r.field))}" for r in RULES)
    reasons = " ".join(
        f"WHEN {r.when} THEN {r.reason.replace('{field}', _lit(name(r.field))[1:-1])}"
        for r in RULES
    )
    return fields, reasons


def _parameters(vocabulary: list[str], default_source: str | None) -> dict[str, object]:
    """What the steps compare with: the lake's vocabulary, the interchange's boolean words."""
    return {
        "vocab": vocabulary,
        "canonical_outside_reason": CANONICAL_OUTSIDE_VALID,
        "over_cap_reason": OVER_CAP,
        "cap": SURVEYS_PER_PARTICIPANT,
        "default_source": default_source,
        "true_words": list(TRUE_WORDS),
        "false_words": list(FALSE_WORDS),
    }


def _run(con: duckdb.DuckDBPyConnection, step: str, params: dict | None = None, **parts: str):
    """Run one step, its ``{part}`` placeholders filled, with the parameters it uses."""
    sql = _steps()[step]
    for key, text in parts.items():
        sql = sql.replace("{" + key + "}", text)
    used = {k: v for k, v in (params or {}).items() if "$" + k in sql}
    return con.sql(sql, params=used or None)


def judge(
    batch: RawBatch,
    *,
    vocabulary: list[str],
    episodes: pa.Table,
    existing_responses: pa.Table,
    existing_participants: pa.Table,
    pseudonymise: Callable[[str, str], str],
    default_source: str | None,
    batch_id: str,
) -> Judged:
    """Judge ``batch`` against the lake's state; pure apart from DuckDB in memory."""
    names = batch.field_names

    def name(col: str) -> str:
        return names.get(col, col)

    params = _parameters(vocabulary, default_source) | {
        "dup_name": name("response_id"),
        "batch_id": batch_id,
    }
    con = duckdb.connect(":memory:")
    con.execute("SET TimeZone = 'UTC'")
    rows = batch.rows
    if ID_RAW not in rows.column_names:
        rows = rows.append_column(ID_RAW, pa.nulls(rows.num_rows, pa.string()))
    con.register("raw", rows)
    con.register("known", episodes.select(["episode_id"]))
    con.register("existing", existing_responses)
    con.register("old_people", existing_participants.select(["participant_id"]))
    _run(con, "normalised", params)
    rule_fields, rule_reasons = _rule_cases(name)
    _run(con, "judged", params, rule_fields=rule_fields, rule_reasons=rule_reasons)
    _pseudonyms(con, batch, pseudonymise)
    for step in ("with_pseudonyms", "duplicates", "verdict"):
        _run(con, step, params)
    judged = Judged(
        responses=_run(
            con, "responses", params, canonical_outside=_CANONICAL_OUTSIDE_SQL
        ).to_arrow_table(),
        response_labels=_run(con, "response_labels").to_arrow_table(),
        participants=_run(con, "participants").to_arrow_table(),
        rejected=_run(con, "rejected", raw_json=_raw_sql(batch)).to_arrow_table(),
    )
    con.close()
    return judged


def _pseudonyms(con: duckdb.DuckDBPyConnection, batch: RawBatch, pseudonymise) -> None:
    """``pmap``: one keyed hash per distinct (worker, source) pair, not per row."""
    if batch.pseudonymised:
        _run(con, "pseudonyms_given")
        return
    pairs = _run(con, "workers").fetchall()
    pmap = pa.table(
        {
            "participant_raw": pa.array([p for p, _ in pairs], pa.string()),
            "psource": pa.array([s for _, s in pairs], pa.string()),
            "pid": pa.array([pseudonymise(p, s) for p, s in pairs], pa.string()),
        }
    )
    con.register("pmap", pmap)


def _ident(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def _raw_sql(batch: RawBatch) -> str:
    """The rejected row as JSON, as read, its worker id replaced by the pseudonym."""
    if RAW in batch.rows.column_names:
        return f"r.{RAW}"
    parts = []
    for col in batch.raw_columns:
        value = "v.pid" if col == "participant_id" else f"r.{_ident(col)}"
        parts.append(f"{_ident(col)} := {value}")
    return f"CAST(to_json(struct_pack({', '.join(parts)})) AS VARCHAR)" if parts else "'{}'"
