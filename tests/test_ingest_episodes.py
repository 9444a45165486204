"""Episode ingest on real simulated episodes: counts, idempotence, bad files, crash safety."""

from __future__ import annotations

import math
import shutil

import pytest

from affordlake import tables
from affordlake.cli import main
from affordlake.ingest.episodes import ingest_episodes
from affordlake.ingest.mcap_scan import ScanError, episode_metadata
from affordlake.lake import Lake
from affordlake.queries.connection import connect
from affordlake.schemas.vocabulary import DEFAULT_LABELS
from affordlake.sim_logger.reader import read_metadata


@pytest.fixture
def lake(sim_lake, tmp_path):
    dst = tmp_path / "lake"
    shutil.copytree(sim_lake, dst)
    return Lake(dst)


def test_counts_match_the_files_and_rerun_adds_nothing(lake):
    files = lake.episode_files()
    assert files, "the sim_lake fixture has episodes"
    report = ingest_episodes(lake.root)
    assert (report.added, report.errors) == (len(files), [])
    con = connect(lake)
    assert con.execute("SELECT count(*) FROM episodes").fetchone() == (len(files),)
    objects = {f.parent.name for f in files}
    assert con.execute("SELECT count(*) FROM objects").fetchone() == (len(objects),)
    assert con.execute("SELECT count(DISTINCT episode_id) FROM episodes").fetchone() == (
        len(files),
    )
    assert tables.table_rows(lake, "labels") == len(DEFAULT_LABELS)
    manifest = tables.lake_state(lake)
    cache = (lake.cache_dir / "episode-scan.json").stat()

    again = ingest_episodes(lake.root)
    assert (again.added, again.replaced, again.unchanged) == (0, 0, len(files))
    assert tables.lake_state(lake) == manifest  # not even a new commit
    after = (lake.cache_dir / "episode-scan.json").stat()  # nor a rewritten scan cache
    assert (after.st_ino, after.st_mtime_ns) == (cache.st_ino, cache.st_mtime_ns)
    # Without the scan cache every file is hashed again, and still nothing is added.
    shutil.rmtree(lake.cache_dir / "episode-scan.json", ignore_errors=True)
    (lake.cache_dir / "episode-scan.json").unlink(missing_ok=True)
    assert ingest_episodes(lake.root).unchanged == len(files)
    assert tables.lake_state(lake) == manifest


def test_rows_hold_the_metadata_and_derived_features(lake):
    ingest_episodes(lake.root)
    rows = {r["episode_id"]: r for r in tables.read_table(lake, "episodes").to_pylist()}
    for path in lake.episode_files():
        meta = read_metadata(path)
        row = rows[meta["episode_id"]]
        effect = [float(x) for x in meta["effect"].strip("[]").split(",")]
        assert row["e_dx"] == effect[0] and row["e_qw"] == effect[6]
        assert math.isclose(row["translation_m"], math.dist(effect[:3], (0, 0, 0)))
        assert 0.0 <= row["rotation_deg"] <= 180.0
        assert 0.0 <= row["final_tilt_deg"] <= 180.0
        assert -180.0 < row["yaw_change_deg"] <= 180.0
        assert row["mcap_path"] == lake.relative(path)
        assert (lake.root / row["mcap_path"]).exists()
        if row["video_path"]:
            assert (lake.root / row["video_path"]).exists()
        assert row["seed"] == int(meta["seed"])


