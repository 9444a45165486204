"""Writing a result table: one code path for ``affordlake query`` and ``affordlake sql``.

Formats: ``table`` (aligned text, every row), ``csv`` (lists joined with ``;``,
as in the responses interchange CSV), ``json`` (an array of row objects) and
``parquet``. To stdout, or atomically to ``--out FILE``.
"""

from __future__ import annotations

import io
import json
import math
import sys
from datetime import date, datetime
from pathlib import Path

import pyarrow as pa

from affordlake.atomic import atomic_open, atomic_path
from affordlake.cli_args import FORMATS
from affordlake.errors import AffordlakeError


def to_wide(table: pa.Table, value: str = "value") -> pa.Table:
    """A long (a, b, value) matrix as one row per a and one column per b, in first-seen order."""
    for column in ("a", "b", value):
        if column not in table.column_names:
            raise AffordlakeError(
                f"--wide needs columns a, b and {value}; this result has none {column!r}"
            )
    rows = table.column("a").to_pylist()
    cols = table.column("b").to_pylist()
    values = table.column(value).to_pylist()
    row_keys = list(dict.fromkeys(rows))
    col_keys = list(dict.fromkeys(cols))
    cells = {(r, c): v for r, c, v in zip(rows, cols, values, strict=True)}
    data: dict[str, pa.Array] = {"a": pa.array(row_keys, pa.string())}
    kind = table.schema.field(value).type
    for c in col_keys:
        if str(c) in data:
            raise AffordlakeError(f"--wide: column name {c!r} is taken")
        data[str(c)] = pa.array([cells.get((r, c)) for r in row_keys], kind)
    return pa.table(data)


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        if value != 0 and (abs(value) < 1e-4 or abs(value) >= 1e9):
            return f"{value:.4g}"
        return f"{value:.4f}".rstrip("0").rstrip(".")
    if isinstance(value, list):
        return "[" + ", ".join(_cell(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def format_text(table: pa.Table) -> str:
    """Aligned columns with a header line; numbers right-aligned."""
    names = table.column_names
    columns = [[_cell(v) for v in table.column(n).to_pylist()] for n in names]
    numeric = [
        pa.types.is_integer(f.type) or pa.types.is_floating(f.type) or pa.types.is_decimal(f.type)
        for f in table.schema
    ]
    widths = [max([len(n), *map(len, col)]) for n, col in zip(names, columns, strict=True)]

    def line(cells: list[str]) -> str:
        parts = [
            c.rjust(w) if num else c.ljust(w)
            for c, w, num in zip(cells, widths, numeric, strict=True)
        ]
        return "  ".join(parts).rstrip()

    out = [line(names), line(["-" * w for w in widths])]
    out += [line([col[i] for col in columns]) for i in range(table.num_rows)]
    out.append(f"({table.num_rows} row{'s' if table.num_rows != 1 else ''})")
    return "\n".join(out) + "\n"


def _plain(value: object) -> object:
    """A JSON-ready value: NaN/inf as null, dates as ISO 8601."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, datetime | date):
        return value.isoformat()
    if isinstance(value, list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, bytes):
        return value.hex()
    return value


def format_json(table: pa.Table) -> str:
    rows = [{k: _plain(v) for k, v in row.items()} for row in table.to_pylist()]
    return json.dumps(rows, indent=1, ensure_ascii=False, default=str) + "\n"


def _csv_ready(table: pa.Table) -> pa.Table:
    """Lists joined with ';' and nested values as JSON, which CSV cannot hold."""
    for i, f in enumerate(table.schema):
        if (
            pa.types.is_list(f.type)
            or pa.types.is_large_list(f.type)
            or pa.types.is_struct(f.type)
            or pa.types.is_map(f.type)
        ):
            values = [
                None
                if v is None
                else ";".join(map(str, v))
                if isinstance(v, list) and all(not isinstance(x, list | dict) for x in v)
                else json.dumps(_plain(v), default=str)
                for v in table.column(i).to_pylist()
            ]
            table = table.set_column(i, f.name, pa.array(values, pa.string()))
    return table


def format_csv(table: pa.Table) -> str:
    import pyarrow.csv as pacsv

    sink = io.BytesIO()
    pacsv.write_csv(_csv_ready(table), sink)
    return sink.getvalue().decode("utf-8")


def emit(table: pa.Table, fmt: str = "table", out: Path | None = None) -> None:
    """Write ``table`` as ``fmt`` to ``out`` (atomically) or to stdout."""
    if fmt not in FORMATS:
        raise AffordlakeError(f"unknown format {fmt!r} (formats: {', '.join(FORMATS)})")
    if fmt == "parquet":
        import pyarrow.parquet as pq

        if out is None:
            if sys.stdout.isatty():
                raise AffordlakeError("--format parquet needs --out FILE (or a pipe)")
            sink = io.BytesIO()
            pq.write_table(table, sink, compression="zstd")
            sys.stdout.buffer.write(sink.getvalue())
            sys.stdout.buffer.flush()
            return
        with atomic_path(Path(out)) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        return
    text = {"table": format_text, "csv": format_csv, "json": format_json}[fmt](table)
    if out is None:
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        with atomic_open(Path(out), "w") as f:
            f.write(text)
