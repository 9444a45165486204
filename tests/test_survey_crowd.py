"""The simulated crowd: paper targets, determinism by seed, and what lands in the lake."""

from __future__ import annotations

import shutil

import pytest

from affordlake.ingest.episodes import ingest_episodes
from affordlake.lake import Lake
from affordlake.queries.connection import connect
from affordlake.schemas.vocabulary import DEFAULT_LABELS
from affordlake.survey.crowd import LOGGED, crowd_rows, load_cues, object_dims, simulate_crowd
from affordlake.survey.crowd_stats import TARGETS, crowd_stats, format_stats

LABELS = [label for label, _ in DEFAULT_LABELS]


@pytest.fixture(scope="module")
def crowd_lake(sim_lake, tmp_path_factory):
    root = tmp_path_factory.mktemp("crowd") / "lake"
    shutil.copytree(sim_lake, root)
    ingest_episodes(root)
    return root, simulate_crowd(root, responses=448, seed=0, crowd_version="image")


def test_crowd_matches_the_papers_numbers(crowd_lake):
    """On support-frame episodes (the default) the crowd's own statistics hold.

    All of them for crowd version logged, whose constants were set on such
    episodes. Crowd version image is not calibrated to them: its
    share of answers with at most one valid label follows how many episodes
    show no visible change (a "nothing" answer ticks at most one), so there it
    depends on the episodes as the canonical "nothing" share does (0.49 on
    sim_lake, against 0.57); the others hold.
    """
    root, summary = crowd_lake
    print("\n" + format_stats(summary.stats))
    assert summary.responses == 448 and summary.accepted == 448
    image_problems = summary.stats.problems(episode_dependent=False)
    assert [p for p in image_problems if not p.startswith("share_le1_valid")] == []
    lake = Lake(root)
    rows = crowd_rows(load_cues(lake, LOGGED), LABELS, 448, 0, object_dims(lake), version=LOGGED)
    logged = crowd_stats(rows, LABELS)
    assert logged.problems(episode_dependent=False) == []
    share = logged.values["share_le1_valid"]
    assert abs(share - 0.57) <= TARGETS["share_le1_valid"][1]


@pytest.mark.slow
def test_crowd_matches_every_paper_number_on_centroid_frame_episodes(tmp_path):
    """The episodes the crowd was calibrated on (centroid frame, the tool pointing down, as
    every episode before schema 3), and its logged perception: every target holds."""
    from affordlake.schemas.tool_orientation import DOWN
    from affordlake.sim_logger.batch import simulate
    from affordlake.sim_logger.episode import SimParams

    lake = tmp_path / "lake"
    params = SimParams(action_frame="centroid").for_tool(DOWN)
    simulate(lake, episodes_per_object=2, video=False, workers=2, progress=False, params=params)
    ingest_episodes(lake)
    summary = simulate_crowd(lake, responses=448, seed=0, crowd_version=LOGGED)
    print("\n" + format_stats(summary.stats))
    assert summary.stats.problems() == []


def test_the_lake_holds_the_crowds_answers_as_simulated(crowd_lake):
    root, summary = crowd_lake
    con = connect(root)
    assert con.execute("SELECT DISTINCT source FROM responses").fetchall() == [("simulated",)]
    n, le1, most = con.execute(
        "WITH k AS (SELECT r.response_id, r.participant_id, count(l.label) AS n"
        "  FROM responses r LEFT JOIN response_labels l USING (response_id) GROUP BY ALL)"
        " SELECT count(*), avg((n <= 1)::int), (SELECT max(c) FROM"
        "  (SELECT count(*) AS c FROM responses GROUP BY participant_id))"
        " FROM k"
    ).fetchone()
    assert n == 448 and le1 == pytest.approx(summary.stats.values["share_le1_valid"])
    assert most <= 10
    assert con.execute("SELECT count(DISTINCT episode_id) FROM responses").fetchone()[0] == 18
    # Fewest-first assignment spreads the answers evenly: 448 / 18 = 24.9 each.
    lo, hi = con.execute(
        "SELECT min(c), max(c) FROM (SELECT count(*) c FROM responses GROUP BY episode_id)"
    ).fetchone()
    assert hi - lo <= 1
    # Same seed again: nothing new, nothing twice.
    again = simulate_crowd(root, responses=448, seed=0, crowd_version="image")
    assert again.accepted == 0
    assert connect(root).execute("SELECT count(*) FROM responses").fetchone() == (448,)


def test_same_seed_same_answers_other_seed_other_answers(crowd_lake):
    root, _ = crowd_lake
    cues = load_cues(Lake(root))
    a = crowd_rows(cues, LABELS, 300, seed=7)
    assert a == crowd_rows(cues, LABELS, 300, seed=7)
    b = crowd_rows(cues, LABELS, 300, seed=8)
    assert [r["canonical_label"] for r in a] != [r["canonical_label"] for r in b]


