"""Open a release (folder or archive) for reading: its root and a DuckDB over its tables."""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from affordlake.ducklake_catalog import sql_string
from affordlake.errors import AffordlakeError
from affordlake.queries.connection import add_label_rank, add_quality
from affordlake.release import layout
from affordlake.release.archive import archive_kind, extract, single_top
from affordlake.schemas.table_schemas import table_schema


@dataclass
class OpenedRelease:
    root: Path
    # (member, problem) for archive members refused at extraction
    refused: list[tuple[str, str]] = field(default_factory=list)

    def info(self) -> dict:
        path = self.root / layout.RELEASE_INFO
        try:
            return json.loads(path.read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise AffordlakeError(f"{path}: unreadable release info ({exc})") from exc


@contextlib.contextmanager
def open_release(path: Path) -> Iterator[OpenedRelease]:
    """A release folder as is, or an archive extracted to a temporary folder for the block."""
    path = Path(path)
    if path.is_dir():
        if not layout.is_bundle(path):
            raise AffordlakeError(f"{path}: not a release (no {layout.BAGIT})")
        yield OpenedRelease(path)
        return
    if not path.is_file():
        raise AffordlakeError(f"{path}: no such release folder or archive")
    if archive_kind(path) is None:
        raise AffordlakeError(f"{path}: not a release folder or a .tar.zst/.zip archive")
    scratch = Path(tempfile.mkdtemp(prefix="affordlake-release-"))
    try:
        refused = extract(path, scratch)
        root = single_top(scratch)
        if not layout.is_bundle(root):
            raise AffordlakeError(f"{path}: the archive holds no release (no {layout.BAGIT})")
        yield OpenedRelease(root, refused)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def table_paths(root: Path, table: str) -> list[Path]:
    """A table's Parquet files in a bundle (one, or numbered parts)."""
    single = root / layout.table_file(table)
    if single.is_file():
        return [single]
    return sorted((root / layout.TABLES_DIR).glob(f"{table}-[0-9]*.parquet"))


def connect_bundle(root: Path, tables: tuple[str, ...] = layout.RELEASE_TABLES):
    """In-memory DuckDB with one view per release table (empty views where files are absent)."""
    import duckdb

    con = duckdb.connect(":memory:")
    for name in tables:
        files = table_paths(root, name)
        if files:
            listing = ", ".join(sql_string(str(f)) for f in files)
            con.execute(f"CREATE VIEW {name} AS SELECT * FROM read_parquet([{listing}])")
        else:
            con.register(f"_empty_{name}", table_schema(name).empty())
            con.execute(f"CREATE VIEW {name} AS SELECT * FROM _empty_{name}")
    if "labels" in tables:
        add_label_rank(con)
    if "responses" in tables:  # the quality policies' judged_responses, as a lake's connection
        add_quality(con)
    return con
