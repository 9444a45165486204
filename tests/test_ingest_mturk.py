"""An MTurk batch-results file as the platform writes it, for the survey's crowd-form HIT."""

from __future__ import annotations

import json
import shutil

import pytest
from mturk_format import assignment, write

from affordlake import tables
from affordlake.cli import main
from affordlake.ingest.episodes import ingest_episodes
from affordlake.ingest.mturk import parse_mturk_time
from affordlake.ingest.pseudonym import pseudonymise
from affordlake.ingest.responses import ingest_responses
from affordlake.lake import Lake


@pytest.fixture(scope="module")
def known(sim_lake, tmp_path_factory):
    root = tmp_path_factory.mktemp("mturk") / "lake"
    shutil.copytree(sim_lake, root, ignore=shutil.ignore_patterns("*.mp4", "vhacd"))
    ingest_episodes(root)
    return root, sorted(tables.read_table(Lake(root), "episodes")["episode_id"].to_pylist())


@pytest.fixture
def lake(known, tmp_path):
    root = tmp_path / "lake"
    for part in ("meta", "tables"):
        shutil.copytree(known[0] / part, root / part)
    return Lake(root)


def test_times_as_the_platform_writes_them():
    assert parse_mturk_time("Thu Oct 09 07:30:20 UTC 2025") == "2025-10-09T07:30:20+00:00"
    assert parse_mturk_time("Wed Jun 05 12:00:00 PDT 2019") == "2019-06-05T19:00:00+00:00"
    assert parse_mturk_time("2025-10-09") is None


def test_batch_results_file(lake, known, tmp_path, capsys):
    eps = known[1]
    rows = [
        assignment(1, eps[0], "Approved"),
        assignment(2, eps[1], worker="A1WORKER0001", submit="Wed Jun 05 12:00:00 PDT 2019"),
        assignment(3, eps[2], "Rejected"),  # skipped, counted
        assignment(4, eps[3], valid=("tip",), canonical="push", video_ended=False),
        assignment(5, eps[4], canonical=None),  # no canonical ticked
        assignment(1, eps[5]),  # duplicate AssignmentId
        assignment(6, "not-an-episode"),
        assignment(7, eps[6]),  # two familiarity boxes ticked (below)
        assignment(8, eps[7], submit="yesterday"),
    ]
    body = json.loads(rows[7]["Answer.taskAnswers"])
    body[0]["robot_familiarity"] = {"never": True, "lt10": True, "gt10": False}  # two ticked
    rows[7]["Answer.taskAnswers"] = json.dumps(body)
    path = write(tmp_path / "Batch_5012345_batch_results.csv", rows)
    argv = ["ingest", "responses", "--lake", str(lake.root), "--input-format", "mturk", str(path)]
    rc = main([*argv, "--allow-rejects"])
    err = capsys.readouterr()
    assert rc == 0
    assert "9 rows: 3 accepted, 5 rejected, 1 rejected assignments skipped" in err.out
    assert f"{path}:6: Answer.taskAnswers.canonical: canonical label missing" in err.err
    assert (
        f"{path}:7: AssignmentId: duplicate AssignmentId '3ASSIGN0000001' (first at line 2)"
        in err.err
    )
    assert f"{path}:8: Input.episode_id: unknown episode 'not-an-episode'" in err.err
    assert f"{path}:9: Answer.taskAnswers.robot_familiarity: bad enum value 'never|lt10'" in err.err
    assert f"{path}:10: SubmitTime: unparseable date 'yesterday'" in err.err

    responses = {r["episode_id"]: r for r in tables.read_table(lake, "responses").to_pylist()}
    assert set(responses) == {eps[0], eps[1], eps[3]}
    first = responses[eps[0]]
    assert first["source"] == "mturk" and first["work_time_s"] == 50.0
    assert first["response_id"].startswith("mturk-") and "3ASSIGN" not in first["response_id"]
    assert first["participant_id"] == pseudonymise(lake.root, "A1WORKER0001")
    assert responses[eps[1]]["participant_id"] == first["participant_id"]  # same worker
    assert responses[eps[1]]["submitted_at"].isoformat() == "2019-06-05T19:00:00+00:00"
    flagged = responses[eps[3]]
    assert flagged["passed_quality_checks"] is False
    assert "video not watched to the end" in flagged["quality_reason"]
    assert "canonical label not among the valid labels" in flagged["quality_reason"]
    assert tables.table_rows(lake, "participants") == 2
    people = tables.read_table(lake, "participants").to_pylist()
    assert {p["robot_familiarity"] for p in people} == {"never"}
    assert {p["english_first"] for p in people} == {True}
    # accepted + rejected + skipped = input rows; no raw WorkerId in any table
    report = ingest_responses(lake.root, path, fmt="mturk")
    assert report.already_ingested
    for part in lake.tables_dir.rglob("*.parquet"):
        assert b"A1WORKER" not in part.read_bytes()


def test_not_a_batch_results_file(lake, tmp_path):
    path = tmp_path / "plain.csv"
    path.write_text("episode_id,participant_id\nx,y\n")
    argv = ["ingest", "responses", "--lake", str(lake.root), "--input-format", "mturk", str(path)]
    assert main(argv) == 2


def test_answer_shapes_a_real_crowd_form_submits(lake, known, tmp_path):
    """crowd-checkbox gives {"on": true}, a hidden input "true", a plain radio its value."""
    episode = known[1][0]
    body = {
        "freeform": "tipped",
        "valid": {"touch": {"on": True}, "tip": {"on": True}, "push": {"on": False}},
        "canonical": "tip",
        "robot_familiarity": "lt10",
        "sex": "male",
        "english_first": "no",
        "video_ended": "true",
    }
    row = assignment(1, episode)
    row["Answer.taskAnswers"] = json.dumps([body])
    report = ingest_responses(lake.root, write(tmp_path / "shapes.csv", [row]), fmt="mturk")
    assert (report.accepted, report.rejected) == (1, 0)
    resp = tables.read_table(lake, "responses").to_pylist()[0]
    assert resp["canonical_label"] == "tip"
    assert resp["passed_quality_checks"] is True
    labels = sorted(tables.read_table(lake, "response_labels")["label"].to_pylist())
    assert labels == ["tip", "touch"]
    person = tables.read_table(lake, "participants").to_pylist()[0]
    assert (person["robot_familiarity"], person["sex"], person["english_first"]) == (
        "lt10",
        "male",
        False,
    )