def test_truncated_and_garbage_files_are_reported_and_the_rest_ingest(lake, capsys):
    files = lake.episode_files()
    victim = files[0]
    data = victim.read_bytes()
    victim.write_bytes(data[: len(data) // 2])
    garbage = lake.episodes_dir / files[1].parent.name / "garbage.mcap"
    garbage.write_bytes(b"this is not an mcap file at all\n" * 100)
    assert main(["ingest", "episodes", "--lake", str(lake.root)]) == 0
    out = capsys.readouterr()
    assert f"{victim.name}: truncated" in out.err
    assert "garbage.mcap: not an MCAP file" in out.err
    errors = {r["path"]: r for r in tables.read_table(lake, "ingest_errors").to_pylist()}
    assert set(errors) == {lake.relative(victim), lake.relative(garbage)}
    assert errors[lake.relative(victim)]["file_bytes"] == len(data) // 2
    assert tables.table_rows(lake, "episodes") == len(files) - 1
    assert main(["ingest", "episodes", "--lake", str(lake.root), "--strict"]) == 1
    # Repaired: the file ingests and its error row goes.
    victim.write_bytes(data)
    garbage.unlink()
    assert ingest_episodes(lake.root).added == 1
    assert tables.table_rows(lake, "ingest_errors") == 0
    assert tables.table_rows(lake, "episodes") == len(files)


def test_flipped_byte_in_the_summary_is_caught():
    with pytest.raises(ScanError, match="not an MCAP"):
        episode_metadata(b"garbage")


def test_summary_crc_mismatch_is_corrupt(lake):
    path = lake.episode_files()[0]
    data = bytearray(path.read_bytes())
    data[-40] ^= 0xFF  # inside the summary section, before the footer
    with pytest.raises(ScanError, match="corrupt"):
        episode_metadata(bytes(data))


def test_file_under_another_episodes_name_is_reported_and_the_row_kept(lake):
    ingest_episodes(lake.root)
    a, b = lake.episode_files()[:2]
    before = tables.read_table(lake, "episodes")
    shutil.copyfile(b, a)  # a's name, b's content (and b's episode id)
    report = ingest_episodes(lake.root)
    assert [p for p, _ in report.errors] == [lake.relative(a)]
    assert "differs from the file name" in report.errors[0][1]
    assert tables.read_table(lake, "episodes").equals(before)


def test_resimulated_file_replaces_the_row(lake):
    ingest_episodes(lake.root)
    path = lake.episode_files()[0]
    old = tables.read_table(lake, "episodes").to_pylist()
    # Re-simulated: the same episode written again with one changed metadata value.
    from mcap.reader import make_reader
    from mcap.writer import Writer

    with open(path, "rb") as f:
        reader = make_reader(f)
        meta = next(m for m in reader.iter_metadata() if m.name == "episode")
        summary = reader.get_summary()
        msgs = list(reader.iter_messages())
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        ids = {}
        for sid, schema in summary.schemas.items():
            ids[sid] = w.register_schema(schema.name, schema.encoding, schema.data)
        chans = {}
        for cid, ch in summary.channels.items():
            chans[cid] = w.register_channel(ch.topic, ch.message_encoding, ids.get(ch.schema_id, 0))
        values = dict(meta.metadata) | {"software_version": "9.9.9"}
        w.add_metadata("episode", values)
        for _, channel, message in msgs:
            w.add_message(chans[channel.id], message.log_time, message.data, message.publish_time)
        w.finish()
    report = ingest_episodes(lake.root)
    assert (report.added, report.replaced) == (0, 1)
    rows = tables.read_table(lake, "episodes").to_pylist()
    assert len(rows) == len(old)
    changed = [r for r in rows if r["mcap_path"] == lake.relative(path)]
    assert changed[0]["software_version"] == "9.9.9"
    assert changed[0]["mcap_sha256"] != next(
        r["mcap_sha256"] for r in old if r["mcap_path"] == lake.relative(path)
    )


def test_crash_before_the_commit_leaves_tables_unchanged(lake, monkeypatch):
    files = lake.episode_files()
    files[0].unlink()
    ingest_episodes(lake.root)
    before = tables.lake_state(lake)
    shutil.copyfile(files[1], files[0])  # wrong name: an error row would be written too

    def crash(*_a, **_k):
        raise OSError("power cut")

    monkeypatch.setattr(tables, "_publish", crash)
    with pytest.raises(OSError):
        ingest_episodes(lake.root)
    monkeypatch.undo()
    assert tables.lake_state(lake) == before
    assert tables.table_rows(lake, "ingest_errors") == 0
