"""A DuckDB connection with one view per lake table, named as in ``schemas/``."""

from __future__ import annotations

from pathlib import Path

import duckdb

from affordlake.lake import Lake
from affordlake.schemas.tables import TABLES
from affordlake.tables import table_files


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
    return con
