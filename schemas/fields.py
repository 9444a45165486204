"""Documented Arrow fields: every column says what it means, its unit and frame.

The docs live in each field's Arrow metadata (``doc``, ``unit``, ``frame``),
so they travel inside every Parquet file and the data dictionary is generated
from the same source.
"""

from __future__ import annotations

import pyarrow as pa


def field(
    name: str,
    type_: pa.DataType,
    doc: str,
    *,
    unit: str | None = None,
    frame: str | None = None,
    nullable: bool = False,
) -> pa.Field:
    meta = {"doc": doc}
    if unit:
        meta["unit"] = unit
    if frame:
        meta["frame"] = frame
    return pa.field(name, type_, nullable=nullable, metadata=meta)


def doc_of(f: pa.Field) -> dict[str, str]:
    """The field's doc, unit and frame as plain strings ('' when absent)."""
    meta = {k.decode(): v.decode() for k, v in (f.metadata or {}).items()}
    return {
        "doc": meta.get("doc", ""),
        "unit": meta.get("unit", ""),
        "frame": meta.get("frame", ""),
    }
