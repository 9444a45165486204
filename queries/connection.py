"""A DuckDB connection with one view per lake table, named as in ``schemas/``.

Besides the views it declares what the queries share:
- ``valid_label``: an ENUM of the lake's label ids in ``label_order``. Queries
  that need one column per label (``training_set``) pivot on it, so the
  columns follow the lake's vocabulary (which is data, not code) in survey order;
- ``label_bits`` and ``label_set_counts(min_labels, passed_only)``, from
  ``queries/_label_sets.sql``: the label sets of the pair queries as bitmasks;
- ``freeform_label(text)``: the lake's freeform normaliser, as SQL.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import duckdb

from affordlake.lake import Lake
from affordlake.schemas.tables import TABLES
from affordlake.tables import table_files

LABEL_TYPE = "valid_label"
SHARED_SQL = "_label_sets.sql"


def freeform_label(text: str | None) -> str | None:
    """The lemmatised label of one freeform answer (the lake engineer's normaliser)."""
    if text is None:
        return None
    from affordlake.schemas.freeform import normalise  # lemminflect: loads on first use

    found = normalise(text)
    return found.label if found else None


def _sql_string(value: str) -> str:
    return "'" + value.replace("'", "''") + "'"


def connect(lake: Lake | Path | str, threads: int | None = None) -> duckdb.DuckDBPyConnection:
    """An in-memory DuckDB whose views read the lake's live Parquet files.

    A table with no rows yet is still a view, with its full schema, so every
    query runs on a fresh lake.
    """
    lake = lake if isinstance(lake, Lake) else Lake(Path(lake))
    con = duckdb.connect(":memory:")
    if threads:
        con.execute(f"SET threads = {int(threads)}")
    for name, spec in TABLES.items():
        files = table_files(lake, name)
        if files:
            listing = ", ".join(_sql_string(str(f)) for f in files)
            con.execute(f"CREATE VIEW {name} AS SELECT * FROM read_parquet([{listing}])")
        else:
            con.register(f"_empty_{name}", spec.empty())
            con.execute(f"CREATE VIEW {name} AS SELECT * FROM _empty_{name}")
    con.execute(
        f"CREATE TYPE {LABEL_TYPE} AS ENUM ("
        " SELECT label_id FROM labels WHERE label_id IS NOT NULL"
        " GROUP BY label_id ORDER BY min(label_order), label_id)"
    )
    # the pair queries' shared view and macro (label_bits, label_set_counts)
    con.execute(resources.files("affordlake.queries").joinpath(SHARED_SQL).read_text("utf-8"))
    con.create_function(
        "freeform_label",
        freeform_label,
        [duckdb.sqltype("VARCHAR")],
        duckdb.sqltype("VARCHAR"),
        null_handling="special",
    )
    return con
