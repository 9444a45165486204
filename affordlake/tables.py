"""The lake's Parquet tables and their one commit point.

Each table is a set of Parquet part files under ``LAKE/tables/<table>/``. Which
files are live is said by one manifest, ``LAKE/meta/tables.json``; replacing
that file (temp file + rename) is the only commit point. So a batch that adds
rows to several tables (responses, their labels, participants, rejects) lands
whole or not at all: a crash before the rename leaves unreferenced part files,
which the next commit deletes, and readers never see them.

Readers: ``read_table`` here, ``affordlake.queries.connection.connect`` for
DuckDB. Any Parquet reader can read the files listed in the manifest.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import uuid
from collections.abc import Iterator, Mapping
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from affordlake import __version__
from affordlake.atomic import atomic_path, write_text
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.schemas.tables import TABLES, table_schema

MANIFEST_FORMAT = 1
# DuckDB's own row-group size: readers scan a file's row groups in parallel, and
# pyarrow's default (1Mi rows) would leave a 1M-row table to one thread.
ROW_GROUP_ROWS = 122_880


def _manifest_path(lake: Lake) -> Path:
    return lake.meta_dir / "tables.json"


def load_manifest(lake: Lake) -> dict:
    path = _manifest_path(lake)
    if not path.exists():
        return {"format": MANIFEST_FORMAT, "commit": 0, "tables": {}, "retired": []}
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise AffordlakeError(f"{path}: not valid JSON ({exc})") from exc
    if manifest.get("format") != MANIFEST_FORMAT:
        raise AffordlakeError(f"{path}: unknown manifest format {manifest.get('format')!r}")
    return manifest


def table_files(lake: Lake, table: str) -> list[Path]:
    """The live Parquet files of ``table`` (empty when it has none yet)."""
    spec = table_schema(table)
    entry = load_manifest(lake)["tables"].get(table, {})
    found = entry.get("schema_version", spec.version)
    if entry.get("files") and found != spec.version:
        raise AffordlakeError(
            f"{lake.root}: table {table} has schema_version {found}, this affordlake reads"
            f" {spec.version} (docs/data-dictionary.md); rebuild it (re-ingest) or use the"
            " affordlake version that wrote it"
        )
    return [lake.root / rel for rel in entry.get("files", [])]


def table_rows(lake: Lake, table: str) -> int:
    return int(load_manifest(lake)["tables"].get(table, {}).get("rows", 0))


def read_table(lake: Lake, table: str, columns: list[str] | None = None) -> pa.Table:
    """The whole table as Arrow, with the schema of ``schemas/`` even when empty."""
    spec = table_schema(table)
    files = table_files(lake, table)
    if not files:
        empty = spec.empty()
        return empty.select(columns) if columns else empty
    parts = [pq.read_table(f, columns=columns) for f in files]
    return pa.concat_tables(parts)


def lake_state(lake: Lake) -> dict:
    """The table state a derived artifact (model, report, release) records.

    ``{"snapshot_id": N, "tables": {table: rows}}``: ``snapshot_id`` names the
    commit the reader saw, so the artifact can say where it came from and be
    rebuilt from the same state.
    """
    manifest = load_manifest(lake)
    return {
        "snapshot_id": int(manifest["commit"]),
        "tables": {name: int(manifest["tables"].get(name, {}).get("rows", 0)) for name in TABLES},
    }


def conform(table: str, data: pa.Table) -> pa.Table:
    """``data`` with exactly the table's columns, order and types (or a one-line error)."""
    spec = table_schema(table)
    missing = [n for n in spec.columns if n not in data.column_names]
    if missing:
        raise AffordlakeError(f"table {table}: missing columns {', '.join(missing)}")
    data = data.select(spec.columns)
    try:
        return data.cast(spec.schema)
    except (pa.ArrowInvalid, pa.ArrowTypeError) as exc:
        raise AffordlakeError(f"table {table}: {exc}") from exc


