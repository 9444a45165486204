"""The BagIt tag files (RFC 8493), written by us so their bytes are ours to fix.

``bagit.make_bag`` rewrites a folder in place and stamps today's date; a
release wants the same bytes from the same lake, so the few lines are
written here: sorted manifests, a Bagging-Date taken from the data.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from pathlib import Path

BAGIT_TXT = "BagIt-Version: 1.0\nTag-File-Character-Encoding: UTF-8\n"
CHUNK = 1 << 20


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while chunk := f.read(CHUNK):
            h.update(chunk)
    return h.hexdigest()


def manifest_text(digests: Mapping[str, str]) -> str:
    """``<sha256>  <path>`` lines, sorted by path (paths as stored: POSIX, relative)."""
    return "".join(f"{digests[p]}  {p}\n" for p in sorted(digests))


def parse_manifest(text: str) -> tuple[dict[str, str], list[str]]:
    """(path -> sha256, malformed lines) of a manifest's text."""
    entries, bad = {}, []
    for line in text.splitlines():
        if not line.strip():
            continue
        digest, sep, path = line.partition(" ")
        path = path.lstrip(" *")
        if not sep or len(digest) != 64 or not path:
            bad.append(line)
            continue
        entries[path] = digest.lower()
    return entries, bad


def oxum(sizes: Mapping[str, int]) -> str:
    """Payload-Oxum: total octets, dot, file count."""
    return f"{sum(sizes.values())}.{len(sizes)}"


def bag_info_text(fields: list[tuple[str, str]]) -> str:
    return "".join(f"{k}: {v}\n" for k, v in fields)


def parse_bag_info(text: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if sep:
            out[key.strip()] = value.strip()
    return out
