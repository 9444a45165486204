"""The quality policies on a lake built by real ingest: what each keeps, and by which rule.

paper (Sec. IV-C): the source's flags and at most 10 answers per participant;
strict: paper plus "the canonical label is among the ticked labels".

The lake (28 answers; worker A's rows are written latest first, so the cap
must follow submitted_at, not the line):
- worker A: 12 answers in batch 1, e0 ... e11, at minutes 0 ... 11; the one at
  minute 3 has its canonical label outside the ticked ones, and so has the one
  at minute 11; batch 2: a 13th on e12;
- worker B: b0 canonical outside, b1 flagged by its source ("too fast"),
  b2 "nothing" with no box ticked (an answer), b3 both flagged and outside;
- an in_the_wild participant W with 11 sentences (no surveys: no cap).
"""

from __future__ import annotations

import json

import pytest
from responses_helpers import good, write_csv
from toy_lake import make_lake

from affordlake import tables
from affordlake.cli import main
from affordlake.errors import AffordlakeError
from affordlake.ingest.responses import ingest_responses
from affordlake.queries.runner import run_query
from affordlake.schemas.quality_policy import CANONICAL_OUTSIDE_VALID, OVER_CAP
from affordlake.schemas.vocabulary import DEFAULT_LABELS

EPISODES = [f"e{i}" for i in range(13)]


def _a(minute: int, **over: str) -> dict:
    return good(EPISODES, minute, participant_id="worker-A", response_id=f"a{minute}",
                submitted_at=f"2025-10-09T07:{minute:02d}:00Z", **over)  # fmt: skip


def _b(i: int, **over: str) -> dict:
    return good(EPISODES, i, participant_id="worker-B", response_id=f"b{i}", **over)


def _wild(i: int) -> dict:
    return good(EPISODES, i, participant_id="visitor-W", response_id=f"w{i}",
                source="in_the_wild", episode_id="", canonical_label="", valid_labels="",
                freeform=f"pushed it {i}", submitted_at=f"2025-10-09T08:{i:02d}:00Z")  # fmt: skip


OUTSIDE = {"valid_labels": "touch", "canonical_label": "push"}
BATCH_1 = [_a(m, **(OUTSIDE if m in (3, 11) else {})) for m in reversed(range(12))] + [
    _b(0, **OUTSIDE),
    _b(1, passed_quality_checks="false", quality_reason="too fast"),
    _b(2, valid_labels="", canonical_label="nothing"),
    _b(3, passed_quality_checks="false", quality_reason="too fast", **OUTSIDE),
] + [_wild(i) for i in range(11)]  # fmt: skip
BATCH_2 = [_a(12)]

# (policy, rule) -> answers, as the module docstring works them out
EXPECTED = {
    ("paper", "kept"): 23,  # 28 - b1, b3 - A's 11th, 12th, 13th
    ("paper", "flagged"): 2,
    ("paper", "cap"): 3,
    ("paper", "canonical_outside_valid"): 0,
    ("strict", "kept"): 21,  # also without a3 and b0
    ("strict", "flagged"): 2,
    ("strict", "cap"): 3,
    ("strict", "canonical_outside_valid"): 2,
}


@pytest.fixture(scope="module")
def lake(tmp_path_factory):
    root = tmp_path_factory.mktemp("quality")
    lake = make_lake(
        root / "lake",
        [],
        labels=[label for label, _ in DEFAULT_LABELS],
        episodes=[{"episode_id": e} for e in EPISODES],
    )
    for name, rows in (("one", BATCH_1), ("two", BATCH_2)):
        report = ingest_responses(lake.root, write_csv(root / f"{name}.csv", rows), fmt="csv")
        assert (report.accepted, report.rejected) == (len(rows), 0)
    return lake


