"""Helpers for the store tests: an old-format (manifest) lake, a responses batch, a CSV."""

from __future__ import annotations

import csv
import json
import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from affordlake.lake import Lake
from affordlake.schemas.tables import TABLES


def write_old_store(root: Path, data: dict[str, list[pa.Table]]) -> Lake:
    """A lake as the manifest store before issue 10 wrote it: part files + meta/tables.json."""
    lake = Lake(root)
    manifest = {"format": 1, "commit": 1, "tables": {}, "retired": []}
    for name, parts in data.items():
        files = []
        for part in parts:
            target = lake.table_dir(name) / f"part-000001-{uuid.uuid4().hex[:12]}.parquet"
            target.parent.mkdir(parents=True, exist_ok=True)
            pq.write_table(part.cast(TABLES[name].schema), target, compression="zstd")
            files.append(lake.relative(target))
        manifest["tables"][name] = {
            "files": files,
            "rows": sum(p.num_rows for p in parts),
            "schema_version": TABLES[name].version,
        }
    lake.meta_dir.mkdir(parents=True, exist_ok=True)
    (lake.meta_dir / "tables.json").write_text(json.dumps(manifest))
    return lake


def responses_batch(n: int, start: int = 0, batch: str = "b") -> dict[str, pa.Table]:
    """n responses with 1-3 labels each, their response_labels rows, one batch record."""
    from affordlake.queries.toy_lake import response_row

    rng = np.random.default_rng(start)
    labels = np.array(["push", "touch", "move", "tip"])
    k = rng.integers(1, 4, n)
    ids = [f"{batch}-{start + i:08d}" for i in range(n)]
    chosen = [sorted(labels[: k[i]].tolist()) for i in range(n)]
    rows = [
        response_row(rid, valid_labels=c, episode_id="e0", batch_id=batch)
        for rid, c in zip(ids, chosen, strict=True)
    ]
    return {
        "responses": pa.Table.from_pylist(rows, schema=TABLES["responses"].schema),
        "response_labels": pa.table(
            {
                "response_id": [rid for rid, c in zip(ids, chosen, strict=True) for _ in c],
                "label": [label for c in chosen for label in c],
            }
        ),
    }


INTERCHANGE = [
    "response_id",
    "episode_id",
    "participant_id",
    "source",
    "valid_labels",
    "canonical_label",
    "freeform",
    "robot_familiarity",
    "sex",
    "english_first",
    "submitted_at",
    "work_time_s",
]


def responses_csv(path: Path, episode_ids: list[str], rows: int, prefix: str) -> Path:
    """An interchange CSV of ``rows`` valid answers, participants unique to ``prefix``."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(INTERCHANGE)
        for i in range(rows):
            w.writerow(
                [
                    f"{prefix}{i}",
                    episode_ids[i % len(episode_ids)],
                    f"{prefix}-worker{i // len(episode_ids)}",
                    "simulated",
                    "touch;push",
                    "push",
                    "pushed it",
                    "never",
                    "female",
                    "true",
                    "2025-10-09T07:30:20Z",
                    "12.5",
                ]
            )
    return path
