"""Responses files as people hand them in: one good row of the interchange, and the CSV of rows.

Shared by the responses ingest tests and the canonical-label rule's test.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

from affordlake.schemas.interchange import FIELDS

HEADER = ["response_id", *(f for f in FIELDS if f != "response_id")]  # the interchange's columns


def good(eps: list[str], i: int = 0, **over: str) -> dict:
    """Row ``i``: a valid web answer about episode ``eps[i % len(eps)]``, ``over`` changed."""
    row = {
        "response_id": f"r{i}",
        "episode_id": eps[i % len(eps)],
        "participant_id": f"worker-{i}",
        "source": "web",
        "valid_labels": "touch;push",
        "canonical_label": "push",
        "freeform": "pushed",
        "robot_familiarity": "never",
        "sex": "female",
        "english_first": "true",
        "submitted_at": "2025-10-09T07:30:20Z",
        "work_time_s": "31.5",
        "passed_quality_checks": "true",
        "quality_reason": "",
    }
    return row | over


def write_csv(path: Path, rows: list[dict], header: list[str] = HEADER) -> Path:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, lineterminator="\n", extrasaction="ignore")
    w.writeheader()
    w.writerows(rows)
    path.write_text(buf.getvalue())
    return path
