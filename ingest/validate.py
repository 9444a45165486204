"""One vectorised judgement of a batch of interchange rows (DuckDB, no per-row Python).

Each row gets at most one reason, the first rule it breaks, in the order of
``RULES``; rows with none are then checked for duplicate response ids (in the
lake, then earlier in the batch). Accepted rows become ``responses``,
``response_labels`` and new ``participants``; the others become
``rejected_responses`` rows naming line, field and reason.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import duckdb
import pyarrow as pa

from affordlake.ingest.interchange import ID_RAW, LINE, RAW, RawBatch
from affordlake.schemas.demographics import ROBOT_FAMILIARITY, SEX
from affordlake.schemas.interchange import FALSE_WORDS, SOURCES, TRUE_WORDS


@dataclass
class Judged:
    """The batch split into what the lake gains and what it refuses."""

    responses: pa.Table
    response_labels: pa.Table
    participants: pa.Table
    rejected: pa.Table  # line, field, reason, raw


def _lit(text: str) -> str:
    return "'" + text.replace("'", "''") + "'"


def _in(values: tuple[str, ...]) -> str:
    return "(" + ", ".join(_lit(v) for v in values) + ")"


def _rules(name: Callable[[str], str]) -> list[tuple[str, str, str]]:
    """(condition, field, message SQL) in the order they are tried."""
    wild = "source = 'in_the_wild'"
    q = "printf('''%s''', {})".format  # noqa: UP032 - a SQL template, not a Python one

    def enum(col: str, allowed: tuple[str, ...], shown: str | None = None) -> tuple[str, str, str]:
        shown = shown or col
        return (
            f"{shown} IS NOT NULL AND {shown} NOT IN {_in(allowed)}",
            name(col),
            f"'bad enum value ' || {q(shown)} || ' (expected {' | '.join(allowed)})'",
        )

    def required(col: str, shown: str | None = None) -> tuple[str, str, str]:
        return (f"{shown or col} IS NULL AND NOT {wild}", name(col), f"'{name(col)} missing'")

    return [
        (
            "source IS NULL",
            name("source"),
            "'source missing (no source value and no default --source)'",
        ),
        (
            f"source NOT IN {_in(SOURCES)}",
            name("source"),
            f"'bad enum value ' || {q('source')} || ' (expected {' | '.join(SOURCES)})'",
        ),
        ("participant_raw IS NULL", name("participant_id"), f"'{name('participant_id')} missing'"),
        required("episode_id"),
        (
            "episode_id IS NOT NULL AND NOT known_episode",
            name("episode_id"),
            f"'unknown episode ' || {q('episode_id')}",
        ),
        (
            "len(unknown_labels) > 0",
            name("valid_labels"),
            f"'unknown label ' || {q('unknown_labels[1]')} || ' (not in the labels table)'",
        ),
        (
            f"canonical_label IS NULL AND NOT {wild}",
            name("canonical_label"),
            "'canonical label missing'",
        ),
        (
            "canonical_label IS NOT NULL AND NOT list_contains($vocab, canonical_label)",
            name("canonical_label"),
            f"'unknown label ' || {q('canonical_label')} || ' (not in the labels table)'",
        ),
        (
            f"freeform IS NULL AND {wild}",
            name("freeform"),
            "'freeform missing (an in_the_wild row carries the freeform sentence)'",
        ),
        required("robot_familiarity"),
        enum("robot_familiarity", ROBOT_FAMILIARITY),
        required("sex"),
        enum("sex", SEX),
        required("english_first", "english_first_text"),
        enum("english_first", (*TRUE_WORDS, *FALSE_WORDS), "english_first_text"),
        ("submitted_text IS NULL", name("submitted_at"), f"'{name('submitted_at')} missing'"),
        (
            "submitted IS NULL OR NOT isfinite(submitted)",
            name("submitted_at"),
            "'unparseable date ' || " + q("submitted_text") + " || ' (expected ISO 8601)'",
        ),
        (
            "work_time_text IS NOT NULL AND (work_time IS NULL OR work_time < 0 OR isnan(work_time))",
            name("work_time_s"),
            "'bad number ' || " + q("work_time_text") + " || ' (expected seconds >= 0)'",
        ),
        enum("passed_quality_checks", (*TRUE_WORDS, *FALSE_WORDS), "quality_text"),
    ]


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

    con = duckdb.connect(":memory:")
    con.execute("SET TimeZone = 'UTC'")
    rows = batch.rows
    con.register("raw", rows)
    con.register("known", episodes.select(["episode_id"]))
    con.register("existing", existing_responses)
    con.register("old_people", existing_participants.select(["participant_id"]))
    id_raw = f"r.{ID_RAW}" if ID_RAW in rows.column_names else "NULL::VARCHAR"
    params = {"vocab": vocabulary, "default_source": default_source}
    con.execute(
        f"""
        CREATE TEMP TABLE n AS
        WITH t AS (
          SELECT
            r.{LINE} AS line,
            nullif(trim(r.response_id), '') AS response_id_given,
            nullif(trim(r.episode_id), '') AS episode_id,
            nullif(trim(r.participant_id), '') AS participant_raw,
            lower(coalesce(nullif(trim(r.source), ''), $default_source)) AS source,
            list_distinct(list_filter(
              list_transform(string_split(lower(coalesce(r.valid_labels, '')), ';'),
                             lambda x: trim(x)),
              lambda x: x <> '')) AS labels,
            lower(nullif(trim(r.canonical_label), '')) AS canonical_label,
            nullif(trim(r.freeform), '') AS freeform,
            lower(nullif(trim(r.robot_familiarity), '')) AS robot_familiarity,
            lower(nullif(trim(r.sex), '')) AS sex,
            lower(nullif(trim(r.english_first), '')) AS english_first_text,
            nullif(trim(r.submitted_at), '') AS submitted_text,
            nullif(trim(r.work_time_s), '') AS work_time_text,
            lower(nullif(trim(r.passed_quality_checks), '')) AS quality_text,
            nullif(trim(r.quality_reason), '') AS quality_reason,
            {id_raw} AS id_raw
          FROM raw r
        )
        SELECT t.*,
          k.episode_id IS NOT NULL AS known_episode,
          list_filter(t.labels, lambda x: NOT list_contains($vocab, x)) AS unknown_labels,
          CASE WHEN english_first_text IN {_in(TRUE_WORDS)} THEN true
               WHEN english_first_text IN {_in(FALSE_WORDS)} THEN false END AS english_first,
          try_cast(submitted_text AS TIMESTAMPTZ) AS submitted,
          try_cast(work_time_text AS DOUBLE) AS work_time,
          CASE WHEN quality_text IS NULL OR quality_text IN {_in(TRUE_WORDS)} THEN true
               WHEN quality_text IN {_in(FALSE_WORDS)} THEN false END AS passed
        FROM t LEFT JOIN (SELECT DISTINCT episode_id FROM known) k USING (episode_id)
        """,
        params,
    )
    rules = _rules(name)
    field_case = " ".join(f"WHEN {c} THEN {_lit(f)}" for c, f, _ in rules)
    reason_case = " ".join(f"WHEN {c} THEN {m}" for c, _, m in rules)
    con.execute(
        f"""
        CREATE TEMP TABLE j AS
        SELECT *, CASE {field_case} END AS bad_field, CASE {reason_case} END AS reason FROM n
        """,
        {"vocab": vocabulary},
    )
    # Pseudonyms: one keyed hash per distinct (worker, simulated?) pair, not per row.
    if batch.pseudonymised:
        con.execute(
            "CREATE TEMP TABLE pmap AS SELECT DISTINCT participant_raw, source AS psource,"
            " participant_raw AS pid FROM j WHERE participant_raw IS NOT NULL"
        )
    else:
        pairs = con.execute(
            "SELECT DISTINCT participant_raw, source FROM j WHERE participant_raw IS NOT NULL"
        ).fetchall()
        pmap = pa.table(
            {
                "participant_raw": pa.array([p for p, _ in pairs], pa.string()),
                "psource": pa.array([s for _, s in pairs], pa.string()),
                "pid": pa.array([pseudonymise(p, s) for p, s in pairs], pa.string()),
            }
        )
        con.register("pmap", pmap)
    con.execute(
        """
        CREATE TEMP TABLE jp AS
        SELECT j.*, m.pid FROM j LEFT JOIN pmap m
          ON m.participant_raw = j.participant_raw AND m.psource = j.source
        """
    )
    dup_name = name("response_id")
    con.execute(
        f"""
        CREATE TEMP TABLE d AS
        WITH ided AS (
          SELECT jp.*,
            response_id_given IS NOT NULL AS id_given,
            coalesce(response_id_given, source || '-' || substr(sha256(concat_ws(chr(31),
              source, pid, coalesce(episode_id, ''),
              CASE WHEN source = 'in_the_wild'
                   THEN coalesce(CAST(epoch_us(submitted) AS VARCHAR), '') || chr(31)
                        || coalesce(freeform, '')
                   ELSE '' END)), 1, 20)) AS response_id
          FROM jp
        ),
        clean AS (
          SELECT ided.*, e.batch_id AS old_batch, ep.batch_id AS old_pair_batch,
            min(line) OVER (PARTITION BY response_id) AS first_line,
            CASE WHEN ided.episode_id IS NOT NULL AND ided.source <> 'in_the_wild'
                 THEN min(line) OVER (PARTITION BY ided.pid, ided.episode_id,
                                      ided.source = 'in_the_wild')
            END AS first_pair_line
          FROM ided
          LEFT JOIN (SELECT DISTINCT ON (response_id) response_id, batch_id FROM existing) e
            USING (response_id)
          LEFT JOIN (SELECT DISTINCT ON (participant_id, episode_id) participant_id AS old_pid,
                       episode_id AS old_episode, batch_id FROM existing
                     WHERE episode_id IS NOT NULL AND source <> 'in_the_wild') ep
            ON ep.old_pid = ided.pid AND ep.old_episode = ided.episode_id
               AND ided.source <> 'in_the_wild'
          WHERE reason IS NULL
        )
        SELECT line, response_id,
          CASE WHEN (old_batch IS NOT NULL OR line > first_line) AND id_given
                 THEN {_lit(dup_name)}
               WHEN old_batch IS NOT NULL OR line > first_line OR old_pair_batch IS NOT NULL
                    OR line > first_pair_line THEN 'participant_id' END AS dup_field,
          CASE
            WHEN old_batch IS NOT NULL AND id_given THEN
              'duplicate {dup_name} ' || printf('''%s''', coalesce(id_raw, response_id))
              || ' (already in the lake, batch ' || old_batch || ')'
            WHEN line > first_line AND id_given THEN
              'duplicate {dup_name} ' || printf('''%s''', coalesce(id_raw, response_id))
              || ' (first at line ' || first_line || ')'
            WHEN old_pair_batch IS NOT NULL OR old_batch IS NOT NULL THEN
              'duplicate answer: participant ' || pid || ' already answered episode '
              || coalesce(episode_id, '(none)') || ' (already in the lake, batch '
              || coalesce(old_pair_batch, old_batch) || ')'
            WHEN line > first_pair_line OR line > first_line THEN
              'duplicate answer: participant ' || pid || ' already answered episode '
              || coalesce(episode_id, '(none)') || ' (first at line '
              || coalesce(CASE WHEN line > first_pair_line THEN first_pair_line END, first_line)
              || ')'
          END AS dup_reason
        FROM clean
        """
    )
    con.execute(
        """
        CREATE TEMP TABLE v AS
        SELECT jp.*, d.response_id,
          coalesce(jp.bad_field, d.dup_field) AS final_field,
          coalesce(jp.reason, d.dup_reason) AS final_reason
        FROM jp LEFT JOIN d USING (line)
        """
    )
    responses = con.sql(
        """
        SELECT response_id, episode_id, pid AS participant_id, source, freeform,
          canonical_label, list_sort(labels) AS valid_labels,
          submitted AS submitted_at, work_time AS work_time_s,
          passed AS passed_quality_checks, quality_reason, $batch_id AS batch_id
        FROM v WHERE final_reason IS NULL ORDER BY line
        """,
        params={"batch_id": batch_id},
    ).to_arrow_table()
    response_labels = con.sql(
        """
        SELECT response_id, unnest(labels) AS label FROM v
        WHERE final_reason IS NULL AND len(labels) > 0 ORDER BY line
        """
    ).to_arrow_table()
    participants = con.sql(
        """
        SELECT pid AS participant_id,
          arg_min(robot_familiarity, line) AS robot_familiarity,
          arg_min(sex, line) AS sex,
          arg_min(english_first, line) AS english_first
        FROM v WHERE final_reason IS NULL
          AND pid NOT IN (SELECT participant_id FROM old_people)
        GROUP BY pid ORDER BY min(line)
        """
    ).to_arrow_table()
    raw_sql = _raw_sql(batch)
    rejected = con.sql(
        f"""
        SELECT v.line, v.final_field AS field, v.final_reason AS reason, {raw_sql} AS raw
        FROM v JOIN raw r ON r.{LINE} = v.line
        WHERE v.final_reason IS NOT NULL ORDER BY v.line
        """
    ).to_arrow_table()
    con.close()
    return Judged(responses, response_labels, participants, rejected)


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
