"""Atomic writes survive a power cut: the file is flushed, renamed, then its folder flushed."""

from __future__ import annotations

import os
import stat

from affordlake import atomic


def _record(monkeypatch) -> list[tuple[str, str]]:
    """The real fsync and replace, each call noted as (what, path or 'dir:'/'file:' + path)."""
    events: list[tuple[str, str]] = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd: int) -> None:
        kind = "dir" if stat.S_ISDIR(os.fstat(fd).st_mode) else "file"
        events.append(("fsync", kind))
        real_fsync(fd)

    def replace(src, dst) -> None:
        events.append(("replace", os.path.basename(dst)))
        real_replace(src, dst)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(os, "replace", replace)
    return events


def test_a_write_flushes_the_file_then_renames_then_flushes_the_folder(tmp_path, monkeypatch):
    events = _record(monkeypatch)
    atomic.write_text(tmp_path / "a.txt", "new")
    assert events == [("fsync", "file"), ("replace", "a.txt"), ("fsync", "dir")]
    assert (tmp_path / "a.txt").read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]  # no temporary left


def test_a_folder_renamed_whole_is_flushed_first_and_both_folders_after(tmp_path, monkeypatch):
    built = tmp_path / "scratch" / "tree"
    (built / "sub").mkdir(parents=True)
    (built / "sub" / "x").write_text("x")
    (built / "y").write_text("y")
    events = _record(monkeypatch)
    atomic.fsync_tree(built)
    atomic.replace(built, tmp_path / "out")
    assert sorted(events[:4]) == [("fsync", "dir"), ("fsync", "dir"), ("fsync", "file")] + [
        ("fsync", "file")
    ]
    # the target's folder and the source's (another one) after the rename
    assert events[4:] == [("replace", "out"), ("fsync", "dir"), ("fsync", "dir")]
    assert (tmp_path / "out" / "sub" / "x").read_text() == "x"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "a.txt"
    target.write_text("old")
    try:
        with atomic.atomic_open(target, "w") as f:
            f.write("half")
            raise RuntimeError("disk on fire")
    except RuntimeError:
        pass
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
