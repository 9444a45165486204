"""The crowdsourcing round trip: HIT files out, the platform's batch-results CSV back in.

The batch-results file is built the way the platform writes one: its fixed
columns in order, approval-rate strings, platform dates, ``Input.*`` from the
HIT input CSV, and ``Answer.taskAnswers`` serialised from the fields the
generated template actually contains (so template and reader must agree).
"""

from __future__ import annotations

import csv
import io
import json
import shutil
from html.parser import HTMLParser

import pytest
from mturk_format import FIXED

from affordlake.cli import main
from affordlake.ingest.episodes import ingest_episodes
from affordlake.ingest.responses import ingest_responses
from affordlake.queries.connection import connect
from affordlake.schemas.vocabulary import DEFAULT_LABELS


class _Fields(HTMLParser):
    """The form fields of the template: name -> list of values (checkbox/radio) or None."""

    def __init__(self) -> None:
        super().__init__()
        self.groups: dict[str, list[str]] = {}
        self.texts: list[str] = []
        self.tags: set[str] = set()

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        self.tags.add(tag)
        if tag == "crowd-checkbox" or (tag == "input" and a.get("type") == "radio"):
            self.groups.setdefault(a["name"], []).append(a["value"])
        elif tag == "crowd-input":
            self.texts.append(a["name"])


def _task_answers(fields: _Fields, text: dict[str, str], chosen: dict[str, set[str]]) -> str:
    """Serialise an answer as crowd-form does: groups as nested booleans, text as strings."""
    obj: dict = {name: text[name] for name in fields.texts}
    for name, values in fields.groups.items():
        obj[name] = {v: v in chosen.get(name, set()) for v in values}
    obj["video_ended"] = True
    return json.dumps([obj], separators=(",", ":"))


@pytest.fixture()
def lake(sim_lake, tmp_path):
    root = tmp_path / "lake"
    shutil.copytree(sim_lake, root)
    ingest_episodes(root)
    return root


def test_hit_files_and_batch_results_round_trip(lake, tmp_path, capsys):
    out = tmp_path / "hit"
    assert (
        main(
            [
                "survey",
                "hit",
                "--lake",
                str(lake),
                "--out",
                str(out),
                "--video-base-url",
                "https://example.org/lake/videos/",
            ]
        )
        == 0
    )
    rows = list(csv.DictReader((out / "hit-input.csv").open()))
    assert list(rows[0]) == ["episode_id", "video_url"]
    assert len(rows) == len(list((lake / "videos").glob("*/*.mp4")))
    first = rows[0]
    object_id = first["episode_id"].rsplit("-s", 1)[0]
    assert (
        first["video_url"]
        == f"https://example.org/lake/videos/{object_id}/{first['episode_id']}.mp4"
    )

    template = (out / "hit-template.html").read_text()
    assert "${video_url}" in template and "<crowd-form>" in template
    fields = _Fields()
    fields.feed(template)
    labels = [label for label, _ in DEFAULT_LABELS]
    assert fields.groups["valid"] == labels and fields.groups["canonical"] == labels
    assert fields.groups["robot_familiarity"] == ["never", "lt10", "gt10"]
    assert fields.groups["sex"] == ["female", "male", "undisclosed"]
    assert fields.groups["english_first"] == ["yes", "no"]
    assert fields.texts == ["freeform"]

    answers = [
        # (worker, status, text, ticks)
        (
            "A1WORKERONE",
            "Approved",
            "pushed",
            {
                "valid": {"touch", "push"},
                "canonical": {"push"},
                "robot_familiarity": {"never"},
                "sex": {"female"},
                "english_first": {"yes"},
            },
        ),
        (
            "A2WORKERTWO",
            "Submitted",
            "did nothing to",
            {
                "valid": {"nothing", "miss"},
                "canonical": {"nothing"},
                "robot_familiarity": {"gt10"},
                "sex": {"undisclosed"},
                "english_first": {"no"},
            },
        ),
        (
            "A3SPAMMER",
            "Rejected",
            "x",
            {
                "valid": set(),
                "canonical": {"catch"},
                "robot_familiarity": {"never"},
                "sex": {"male"},
                "english_first": {"yes"},
            },
        ),
    ]
    header = [
        *FIXED,
        "Input.episode_id",
        "Input.video_url",
        "Answer.taskAnswers",
        "Approve",
        "Reject",
    ]
    buf = io.StringIO()
    writer = csv.writer(buf, quoting=csv.QUOTE_ALL, lineterminator="\r\n")
    writer.writerow(header)
    for i, (worker, status, text, ticks) in enumerate(answers):
        fixed = {
            "HITId": "3Z8UJEJOCZEG603II1EL4BE2PV0930",
            "HITTypeId": "3AQH4DMU2BSTH1Z4OY9C7ACZ1YTEV2",
            "Title": "What did the robot do?",
            "Description": "Watch a short video and describe it",
            "Keywords": "video, robot, label",
            "Reward": "$0.10",
            "CreationTime": "Thu Oct 09 07:00:00 UTC 2025",
            "MaxAssignments": "3",
            "RequesterAnnotation": "BatchId:5123456;OriginalHitTemplateId:928390;",
            "AssignmentDurationInSeconds": "600",
            "AutoApprovalDelayInSeconds": "259200",
            "Expiration": "Thu Oct 16 07:00:00 UTC 2025",
            "NumberOfSimilarHITs": "",
            "LifetimeInSeconds": "",
            "AssignmentId": f"3KAKFY4PGU1LGXM77JAK2700NGCI3{i}",
            "WorkerId": worker,
            "AssignmentStatus": status,
            "AcceptTime": f"Thu Oct 09 07:3{i}:02 UTC 2025",
            "SubmitTime": f"Thu Oct 09 07:3{i}:50 UTC 2025",
            "AutoApprovalTime": "Sun Oct 12 07:31:50 UTC 2025",
            "ApprovalTime": "Fri Oct 10 08:00:00 UTC 2025" if status == "Approved" else "",
            "RejectionTime": "Fri Oct 10 08:00:00 UTC 2025" if status == "Rejected" else "",
            "RequesterFeedback": "",
            "WorkTimeInSeconds": "48",
            "LifetimeApprovalRate": "100% (12/12)" if i else "0% (0/0)",
            "Last30DaysApprovalRate": "100% (12/12)",
            "Last7DaysApprovalRate": "100% (3/3)",
        }
        writer.writerow(
            [
                *(fixed[c] for c in FIXED),
                first["episode_id"],
                first["video_url"],
                _task_answers(fields, {"freeform": text}, ticks),
                "",
                "",
            ]
        )
    results = tmp_path / "Batch_5123456_batch_results.csv"
    results.write_text(buf.getvalue())

    report = ingest_responses(lake, results, fmt="mturk")
    assert (report.accepted, report.rejected, report.skipped_rejected_assignments) == (2, 0, 1)
    got = (
        connect(lake)
        .execute(
            "SELECT r.canonical_label, r.freeform, r.source, r.passed_quality_checks, p.sex,"
            " (SELECT list(label ORDER BY label) FROM response_labels l WHERE l.response_id = r.response_id)"
            " FROM responses r JOIN participants p USING (participant_id) ORDER BY r.submitted_at"
        )
        .fetchall()
    )
    assert got == [
        ("push", "pushed", "mturk", True, "female", ["push", "touch"]),
        ("nothing", "did nothing to", "mturk", True, "undisclosed", ["miss", "nothing"]),
    ]
