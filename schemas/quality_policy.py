"""Which answers an analysis keeps: the quality policies, named here and decided in SQL.

The paper (Sec. V-A) discards "responses that failed the quality checks
described in Section IV-C", and Sec. IV-C names three: "we limited each
participant to a maximum of 10 surveys" and "We limited our study to
participants located in the United States (to improve English skill) and
with a 85%+ MTurk approval rating". The last two are the platform's
qualifications: MTurk applies them before a worker sees the task, so no
answer in a lake fails them; what the collecting source flagged
(``passed_quality_checks`` false: a file's own flag, the web survey's
video and attention checks) stands for them. The project adds one rule of
its own at ingest (``ingest/validate.py``): a canonical label not among the
answer's ticked valid labels.

- ``paper``: the source's flags and the 10-answer cap; an answer flagged only
  for its canonical label outside the valid ones is kept;
- ``strict``: ``paper`` plus that rule (what every analysis used before).

Ingest writes each rule that flags an answer into ``quality_reason`` (the cap:
a participant's answers after their 10th, by submitted_at, earlier batches
first); the one place that applies a policy is the ``judged_responses(policy)``
macro of ``queries/_quality.sql``, which every query that counts answers reads.
"""

from __future__ import annotations

from affordlake.errors import AffordlakeError

PAPER = "paper"
STRICT = "strict"
QUALITY_POLICIES = (PAPER, STRICT)
# "Where the paper specifies a protocol, run it exactly": Sec. IV-C's checks.
DEFAULT_QUALITY_POLICY = PAPER
# Sec. IV-C: "we limited each participant to a maximum of 10 surveys".
SURVEYS_PER_PARTICIPANT = 10
# The quality_reason ingest (ingest/validate.py) writes for each rule:
# the project's own rule (``nothing`` with no box ticked passes) ...
CANONICAL_OUTSIDE_VALID = "canonical label not among the valid labels"
# ... and the paper's cap.
OVER_CAP = f"more than {SURVEYS_PER_PARTICIPANT} answers from this participant (Sec. IV-C cap)"
# judged_responses' ``dropped_by``: the first rule that drops an answer, in this order.
DROPPED_FLAGGED = "flagged"  # another reason: the source's own flag
DROPPED_CAP = "cap"  # the participant's answers after their 10th (by submitted_at)
DROPPED_CANONICAL = "canonical_outside_valid"  # strict only
DROP_RULES = (DROPPED_FLAGGED, DROPPED_CAP, DROPPED_CANONICAL)


def check_quality_policy(policy: str, where: str = "--quality-policy") -> str:
    """``policy`` if it is one of ``QUALITY_POLICIES``, else a one-line error naming ``where``."""
    if policy not in QUALITY_POLICIES:
        raise AffordlakeError(
            f"{where}: unknown quality policy {policy!r} (choose {' or '.join(QUALITY_POLICIES)})"
        )
    return policy
