"""MTurk's batch-results CSV as the platform writes it: test data shared by three tests.

The fixed columns, in the platform's order (../shared/notes/crowdsourcing-formats.md);
then one ``Input.<name>`` per HIT input column, the answers, ``Approve``, ``Reject``.
"""

from __future__ import annotations

import csv
import io
import json

from affordlake.schemas.vocabulary import DEFAULT_LABELS

FIXED = [
    "HITId",
    "HITTypeId",
    "Title",
    "Description",
    "Keywords",
    "Reward",
    "CreationTime",
    "MaxAssignments",
    "RequesterAnnotation",
    "AssignmentDurationInSeconds",
    "AutoApprovalDelayInSeconds",
    "Expiration",
    "NumberOfSimilarHITs",
    "LifetimeInSeconds",
    "AssignmentId",
    "WorkerId",
    "AssignmentStatus",
    "AcceptTime",
    "SubmitTime",
    "AutoApprovalTime",
    "ApprovalTime",
    "RejectionTime",
    "RequesterFeedback",
    "WorkTimeInSeconds",
    "LifetimeApprovalRate",
    "Last30DaysApprovalRate",
    "Last7DaysApprovalRate",
]

HEADER = [*FIXED, "Input.episode_id", "Input.video_url", "Answer.taskAnswers", "Approve", "Reject"]
LABELS = [label for label, _ in DEFAULT_LABELS]


def answer(
    valid=("touch", "push"),
    canonical="push",
    fam="never",
    sex="female",
    english="yes",
    video_ended=True,
    freeform="pushed",
) -> str:
    body = {
        "freeform": freeform,
        "valid": {lab: lab in valid for lab in LABELS},
        "canonical": {lab: lab == canonical for lab in LABELS},
        "robot_familiarity": {k: k == fam for k in ("never", "lt10", "gt10")},
        "sex": {k: k == sex for k in ("female", "male", "undisclosed")},
        "english_first": {k: k == english for k in ("yes", "no")},
        "video_ended": video_ended,
    }
    return json.dumps([body])


def assignment(n: int, episode: str, status="Submitted", worker=None, submit=None, **ans) -> dict:
    row = dict.fromkeys(HEADER, "")
    row |= {
        "HITId": f"3HIT{n // 3:05d}",
        "HITTypeId": "3TYPE0001",
        "Title": "Describe what the robot did",
        "Description": "Watch a 5 second video and describe what happened",
        "Keywords": "video, robot, labeling",
        "Reward": "$0.10",
        "CreationTime": "Thu Oct 09 06:00:00 UTC 2025",
        "MaxAssignments": "3",
        "AssignmentDurationInSeconds": "600",
        "AutoApprovalDelayInSeconds": "259200",
        "Expiration": "Thu Oct 16 06:00:00 UTC 2025",
        "LifetimeInSeconds": "604800",
        "AssignmentId": f"3ASSIGN{n:07d}",
        "WorkerId": worker or f"A1WORKER{n:04d}",
        "AssignmentStatus": status,
        "AcceptTime": "Thu Oct 09 07:29:30 UTC 2025",
        "SubmitTime": submit or "Thu Oct 09 07:30:20 UTC 2025",
        "AutoApprovalTime": "Sun Oct 12 07:30:20 UTC 2025",
        "ApprovalTime": "Fri Oct 10 09:00:00 UTC 2025" if status == "Approved" else "",
        "RejectionTime": "Fri Oct 10 09:00:00 UTC 2025" if status == "Rejected" else "",
        "RequesterFeedback": "did not watch the video" if status == "Rejected" else "",
        "WorkTimeInSeconds": "50",
        "LifetimeApprovalRate": "100% (12/12)" if n % 2 else "0% (0/0)",
        "Last30DaysApprovalRate": "100% (3/3)",
        "Last7DaysApprovalRate": "0% (0/0)",
        "Input.episode_id": episode,
        "Input.video_url": f"https://example.org/videos/{episode}.mp4",
        "Answer.taskAnswers": answer(**ans),
    }
    return row


def write(path, rows):
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=HEADER, quoting=csv.QUOTE_ALL, lineterminator="\r\n")
    w.writeheader()
    w.writerows(rows)
    path.write_text(buf.getvalue())
    return path