def test_ingest_flags_each_rule_with_its_reason(lake):
    got = {
        r["response_id"]: (r["passed_quality_checks"], r["quality_reason"])
        for r in tables.read_table(lake, "responses").to_pylist()
    }
    assert got["a3"] == (False, CANONICAL_OUTSIDE_VALID)
    assert got["a9"] == (True, None)  # the 10th by time (written third in the file)
    assert got["a10"] == (False, OVER_CAP)
    assert got["a11"] == (False, f"{CANONICAL_OUTSIDE_VALID}; {OVER_CAP}")
    assert got["a12"] == (False, OVER_CAP)  # the earlier batch's answers count first
    assert got["b2"] == (True, None)
    assert got["b3"] == (False, f"too fast; {CANONICAL_OUTSIDE_VALID}")
    assert all(got[f"w{i}"] == (True, None) for i in range(11))  # in_the_wild: no cap


def test_quality_checks_gives_the_documented_counts_per_policy_and_rule(lake):
    rows = run_query(lake, "quality_checks").to_pylist()
    assert {(r["policy"], r["rule"]): r["answers"] for r in rows} == EXPECTED
    assert [r["policy"] for r in rows] == ["paper"] * 4 + ["strict"] * 4
    assert rows[0]["share"] == pytest.approx(23 / 28)


def _training_ids(lake, policy: str) -> set[str]:
    table = run_query(lake, "training_set", {"quality_policy": policy})
    return set(table.column("response_id").to_pylist())


def test_every_query_counts_what_its_policy_keeps(lake):
    a_kept = {f"a{m}" for m in range(10)}
    assert _training_ids(lake, "paper") == a_kept | {"b0", "b2"}
    assert _training_ids(lake, "strict") == (a_kept - {"a3"}) | {"b2"}
    assert _training_ids(lake, "paper") == _training_ids(lake, "strict") | {"a3", "b0"}
    for policy, kept in (("paper", 23), ("strict", 21)):
        stats = run_query(lake, "participant_stats", {"quality_policy": policy}).to_pylist()
        assert (stats[0]["metric"], stats[0]["responses"]) == ("total", kept)
    default = run_query(lake, "participant_stats").to_pylist()[0]["responses"]
    assert default == 23  # the default is the paper's
    everyone = run_query(lake, "participant_stats", {"passed_only": False}).to_pylist()
    assert everyone[0]["responses"] == 28


def test_the_pair_queries_follow_the_policy(lake):
    # touch+push listed by A's kept answers other than a3 (touch only) and by no B answer
    def touch_push(policy: str) -> int:
        rows = run_query(lake, "cooccurrence", {"quality_policy": policy, "min_labels": 1})
        return next(r["value"] for r in rows.to_pylist() if (r["a"], r["b"]) == ("touch", "push"))

    assert touch_push("paper") == touch_push("strict") == 9

    def touch(policy: str) -> int:  # the diagonal: a3 and b0 tick touch alone
        rows = run_query(lake, "cooccurrence", {"quality_policy": policy, "min_labels": 1})
        return next(r["value"] for r in rows.to_pylist() if (r["a"], r["b"]) == ("touch", "touch"))

    assert (touch("paper"), touch("strict")) == (11, 9)


def test_an_unknown_policy_is_one_error_naming_it(lake, capsys):
    with pytest.raises(AffordlakeError, match="quality_policy='lenient' is not one of paper"):
        run_query(lake, "training_set", {"quality_policy": "lenient"})
    assert main(["query", "distractor_moves", "--lake", str(lake.root),
                 "--quality-policy", "strict"]) != 0  # fmt: skip
    assert "has no quality policy" in capsys.readouterr().err


def test_the_cli_option_sets_the_query_s_policy(lake, capsys):
    counts = {}
    for policy in ("paper", "strict"):
        assert main(["query", "training_set", "--lake", str(lake.root), "--format", "json",
                     "--quality-policy", policy]) == 0  # fmt: skip
        counts[policy] = len(json.loads(capsys.readouterr().out))
    assert counts == {"paper": 12, "strict": 10}
