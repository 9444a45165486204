"""Property: random CSV rows; nothing is lost and exactly the rows breaking a rule are refused."""

from __future__ import annotations

import csv
import io
import shutil
import tempfile
from datetime import UTC, datetime
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from affordlake import tables
from affordlake.ingest.episodes import ingest_episodes
from affordlake.ingest.responses import ingest_responses
from affordlake.lake import Lake
from affordlake.schemas.vocabulary import DEFAULT_LABELS

VOCAB = {label for label, _ in DEFAULT_LABELS}
SOURCES = {"simulated", "web", "mturk", "in_the_wild"}
TIMES = {
    "2025-10-09T07:30:20Z": datetime(2025, 10, 9, 7, 30, 20, tzinfo=UTC),
    "2025-10-09": datetime(2025, 10, 9, tzinfo=UTC),
}
VALUES = {
    "response_id": ["", "", "r1", "r2"],
    "episode_id": ["@0", "@1", "@2", "nope", ""],
    "participant_id": ["w1", "w2", 'w,"3', ""],
    "source": ["web", "simulated", "in_the_wild", "mturk", "martian", " Web ", ""],
    "valid_labels": ["", "push", "push;touch", " Push ; tip ", "flip", "push;;flip"],
    "canonical_label": ["", "push", "nothing", "flip", "TIP"],
    "freeform": ["", "pushed", 'said "hi", then\nleft', "ünïcode"],
    "robot_familiarity": ["never", "LT10", "", "often"],
    "sex": ["female", "male", "undisclosed", "", "x"],
    "english_first": ["true", "No", "1", "", "maybe"],
    "submitted_at": [*TIMES, "", "nope"],
}
FIELDS = list(VALUES)

row_strategy = st.fixed_dictionaries({k: st.sampled_from(v) for k, v in VALUES.items()})


@pytest.fixture(scope="module")
def template(sim_lake, tmp_path_factory):
    root = tmp_path_factory.mktemp("prop") / "lake"
    shutil.copytree(sim_lake, root, ignore=shutil.ignore_patterns("*.mp4", "vhacd"))
    ingest_episodes(root)
    return root, sorted(tables.read_table(Lake(root), "episodes")["episode_id"].to_pylist())[:3]


def expected_rejects(rows: list[dict], known: set[str]) -> set[int]:
    """The rules of docs/responses-format.md, one row at a time (the oracle)."""
    bad: set[int] = set()
    clean: list[tuple[int, str, tuple | None]] = []
    for line, r in enumerate(rows, start=2):
        v = {k: x.strip() for k, x in r.items()}
        src = v["source"].lower()
        wild = src == "in_the_wild"
        labels = {x.strip().lower() for x in v["valid_labels"].split(";") if x.strip()}
        canon = v["canonical_label"].lower()
        fam, sex, eng = v["robot_familiarity"].lower(), v["sex"].lower(), v["english_first"].lower()
        broken = (
            src not in SOURCES
            or not v["participant_id"]
            or (not v["episode_id"] and not wild)
            or (v["episode_id"] and v["episode_id"] not in known)
            or not labels <= VOCAB
            or (not canon and not wild)
            or (canon and canon not in VOCAB)
            or (not v["freeform"] and wild)
            or (not fam and not wild)
            or (fam and fam not in {"never", "lt10", "gt10"})
            or (not sex and not wild)
            or (sex and sex not in {"female", "male", "undisclosed"})
            or (not eng and not wild)
            or (eng and eng not in {"true", "false", "yes", "no", "1", "0"})
            or v["submitted_at"] not in TIMES
        )
        if broken:
            bad.add(line)
            continue
        pid, ep = v["participant_id"], v["episode_id"]
        rid = v["response_id"] or (
            (src, pid, ep, TIMES[v["submitted_at"]], v["freeform"]) if wild else (src, pid, ep)
        )
        pair = (pid, ep) if ep and not wild else None
        clean.append((line, rid, pair))
    seen_ids, seen_pairs = set(), set()
    for line, rid, pair in clean:  # every clean row after the first of its group is refused
        if rid in seen_ids or (pair and pair in seen_pairs):
            bad.add(line)
        seen_ids.add(rid)
        if pair:
            seen_pairs.add(pair)
    return bad


@pytest.mark.slow  # a few hundred generated lakes
@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
@given(rows=st.lists(row_strategy, min_size=0, max_size=25))
def test_random_rows_keep_the_invariant(template, rows):
    root, eps = template
    rows = [
        r
        | {
            "episode_id": eps[int(r["episode_id"][1])]
            if r["episode_id"].startswith("@")
            else r["episode_id"]
        }
        for r in rows
    ]
    with tempfile.TemporaryDirectory() as tmp:
        lake = Lake(Path(tmp) / "lake")
        for part in ("meta", "tables"):
            shutil.copytree(root / part, lake.root / part)
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=FIELDS, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        path = Path(tmp) / "random.csv"
        path.write_text(buf.getvalue())
        # Physical lines differ from record numbers once a value holds a newline.
        first_lines, line = [], 2
        for r in rows:
            first_lines.append(line)
            line += sum(v.count("\n") for v in r.values()) + 0
            line += 1
        report = ingest_responses(lake.root, path, allow_rejects=True)
        assert report.input_rows == len(rows)
        assert report.accepted + report.rejected == len(rows)
        assert tables.table_rows(lake, "responses") == report.accepted
        rejected = tables.read_table(lake, "rejected_responses").to_pylist()
        assert len(rejected) == report.rejected
        by_record = {fl: n for n, fl in enumerate(first_lines, start=2)}
        got = {by_record[r["line"]] for r in rejected}
        assert got == expected_rejects(rows, set(eps))
        assert all(r["reason"] and r["source_file"] == "random.csv" for r in rejected)
