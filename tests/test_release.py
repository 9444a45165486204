"""Releases: BagIt + Hugging Face + Croissant bundles, built, verified, compared, read by others."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import RAW_WORKER_IDS

from affordlake.cli import main
from affordlake.release import layout

TABLES = layout.RELEASE_TABLES


def _build(lake: Path, out: Path, *extra: str) -> int:
    return main(
        ["release", "build", "--lake", str(lake), "--out", str(out), "--version", "1.0.0", *extra]
    )


@pytest.fixture(scope="module")
def bundle(labelled_lake: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("release") / "affordlake-1.0.0"
    assert _build(labelled_lake, out, "--archive", "tar.zst") == 0
    return out


def _files(root: Path) -> dict[str, bytes]:
    return {
        p.relative_to(root).as_posix(): p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def test_bundle_layout_matches_the_lake(bundle: Path, labelled_lake: Path):
    from affordlake.lake import Lake
    from affordlake.tables import lake_state

    info = json.loads((bundle / layout.RELEASE_INFO).read_text())
    assert info["source_lake_state"] == lake_state(Lake(labelled_lake)).to_json()
    files = _files(bundle)
    assert sum(n.endswith(".mcap") for n in files) == 18
    assert sum(n.startswith("data/videos/") and n.endswith(".mp4") for n in files) == 18
    assert {f"data/tables/{t}.parquet" for t in TABLES} <= set(files)
    assert not any("rejected_responses" in n or "ingest_" in n for n in files)
    bag_info = (bundle / "bag-info.txt").read_text()
    payload = [n for n in files if n.startswith("data/")]
    oxum = f"{sum(len(files[n]) for n in payload)}.{len(payload)}"
    assert f"Payload-Oxum: {oxum}\n" in bag_info
    assert "Release-Version: 1.0.0" in bag_info
    from affordlake.lake_state import LakeState
    from affordlake.release.bag import parse_bag_info
    from affordlake.release.build import read_release_state

    recorded = read_release_state(bundle / layout.RELEASE_INFO)
    assert recorded == lake_state(Lake(labelled_lake)) and recorded.tables["responses"] == 42
    assert LakeState.loads(parse_bag_info(bag_info)["Source-Lake-State"]) == recorded
    assert info["tables"]["responses"]["rows"] == 42  # 40 simulated + 2 accepted csv answers


def test_parquet_sorted_zstd_with_page_index_and_plain_duckdb_reads_it(bundle: Path, monkeypatch):
    import duckdb
    import pyarrow.parquet as pq

    from affordlake.schemas.table_schemas import table_schema

    for table in TABLES:
        f = pq.ParquetFile(bundle / layout.table_file(table))
        col = f.metadata.row_group(0).column(0)
        assert col.compression == "ZSTD"
        assert col.has_offset_index and col.has_column_index
        key = list(table_schema(table).key)
        rows = f.read(columns=key).to_pylist()
        assert rows == sorted(rows, key=lambda r: tuple(r[k] for k in key))
    con = duckdb.connect()
    monkeypatch.chdir(bundle)
    counts = dict(
        con.execute(
            "SELECT parse_filename(filename, true), count(*) FROM"
            " read_parquet('data/tables/*.parquet', filename=true, union_by_name=true) GROUP BY 1"
        ).fetchall()
    )
    info = json.loads((bundle / layout.RELEASE_INFO).read_text())
    assert counts == {t: info["tables"][t]["rows"] for t in TABLES}
    joined = con.execute(
        "SELECT count(*) FROM 'data/tables/responses.parquet' r"
        " JOIN 'data/tables/episodes.parquet' e USING (episode_id)"
        " JOIN 'data/tables/objects.parquet' o ON o.object_id = e.object_id"
    ).fetchone()[0]
    assert joined == 42


def test_bagit_validates_the_bag(bundle: Path):
    import bagit

    bag = bagit.Bag(str(bundle))
    bag.validate()
    assert bag.info["Release-Version"] == "1.0.0"


def test_mlcroissant_validates_and_reads_every_record_set(bundle: Path):
    import mlcroissant as mlc

    doc = json.loads((bundle / layout.CROISSANT).read_text())
    assert "http://mlcommons.org/croissant/RAI/1.0" in doc["conformsTo"]
    assert doc["rai:dataAnnotationProtocol"] and doc["rai:annotatorDemographics"]
    ds = mlc.Dataset(jsonld=bundle / layout.CROISSANT)
    assert [rs.name for rs in ds.metadata.record_sets] == list(TABLES)
    info = json.loads((bundle / layout.RELEASE_INFO).read_text())
    for table in TABLES:
        records = list(ds.records(table))
        assert len(records) == info["tables"][table]["rows"], table
    first = next(iter(ds.records("episodes")))
    assert first["episodes/episode_id"].decode().startswith("002_master_chef_can-s0-")


# Croissant RAI 1.0 (mlcommons/croissant docs/croissant-rai-spec.md): the recommended values
# of rai:dataCollectionType, copied from the spec.
RAI_1_0_DATA_COLLECTION_TYPES = {
    "Surveys",
    "Secondary Data analysis",
    "Physical data collection",
    "Direct measurement",
    "Document analysis",
    "Manual Human Curator",
    "Software Collection",
    "Experiments",
    "Web Scraping",
    "Web API",
    "Focus groups",
    "Self-reporting",
    "Customer feedback data",
    "User-generated content data",
    "Passive Data Collection",
    "Others",
}
RAI_FIELDS = [
    "dataCollection",
    "dataCollectionType",
    "dataCollectionMissingData",
    "dataCollectionRawData",
    "dataCollectionTimeframe",
    "dataImputationProtocol",
    "dataManipulationProtocol",
    "dataPreprocessingProtocol",
    "dataAnnotationProtocol",
    "dataAnnotationPlatform",
    "dataAnnotationAnalysis",
    "dataReleaseMaintenancePlan",
    "personalSensitiveInformation",
    "dataBiases",
    "dataLimitations",
    "dataUseCases",
    "annotationsPerItem",
    "annotatorDemographics",
    "machineAnnotationTools",
]


def test_croissant_rai_fields_are_computed_from_the_release_s_tables(bundle, labelled_lake):
    import statistics
    from datetime import datetime

    import mlcroissant as mlc
    import pyarrow.parquet as pq

    import affordlake
    from affordlake.schemas.quality_policy import CANONICAL_OUTSIDE_VALID
    from affordlake.survey.agreement import agreement, agreement_report

    doc = json.loads((bundle / layout.CROISSANT).read_text())
    assert [f for f in RAI_FIELDS if not doc.get(f"rai:{f}")] == []
    assert set(doc["rai:dataCollectionType"]) <= RAI_1_0_DATA_COLLECTION_TYPES
    # simulated episodes, answers from people (web) and from the simulated crowd
    assert doc["rai:dataCollectionType"] == ["Surveys", "Software Collection", "Experiments"]
    read = lambda t: pq.read_table(bundle / layout.table_file(t))  # noqa: E731
    episodes, responses = read("episodes"), read("responses")
    times = episodes["created_at"].to_pylist() + responses["submitted_at"].to_pylist()
    start, end = (datetime.fromisoformat(t) for t in doc["rai:dataCollectionTimeframe"])
    assert (start, end) == (min(times), max(times))
    # alpha on the released answers, by the project's own agreement function
    ticked = {}
    for row in read("response_labels").to_pylist():
        ticked.setdefault(row["response_id"], []).append(row["label"])

    # the answers the default quality policy (paper) keeps: passed, or flagged only for
    # the canonical label outside the ticked ones
    def kept(r: dict) -> bool:
        reasons = set((r["quality_reason"] or "").split("; "))
        return r["passed_quality_checks"] or reasons <= {CANONICAL_OUTSIDE_VALID}

    rows = [
        r | {"valid": ticked.get(r["response_id"], [])}
        for r in responses.to_pylist()
        if kept(r) and r["canonical_label"] and r["episode_id"]
    ]
    labels = [
        r["label_id"] for r in sorted(read("labels").to_pylist(), key=lambda r: r["label_order"])
    ]
    alpha = agreement(rows, labels).alpha_canonical
    lake_alpha = agreement_report(labelled_lake).alpha_canonical  # every episode is released
    assert alpha is not None and alpha == pytest.approx(lake_alpha)
    analysis = " ".join(doc["rai:dataAnnotationAnalysis"])
    assert f"on the canonical label = {alpha:.4f}," in analysis
    assert "Dawid-Skene" in analysis and "majority canonical label on" in analysis
    per = [
        sum(e == x for e in responses["episode_id"].to_pylist())
        for x in episodes["episode_id"].to_pylist()
    ]
    assert doc["rai:annotationsPerItem"].startswith(
        f"Answers per episode over 18 episodes: min {min(per)}, median"
        f" {statistics.median(per):g}, max {max(per)};"
    )
    assert "No maintainer was named" in doc["rai:dataReleaseMaintenancePlan"]
    assert json.loads((bundle / layout.RELEASE_INFO).read_text())["maintainers"] == []
    assert doc["rai:machineAnnotationTools"][0].startswith("affordlake survey simulate")
    simulated = responses["source"].to_pylist().count("simulated")
    made_by = f": {simulated} answers; affordlake {affordlake.__version__} ("  # the crowd's version
    assert made_by in doc["rai:machineAnnotationTools"][0]
    failed = responses.num_rows - sum(responses["passed_quality_checks"].to_pylist())
    assert (
        failed
        and f" {failed} of {responses.num_rows} answers failed ("
        in (doc["rai:dataManipulationProtocol"])
    )
    assert f"{episodes['video_path'].null_count} (no MP4" in doc["rai:dataCollectionMissingData"]
    meta = mlc.Dataset(jsonld=bundle / layout.CROISSANT).metadata
    assert meta.data_annotation_analysis == doc["rai:dataAnnotationAnalysis"]
    assert meta.data_collection_timeframe == [start, end]
    assert meta.data_release_maintenance_plan == doc["rai:dataReleaseMaintenancePlan"]


def test_datasets_loads_each_config_offline(bundle: Path, tmp_path, monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    monkeypatch.setenv("HF_DATASETS_CACHE", str(tmp_path / "hf" / "datasets"))
    import datasets

    assert datasets.get_dataset_config_names(str(bundle)) == list(TABLES)
    card = (bundle / layout.CARD).read_text()
    assert "task_categories:\n- robotics\n" in card and "simulated crowd" in card
    for config, rows in (("episodes", 18), ("responses", 42)):
        ds = datasets.load_dataset(str(bundle), config, cache_dir=str(tmp_path / "hf" / "c"))
        assert ds["train"].num_rows == rows


def test_verify_passes_then_names_each_tampering(bundle: Path, tmp_path, capsys):
    assert main(["release", "verify", str(bundle)]) == 0
    assert "reading episode logs" in capsys.readouterr().err  # its progress bars, on stderr
    assert main(["release", "verify", str(bundle) + ".tar.zst"]) == 0
    copy = tmp_path / "copy"
    shutil.copytree(bundle, copy)
    parquet = copy / layout.table_file("responses")
    mcap = sorted((copy / "data/episodes").rglob("*.mcap"))[3]
    video = sorted((copy / "data/videos").rglob("*.mp4"))[0]
    for path, at in ((parquet, 100), (mcap, mcap.stat().st_size // 2)):
        data = bytearray(path.read_bytes())
        data[at] ^= 0xFF
        path.write_bytes(bytes(data))
    video.unlink()
    (copy / "data" / "smuggled.txt").write_text("not in the manifest")
    capsys.readouterr()
    assert main(["release", "verify", str(copy), "--format", "json"]) == 1
    report = json.loads(capsys.readouterr().out)
    named = {p["path"]: p["problem"] for p in report["problems"]}
    rel = lambda p: p.relative_to(copy).as_posix()  # noqa: E731
    assert "sha256" in named[rel(parquet)]
    assert "sha256" in named[rel(mcap)]
    assert named[rel(video)].startswith("missing")
    assert named["data/smuggled.txt"].startswith("extra")
    assert not report["ok"]
    # --fast: sizes and counts only, still sees the missing and the extra file
    assert main(["release", "verify", str(copy), "--fast"]) == 1
    out = capsys.readouterr().out
    assert rel(video) in out and "data/smuggled.txt" in out and "FAILED" in out


def test_verify_names_size_changes_and_symlinks(bundle: Path, tmp_path, capsys):
    copy = tmp_path / "copy"
    shutil.copytree(bundle, copy)
    mcap = sorted((copy / "data/episodes").rglob("*.mcap"))[0]
    mcap.write_bytes(mcap.read_bytes()[:-100])  # truncated
    (copy / "data" / "link.parquet").symlink_to(copy / layout.table_file("labels"))
    assert main(["release", "verify", str(copy)]) == 1
    out = capsys.readouterr().out
    assert f"{mcap.relative_to(copy).as_posix()}: altered: " in out
    assert "data/link.parquet: symlink" in out


def test_two_builds_are_byte_identical_archives_included(labelled_lake, bundle, tmp_path):
    again = tmp_path / bundle.name
    assert _build(labelled_lake, again, "--archive", "tar.zst") == 0
    assert _files(again) == _files(bundle)
    assert (tmp_path / f"{bundle.name}.tar.zst").read_bytes() == Path(
        f"{bundle}.tar.zst"
    ).read_bytes()
    zips = []
    for name in ("a", "b"):
        out = tmp_path / name / "rel"
        assert _build(labelled_lake, out, "--archive", "zip", "--no-video") == 0
        zips.append(Path(f"{out}.zip").read_bytes())
    assert zips[0] == zips[1]
    assert main(["release", "verify", str(tmp_path / "a" / "rel.zip")]) == 0


def test_where_picks_episodes_and_only_what_they_bring(labelled_lake, bundle, tmp_path, capsys):
    import duckdb

    out = tmp_path / "mugs"
    assert _build(labelled_lake, out, "--where", "object_id = '025_mug'", "--no-video") == 0
    assert main(["release", "verify", str(out)]) == 0
    t = lambda name: f"'{out / layout.table_file(name)}'"  # noqa: E731
    con = duckdb.connect()
    assert con.execute(f"SELECT DISTINCT object_id FROM {t('episodes')}").fetchall() == [
        ("025_mug",)
    ]
    assert con.execute(f"SELECT object_id FROM {t('objects')}").fetchall() == [("025_mug",)]
    stray = con.execute(
        f"SELECT count(*) FROM {t('responses')} WHERE episode_id NOT IN"
        f" (SELECT episode_id FROM {t('episodes')})"
    ).fetchone()[0]
    assert stray == 0
    people = {
        r[0] for r in con.execute(f"SELECT participant_id FROM {t('participants')}").fetchall()
    }
    answered = {
        r[0] for r in con.execute(f"SELECT participant_id FROM {t('responses')}").fetchall()
    }
    assert people == answered and people
    labels = con.execute(
        f"SELECT count(*) FROM {t('response_labels')} WHERE response_id NOT IN"
        f" (SELECT response_id FROM {t('responses')})"
    ).fetchone()[0]
    assert labels == 0
    assert not (out / "data" / "videos").exists()
    assert (
        con.execute(
            f"SELECT count(*) FROM {t('episodes')} WHERE video_path IS NOT NULL"
        ).fetchone()[0]
        == 0
    )
    capsys.readouterr()
    assert main(["release", "diff", str(bundle), str(out), "--json"]) == 0
    changes = json.loads(capsys.readouterr().out)
    assert len(changes["rows"]["episodes"]["removed"]) == 16
    assert changes["rows"]["episodes"]["added"] == changes["rows"]["episodes"]["changed"] == []
    assert changes["schema"] == {} and changes["vocabulary"] == {}
    assert main(["release", "diff", str(bundle), str(out)]) == 0
    assert "episodes: 0 added, 16 removed, 0 changed" in capsys.readouterr().out


def test_no_private_data_enters_a_bundle(labelled_lake, bundle):
    import zstandard

    key = (labelled_lake / "meta" / "pseudonym.key").read_bytes()
    forbidden = [w.encode() for w in RAW_WORKER_IDS] + [b"CACHEMARKER", b"SQLite format 3", key]
    forbidden += [b"answers.sqlite", b"pseudonym.key"]
    blobs = _files(bundle)
    with open(f"{bundle}.tar.zst", "rb") as f:
        blobs["<archive>"] = zstandard.ZstdDecompressor().stream_reader(f).read()
    for name, data in blobs.items():
        for word in forbidden:
            assert word not in data, (name, word[:20])
    assert all(not n.startswith(("survey", "cache", "meta")) for n in blobs)


def test_bad_inputs_one_line_and_nothing_written(labelled_lake, bundle, tmp_path, capsys):
    cases = [
        (["--where", "no_such_column = 1"], "not a valid predicate on episodes"),
        (["--where", "object_id = 'nope'"], "matches no episode"),
        (["--version", "v1"], "expected X.Y.Z"),
    ]
    for extra, message in cases:
        out = tmp_path / "out"
        assert _build(labelled_lake, out, *extra) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("affordlake: error:") and message in err[0]
        assert not out.exists()
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    assert _build(labelled_lake, full) == 2
    assert "not an empty folder" in capsys.readouterr().err
    assert [p.name for p in full.iterdir()] == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["full"]  # no temp folders left
    archive = Path(f"{bundle}.tar.zst").read_bytes()
    truncated = tmp_path / "cut.tar.zst"
    truncated.write_bytes(archive[: len(archive) // 2])
    assert main(["release", "verify", str(truncated)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "truncated or corrupt archive" in err[0]
    tampered = tmp_path / "bad.tar.zst"
    data = bytearray(archive)
    data[len(data) // 3] ^= 0x55
    tampered.write_bytes(bytes(data))
    rc = main(["release", "verify", str(tampered)])
    cap = capsys.readouterr()
    assert rc in (1, 2)
    if rc == 2:
        assert "truncated or corrupt archive" in cap.err
    else:
        assert "altered" in cap.out or "unreadable" in cap.out


def test_unsafe_names_in_manifest_and_archive_are_named(bundle: Path, tmp_path, capsys):
    import io
    import tarfile

    import zstandard

    copy = tmp_path / "rel"
    shutil.copytree(bundle, copy)
    with open(copy / layout.MANIFEST, "a") as f:
        f.write(f"{'0' * 64}  ../outside.txt\n{'1' * 64}  /etc/passwd\n")
    archive = tmp_path / "rel.tar.zst"
    with (
        open(archive, "wb") as raw,
        zstandard.ZstdCompressor().stream_writer(raw) as zst,
        tarfile.open(fileobj=zst, mode="w|") as tar,
    ):
        tar.add(copy, arcname="rel")
        evil = tarfile.TarInfo("rel/../evil.txt")
        evil.size = 4
        tar.addfile(evil, io.BytesIO(b"evil"))
        link = tarfile.TarInfo("rel/data/link")
        link.type, link.linkname = tarfile.SYMTYPE, "/etc/passwd"
        tar.addfile(link)
    assert main(["release", "verify", str(archive)]) == 1
    out = capsys.readouterr().out
    assert "rel/../evil.txt: archive member refused: path with '..'" in out
    assert "rel/data/link: archive member refused: link or special file" in out
    assert "../outside.txt: path with '..' in manifest-sha256.txt" in out
    assert "/etc/passwd: absolute path in manifest-sha256.txt" in out
    assert not (tmp_path / "evil.txt").exists()


def test_a_large_table_is_split_and_every_reader_follows(labelled_lake, tmp_path, monkeypatch):
    import mlcroissant as mlc

    from affordlake.release.build import build_release
    from affordlake.release.verify import verify_release

    out = tmp_path / "split"
    build_release(labelled_lake, out, "1.0.0", video=False, max_table_bytes=8000)
    parts = sorted(p.name for p in (out / layout.TABLES_DIR).glob("episodes-*.parquet"))
    assert len(parts) >= 2 and not (out / layout.table_file("episodes")).exists()
    assert verify_release(out).ok
    records = list(mlc.Dataset(jsonld=out / layout.CROISSANT).records("episodes"))
    assert len(records) == 18
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HOME", str(tmp_path / "hf"))
    import datasets

    ds = datasets.load_dataset(str(out), "episodes", cache_dir=str(tmp_path / "hf" / "c"))
    assert ds["train"].num_rows == 18


def _resign(root: Path) -> None:
    """Rewrite the manifests and sizes to match the files: tampering that hashes cannot see."""
    from affordlake.release.bag import manifest_text, sha256_file

    payload = {p.relative_to(root).as_posix(): p for p in (root / "data").rglob("*") if p.is_file()}
    (root / layout.MANIFEST).write_text(
        manifest_text({r: sha256_file(p) for r, p in payload.items()})
    )
    info = json.loads((root / layout.RELEASE_INFO).read_text())
    info["files"] = {r: p.stat().st_size for r, p in sorted(payload.items())}
    (root / layout.RELEASE_INFO).write_text(json.dumps(info))
    bag_info = (root / layout.BAG_INFO).read_text().splitlines()
    oxum = f"{sum(p.stat().st_size for p in payload.values())}.{len(payload)}"
    lines = [f"Payload-Oxum: {oxum}" if x.startswith("Payload-Oxum") else x for x in bag_info]
    (root / layout.BAG_INFO).write_text("\n".join(lines) + "\n")
    tags = {n: sha256_file(root / n) for n in layout.TAG_FILES}
    (root / layout.TAG_MANIFEST).write_text(manifest_text(tags))


def test_verify_checks_references_and_streams_beyond_the_hashes(bundle: Path, tmp_path, capsys):
    import pyarrow as pa
    import pyarrow.parquet as pq

    copy = tmp_path / "copy"
    shutil.copytree(bundle, copy)
    path = copy / layout.table_file("responses")
    table = pq.read_table(path)
    ids = table["episode_id"].to_pylist()
    ids[0] = "ghost-episode"
    table = table.set_column(
        table.schema.get_field_index("episode_id"), "episode_id", pa.array(ids)
    )
    pq.write_table(table, path, compression="zstd")
    video = sorted((copy / "data/videos").rglob("*.mp4"))[1]
    video.write_bytes(b"\x00" * 4096)
    _resign(copy)
    assert main(["release", "verify", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "sha256" not in out and "altered" not in out
    assert (
        "data/tables/responses.parquet: 1 rows whose episode_id is not in episodes.episode_id"
        " (e.g. 'ghost-episode')" in out
    )
    assert f"{video.relative_to(copy).as_posix()}: MP4 unreadable" in out
