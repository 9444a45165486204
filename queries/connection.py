"""A DuckDB connection with one view per lake table, named as in ``schemas/``.

Every view reads the same DuckLake snapshot (the latest, or ``snapshot=N``), so
a reader never mixes the tables of two commits. The connection is a cursor of
the process's DuckDB (``affordlake.ducklake_catalog.engine``), its views, type and
macros temporary: private to it, gone when it closes.

Besides the views it declares what the queries share:
- ``label_rank`` (``queries/_label_rank.sql``): each label's rank in label_order, ties
  by label_id, the one label order everything uses;
- ``valid_label``: an ENUM of the lake's label ids in ``label_rank``'s order. Queries
  that need one column per label (``training_set``) pivot on it, so the
  columns follow the lake's vocabulary (which is data, not code) in survey order;
- ``judged_responses(policy)``, from ``queries/_quality.sql``: every response with
  the quality policy's verdict (``schemas/quality_policy.py``), the one place a
  policy is applied;
- ``label_bits`` and ``label_set_counts(min_labels, passed_only, policy)``, from
  ``queries/_label_sets.sql``: the label sets of the pair queries as bitmasks;
- ``freeform_label(text)``: the lake's freeform normaliser, as SQL.
- ``action_frame(sim_params)``: the episode's action frame (support | centroid).
- ``tool_orientation(sim_params)``: where its gripper pointed (down | forward).
"""

from __future__ import annotations

import contextlib
import re
from importlib import resources
from pathlib import Path

import duckdb

from affordlake import ducklake_catalog as catalog
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.schemas.action_frame import action_frame_of
from affordlake.schemas.freeform import normalise
from affordlake.schemas.quality_policy import CANONICAL_OUTSIDE_VALID, OVER_CAP
from affordlake.schemas.table_schemas import TABLES
from affordlake.schemas.tool_orientation import tool_orientation_of
from affordlake.tables import check_versions, table_source, table_versions

LABEL_TYPE = "valid_label"
_REGISTERED: set[int] = set()  # engines that have the Python functions above
SHARED_SQL = "_label_sets.sql"
RANK_SQL = "_label_rank.sql"
QUALITY_SQL = "_quality.sql"


def freeform_label(text: str | None) -> str | None:
    """The lemmatised label of one freeform answer (the lake engineer's normaliser)."""
    if text is None:
        return None

    found = normalise(text)
    return found.label if found else None


def action_frame(sim_params: str | None) -> str:
    """The action frame an episode's ``sim_params`` records, as SQL (schemas/action_frame.py)."""

    return action_frame_of(sim_params)


def tool_orientation(sim_params: str | None) -> str:
    """The tool orientation an episode's ``sim_params`` records, as SQL
    (schemas/tool_orientation.py)."""

    return tool_orientation_of(sim_params)


def add_label_rank(con: duckdb.DuckDBPyConnection) -> None:
    """The one label order (_label_rank.sql's label_rank view) over the connection's
    ``labels``, and the valid_label ENUM in that order."""
    rank = resources.files("affordlake.queries").joinpath(RANK_SQL).read_text("utf-8")
    con.execute(_temporary(rank))
    con.execute(
        f"CREATE TEMP TYPE {LABEL_TYPE} AS ENUM ("
        " SELECT label_id FROM label_rank WHERE label_id IS NOT NULL"
        " GROUP BY label_id ORDER BY min(rank))"
    )


def add_quality(con: duckdb.DuckDBPyConnection) -> None:
    """The quality policies' macro (_quality.sql's judged_responses) over ``responses``,
    with the reasons ingest writes (the paper's cap, the project's rule) from schemas/."""
    sql = resources.files("affordlake.queries").joinpath(QUALITY_SQL).read_text("utf-8")
    sql = sql.replace("{over_cap}", OVER_CAP.replace("'", "''"))
    sql = sql.replace("{canonical_outside_valid}", CANONICAL_OUTSIDE_VALID.replace("'", "''"))
    con.execute(_temporary(sql))


def _temporary(sql: str) -> str:
    """The shared SQL's views, macros and types as TEMP objects, private to one connection."""
    return re.sub(r"\bCREATE\s+(OR\s+REPLACE\s+)?(VIEW|MACRO|TYPE)\b", r"CREATE \1TEMP \2", sql)


def _snapshot(con: duckdb.DuckDBPyConnection, db: str, lake: Lake, snapshot: int | None) -> int:
    current = con.execute(f"SELECT id FROM ducklake_current_snapshot('{db}')").fetchone()[0]
    if snapshot is None:
        return int(current)
    found = con.execute(
        f"SELECT count(*) FROM {db}.snapshots() WHERE snapshot_id = ?", [int(snapshot)]
    ).fetchone()[0]
    if not found:
        raise AffordlakeError(
            f"{lake.root}: no snapshot {snapshot} (latest {current}; expired ones are gone:"
            " `affordlake lake snapshots` lists them)"
        )
    return int(snapshot)


def connect(
    lake: Lake | Path | str, threads: int | None = None, snapshot: int | None = None
) -> duckdb.DuckDBPyConnection:
    """A DuckDB connection whose views read one snapshot of the lake (latest, or ``snapshot``).

    A table with no rows yet (or none at that snapshot) is still a view, with
    its full schema, so every query runs on a fresh lake. ``threads`` sets the
    process's DuckDB threads.
    """
    lake = Lake.of(lake)
    db = catalog.attach(lake, create=False)
    if db is None and snapshot not in (None, 0):
        raise AffordlakeError(f"{lake.root}: no snapshot {snapshot} (the lake has no tables yet)")
    con = catalog.engine().cursor()
    if threads:
        con.execute(f"SET threads = {int(threads)}")
    present: dict[str, int | None] = {}
    if db is not None:
        con.execute("BEGIN")
        try:
            version = _snapshot(con, db, lake, snapshot)
            present = table_versions(con, db, version)
            if snapshot is None:
                check_versions(lake, con, db, present)
        finally:
            con.execute("COMMIT")
    at = version if db is not None else None
    for name in TABLES:
        try:
            source = table_source(con, db, name, present, at)
            con.execute(f"CREATE TEMP VIEW {name} AS SELECT * FROM {source}")
        except duckdb.CatalogException:  # created after that snapshot: empty there
            con.execute(
                f"CREATE TEMP VIEW {name} AS SELECT * FROM {table_source(con, None, name, {})}"
            )
    add_label_rank(con)
    add_quality(con)
    # the pair queries' shared view and macros (label_bits, label_set_counts)
    shared = resources.files("affordlake.queries").joinpath(SHARED_SQL).read_text("utf-8")
    con.execute(_temporary(shared))
    # a Python function lives in the database, not the connection: registered once
    # (asking duckdb_functions() would visit every lake this process attached)
    engine = catalog.engine()
    if id(engine) not in _REGISTERED:
        functions = (
            ("freeform_label", freeform_label),
            ("action_frame", action_frame),
            ("tool_orientation", tool_orientation),
        )
        for name, function in functions:
            with contextlib.suppress(duckdb.CatalogException):
                engine.cursor().create_function(
                    name,
                    function,
                    [duckdb.sqltype("VARCHAR")],
                    duckdb.sqltype("VARCHAR"),
                    null_handling="special",
                )
        _REGISTERED.add(id(engine))
    return con