def test_crowd_perceives_trajectories_not_just_the_effect(crowd_lake):
    """Episodes without contact are 'nothing'/'miss' for everyone; tipping ones are never."""
    root, _ = crowd_lake
    cues = {c.episode_id: c for c in load_cues(Lake(root))}
    rows = crowd_rows(list(cues.values()), LABELS, 448, seed=0)
    untouched = []
    for row in rows:
        cue = cues[row["episode_id"]]
        if not cue.any_contact:
            assert row["canonical_label"] in ("nothing", "miss")
            untouched.append(set(row["valid_labels"]) <= {"nothing", "miss"})
        if cue.tilt_final_deg > 80 and cue.object_id not in (
            "055_baseball",
            "053_mini_soccer_ball",
        ):
            assert row["canonical_label"] not in ("nothing", "miss")
    # Only a slip of the mouse (0.5% per label) ticks anything else there.
    assert untouched and sum(untouched) / len(untouched) > 0.95


def test_stats_flag_a_lazy_crowd():
    rows = [
        {
            "participant_id": f"p{i}",
            "valid_labels": ["touch"],
            "canonical_label": "touch",
            "robot_familiarity": "never",
            "sex": "female",
            "english_first": True,
        }
        for i in range(100)
    ]
    problems = crowd_stats(rows, LABELS).problems()
    assert any(p.startswith("share_le1_valid") for p in problems)
    assert any("most common canonical" in p for p in problems)


def test_agreement_on_the_crowd(crowd_lake, tmp_path, capsys):
    import json

    from affordlake.cli import main

    root, _ = crowd_lake
    out = tmp_path / "labels.csv"
    assert main(["survey", "agreement", "--lake", str(root), "--json", "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out)
    # Agreement counts the answers the default quality policy (paper, Sec. IV-C) keeps. A
    # hurried simulated participant may tick a label other than their canonical one:
    # flagged by the rule every source shares (ingest/validate.py), as MTurk's reader
    # flags it, and kept by the paper's policy (strict would drop it).
    con = connect(root)
    passed, inconsistent = con.execute(
        "SELECT count(*) FILTER (passed_quality_checks), count(*) FILTER ("
        " canonical_label <> 'nothing' AND NOT list_contains(valid_labels, canonical_label))"
        " FROM responses"
    ).fetchone()
    assert 0 < inconsistent < 448 // 4 and passed == 448 - inconsistent
    assert report["episodes"] == 18 and report["responses"] == 448
    assert 0 < report["alpha_canonical"] < 1  # people disagree, but not at random
    assert all(ep["dawid_skene"] for ep in report["per_episode"])  # ~25 answers each
    assert len(out.read_text().splitlines()) == 19


CROWD_DIGEST = """
import hashlib, json, sys
from affordlake.lake import Lake
from affordlake.survey.crowd import crowd_rows, load_cues
from affordlake.schemas.vocabulary import DEFAULT_LABELS
rows = crowd_rows(load_cues(Lake(sys.argv[1])), [lb for lb, _ in DEFAULT_LABELS], 200, 3, None)
print(hashlib.sha256(json.dumps(rows, sort_keys=True).encode()).hexdigest())
"""


@pytest.mark.slow
def test_same_seed_same_answers_in_every_process(sim_lake):
    """Python salts str hashes per process: no draw may follow a set's order."""
    import os
    import subprocess
    import sys

    digests = {
        subprocess.run(
            [sys.executable, "-c", CROWD_DIGEST, str(sim_lake)],
            env={**os.environ, "PYTHONHASHSEED": salt},
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        for salt in ("1", "2", "3")
    }
    assert len(digests) == 1


def test_grasp_labels_are_what_labels_derive_makes_of_their_answers():
    from affordlake.ingest.label_derive import derive
    from affordlake.schemas.vocabulary import GRASP_LABELS
    from affordlake.survey.crowd_model import VERBS

    answers = [VERBS[label][0] for label, _ in GRASP_LABELS for _ in range(2)]
    derived = derive(answers)
    assert set(derived.kept) == {"nothing"} | {label for label, _ in GRASP_LABELS}
    assert {lb: derived.sentences[lb] for lb, _ in GRASP_LABELS} == dict(GRASP_LABELS)


def test_the_default_vocabulary_grows_for_grasps_only():
    from affordlake.schemas.vocabulary import (
        DEFAULT_LABELS,
        GRASP_LABELS,
        default_labels_table,
        lake_vocabulary,
    )

    empty = default_labels_table().slice(0, 0)
    lines, new = lake_vocabulary(empty, {"line", "poke", "sweep"})
    assert new and lines.column("label_id").to_pylist() == [lb for lb, _ in DEFAULT_LABELS]
    grown, new = lake_vocabulary(lines, {"line", "grasp"})  # a paper lake gets grasps
    assert new and grown.column("label_id").to_pylist() == [
        lb for lb, _ in DEFAULT_LABELS + GRASP_LABELS
    ]
    assert grown.column("label_order").to_pylist() == list(range(16))
    assert lake_vocabulary(grown, {"grasp"}) == (grown, False)
    own = lines.slice(0, 5)  # a vocabulary of its own (labels derive --write) stays
    assert lake_vocabulary(own, {"grasp"}) == (own, False)
