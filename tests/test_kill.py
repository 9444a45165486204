"""kill -9 at several points of ``lake compact`` and ``release build``: nothing is lost or half-made.

Each command runs as its own process (as people run it) and is killed with
SIGKILL at a sweep of points found by watching it from outside (no hook inside
the code): ``compact`` after a sweep of delays from the moment it holds the
lake's lock, ``release build`` once its temporary folder holds a sweep of file
counts. Watching progress, not the clock, keeps the points inside the work on
a loaded machine.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from lake_helpers import assert_files_match_the_catalog, responses_batch

from affordlake import tables
from affordlake.cli import main
from affordlake.lake import Lake
from affordlake.queries.runner import run_query, run_sql
from affordlake.schemas.vocabulary import default_labels_table


def _command(*argv: str) -> list[str]:
    return [sys.executable, "-m", "affordlake.cli", *argv]


def _killed_when(
    argv: list[str], ready: Callable[[], bool], mid_work: Callable[[], bool], delay: float = 0.0
) -> bool:
    """Run ``argv``; SIGKILL it ``delay`` s after ``ready()`` first holds (or when it ends).

    True when the kill landed mid-work: the process still ran and ``mid_work()``
    held just before the kill (a process that is only exiting, its work done,
    does not count).
    """
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while proc.poll() is None and not ready() and time.monotonic() < deadline:
        time.sleep(0.002)
    time.sleep(delay)
    landed = proc.poll() is None and mid_work()
    proc.kill()
    proc.wait()
    return landed


def _lock_taken(lake: Lake) -> Callable[[], bool]:
    """True once another process holds the lake's ``tables`` lock (compact takes it first)."""

    def taken() -> bool:
        with open(lake.meta_dir / ".tables.lock", "w") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return True
            fcntl.flock(lock, fcntl.LOCK_UN)
            return False

    return taken


def _lake_view(lake: Lake) -> dict:
    """What readers see: row counts, every response id, a query's result."""
    ids = run_sql(lake, "SELECT response_id FROM responses ORDER BY response_id")
    labels = run_sql(
        lake, "SELECT label, count(*) AS n FROM response_labels GROUP BY label ORDER BY label"
    )
    return {
        "rows": {t: tables.table_rows(lake, t) for t in ("responses", "response_labels", "labels")},
        "ids": ids.column(0).to_pylist(),
        "labels": labels.to_pylist(),
        "label_frequencies": run_query(lake, "label_frequencies").to_pylist(),
    }


@pytest.mark.slow  # about 10 processes of a few seconds each
def test_lake_compact_killed_anywhere_loses_nothing_and_a_rerun_finishes(tmp_path):
    template = Lake(tmp_path / "template")
    tables.commit(template, replace={"labels": default_labels_table()})
    for i in range(12):  # many snapshots and small files: compaction has work to do
        tables.commit(template, append=responses_batch(400, start=i * 400, batch=f"b{i}"))
    before = _lake_view(template)
    assert before["rows"]["responses"] == 4800

    landed = 0
    for i, delay in enumerate((0.0, 0.03, 0.08, 0.15, 0.3, 0.6)):
        root = tmp_path / f"kill{i}"
        shutil.copytree(template.root, root)
        lake = Lake(root)
        argv = _command("lake", "compact", "--lake", str(root), "--keep-snapshots", "1")
        # mid-work: compact still holds the lock (it does from start to end of its work)
        landed += _killed_when(argv, _lock_taken(lake), _lock_taken(lake), delay)
        assert _lake_view(lake) == before, f"killed {delay} s into compact"
        assert main(["lake", "compact", "--lake", str(root), "--keep-snapshots", "1"]) == 0
        assert _lake_view(lake) == before
        assert_files_match_the_catalog(lake)
    assert landed >= 3, f"only {landed} of 6 kills landed before compact finished"


def _verifies(out: Path) -> bool:
    return main(["release", "verify", str(out)]) == 0


def _count_files(root: Path) -> int:
    return sum(len(names) for _, _, names in os.walk(root))


def _scratch_holds(out: Path, files: int) -> Callable[[], bool]:
    """True once the build's temporary folder holds ``files`` files, or ``out`` exists."""

    def holds() -> bool:
        if out.exists():
            return True
        for scratch in out.parent.glob(f".{out.name}.*.tmp"):
            if _count_files(scratch) >= files:
                return True
        return False

    return holds


@pytest.mark.slow  # labelled_lake, then about 10 builds
def test_release_build_killed_anywhere_leaves_nothing_or_a_release_and_a_rerun_finishes(
    labelled_lake, tmp_path
):
    def build(out: Path) -> list[str]:
        argv = ["release", "build", "--lake", str(labelled_lake), "--out", str(out)]
        return [*argv, "--version", "1.0.0", "--quiet"]

    measured = tmp_path / "measured" / "affordlake-1.0.0"
    assert main(build(measured)) == 0
    total = _count_files(measured)
    landed = absent = 0
    for i, fraction in enumerate((0.0, 0.2, 0.45, 0.7, 0.9, 1.0)):
        out = tmp_path / f"kill{i}" / "affordlake-1.0.0"
        out.parent.mkdir()
        killed = _killed_when(
            _command(*build(out)),
            _scratch_holds(out, int(total * fraction)),
            mid_work=lambda out=out: not out.exists(),  # not yet renamed onto --out
        )
        landed += killed
        if out.exists():  # the rename happened: a whole release
            assert _verifies(out), f"killed at {fraction:.0%} of the files: {out} does not verify"
            continue
        # no release: the kill stopped the build, which did not fail by itself
        assert killed, f"the build at {fraction:.0%} left no release and was not killed"
        absent += 1
        assert main(build(out)) == 0  # the rerun finishes it
        assert _verifies(out)
        assert [p.name for p in out.parent.iterdir()] == [out.name]  # no scratch left behind
    assert landed >= 3 and absent >= 3, (landed, absent, total)