@contextlib.contextmanager
def lake_lock(lake: Lake, name: str = "tables") -> Iterator[None]:
    """An exclusive lock on one activity of a lake, across processes (``meta/.NAME.lock``).

    ``commit`` takes the ``tables`` lock for its own write; an ingest takes the
    ``ingest`` lock around its read-judge-commit, so two ingests cannot both
    accept the same response.
    """
    lake.meta_dir.mkdir(parents=True, exist_ok=True)
    with open(lake.meta_dir / f".{name}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def _write_part(lake: Lake, table: str, data: pa.Table, commit: int) -> str:
    spec = table_schema(table)
    data = conform(table, data).replace_schema_metadata(
        {"table": table, "schema_version": str(spec.version), "software_version": __version__}
    )
    target = lake.table_dir(table) / f"part-{commit:06d}-{uuid.uuid4().hex[:12]}.parquet"
    with atomic_path(target) as tmp:
        pq.write_table(data, tmp, compression="zstd", row_group_size=ROW_GROUP_ROWS)
    return lake.relative(target)


def _publish(lake: Lake, manifest: dict) -> None:
    """The commit point: after this rename the new files are the table."""
    write_text(_manifest_path(lake), json.dumps(manifest, indent=1, sort_keys=True) + "\n")


def commit(
    lake: Lake,
    *,
    append: Mapping[str, pa.Table] | None = None,
    replace: Mapping[str, pa.Table] | None = None,
) -> int:
    """Add rows to (``append``) or replace (``replace``) several tables in one atomic step.

    Returns the new commit number. Empty appends are skipped; a replace with an
    empty table empties it.
    """
    append = {k: v for k, v in (append or {}).items() if v.num_rows}
    replace = dict(replace or {})
    for name in (*append, *replace):
        table_schema(name)
    with lake_lock(lake):
        manifest = load_manifest(lake)
        number = manifest["commit"] + 1
        tables = {k: dict(v) for k, v in manifest["tables"].items()}
        retired: list[str] = []
        for name, data in replace.items():
            old = tables.get(name, {}).get("files", [])
            retired += old
            files = [_write_part(lake, name, data, number)] if data.num_rows else []
            tables[name] = {"files": files, "rows": data.num_rows}
        for name, data in append.items():
            entry = tables.setdefault(name, {"files": [], "rows": 0})
            version = table_schema(name).version
            if entry["files"] and entry.get("schema_version", version) != version:
                raise AffordlakeError(
                    f"{lake.root}: table {name} has schema_version {entry['schema_version']};"
                    f" rows of version {version} cannot be added to it (rebuild the table)"
                )
            entry["files"] = [*entry["files"], _write_part(lake, name, data, number)]
            entry["rows"] = entry["rows"] + data.num_rows
        for name in (*replace, *append):  # the tables written now; others keep theirs
            tables[name]["schema_version"] = table_schema(name).version
        previous_retired = manifest.get("retired", [])
        new_manifest = {
            "format": MANIFEST_FORMAT,
            "commit": number,
            "tables": tables,
            "retired": retired,
        }
        _publish(lake, new_manifest)
        # Files retired one commit ago are no longer read by anyone who
        # started after that commit; orphans of crashed commits never were.
        _collect_garbage(lake, new_manifest, keep=set(retired) - set(previous_retired))
        write_info(lake, new_manifest)
    return number


def _collect_garbage(lake: Lake, manifest: dict, keep: set[str]) -> None:
    live = {f for entry in manifest["tables"].values() for f in entry["files"]} | keep
    for name in TABLES:
        folder = lake.table_dir(name)
        if not folder.is_dir():
            continue
        for path in folder.iterdir():
            if path.suffix == ".parquet" and lake.relative(path) not in live:
                path.unlink(missing_ok=True)


def write_info(lake: Lake, manifest: dict | None = None) -> None:
    """``meta/info.json``: what the lake holds, in the manner of LeRobot's info.json."""
    manifest = manifest or load_manifest(lake)
    info_path = lake.info_path
    info = json.loads(info_path.read_text()) if info_path.exists() else {}
    info.update(
        {
            "codebase_version": __version__,
            "layout": {
                "episode_mcap": "episodes/{object_id}/{episode_id}.mcap",
                "episode_video": "videos/{object_id}/{episode_id}.mp4",
                "tables": "tables/{table}/part-*.parquet (live files listed in meta/tables.json)",
            },
            "tables": {
                name: {
                    "schema_version": table_schema(name).version,
                    "rows": manifest["tables"].get(name, {}).get("rows", 0),
                }
                for name in TABLES
            },
        }
    )
    write_text(info_path, json.dumps(info, indent=1, sort_keys=True) + "\n")
