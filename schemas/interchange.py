"""The responses interchange fields (docs/responses-format.md): one row per answer.

What every producer of answers (the simulated crowd, the web survey's export,
a platform's CSV) writes and the responses ingest reads.
"""

from __future__ import annotations

INPUT_FORMATS = ("csv", "jsonl", "mturk")  # the files ingest responses reads
SOURCES = ("simulated", "web", "mturk", "in_the_wild")
# Which simulated crowd answered (survey/crowd.py): ``image`` perceives what the video
# shows, ``logged`` the logged physics (every simulated answer before it). Null for people.
CROWD_VERSIONS = ("image", "logged")
DEFAULT_CROWD_VERSION = "image"  # what the video shows (docs/simulated-crowd.md)
TRUE_WORDS = ("true", "yes", "1")
FALSE_WORDS = ("false", "no", "0")

REQUIRED = (
    "episode_id",
    "participant_id",
    "valid_labels",
    "canonical_label",
    "freeform",
    "robot_familiarity",
    "sex",
    "english_first",
    "submitted_at",
)
OPTIONAL = (
    "response_id",
    "source",
    "work_time_s",
    "passed_quality_checks",
    "quality_reason",
    "crowd_version",
)
FIELDS = (*REQUIRED, *OPTIONAL)
