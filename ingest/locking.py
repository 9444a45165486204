"""One ingest at a time per lake: read state, judge, commit, without a race.

``affordlake.tables.commit`` locks only its own write; an ingest must also keep
another ingest from committing between its read of the lake (known response
ids, episodes) and its commit, or both could accept the same response.
"""

from __future__ import annotations

import contextlib
import fcntl
from collections.abc import Iterator

from affordlake.lake import Lake


@contextlib.contextmanager
def ingest_lock(lake: Lake) -> Iterator[None]:
    lake.meta_dir.mkdir(parents=True, exist_ok=True)
    with open(lake.meta_dir / ".ingest.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
