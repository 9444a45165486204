"""Every named query on one small hand-made lake; the expected numbers are worked out by hand.

The lake (vocabulary in label_order: nothing, miss, touch, push, knock, catch;
catch is ticked only by a response that failed the quality checks):

    resp  episode  participant  valid labels          canonical  freeform        passed
    r1    e1       p1           touch push            push       "pushed"        yes
    r2    e1       p2           touch push knock      knock      "Knocked  over" yes
    r3    e1       p3           touch                 touch      "touched"       yes
    r4    e2       p1           touch knock           knock      "knocked over"  yes
    r5    e2       p2           nothing miss          miss       "missed"        yes
    r6    e3       p3           (none)                nothing    "  pushed  "    yes
    r7    e3       p4           touch catch           catch      "grabbed"       NO
    r8    -        p5           (none, in_the_wild)   -          "Pushed"        yes

Responses with >= 2 valid labels that passed: r1, r2, r4, r5.
"""

from __future__ import annotations

import pytest
from toy_lake import make_lake

from affordlake.errors import AffordlakeError
from affordlake.queries.runner import run_query

VOCAB = ["nothing", "miss", "touch", "push", "knock", "catch"]


@pytest.fixture(scope="module")
def lake(tmp_path_factory):
    rows = [
        dict(
            response_id="r1",
            episode_id="e1",
            participant_id="p1",
            labels=["touch", "push"],
            canonical_label="push",
            freeform="pushed",
        ),
        dict(
            response_id="r2",
            episode_id="e1",
            participant_id="p2",
            labels=["touch", "push", "knock"],
            canonical_label="knock",
            freeform="Knocked  over",
        ),
        dict(
            response_id="r3",
            episode_id="e1",
            participant_id="p3",
            labels=["touch"],
            canonical_label="touch",
            freeform="touched",
        ),
        dict(
            response_id="r4",
            episode_id="e2",
            participant_id="p1",
            labels=["touch", "knock"],
            canonical_label="knock",
            freeform="knocked over",
        ),
        dict(
            response_id="r5",
            episode_id="e2",
            participant_id="p2",
            labels=["nothing", "miss"],
            canonical_label="miss",
            freeform="missed",
        ),
        dict(
            response_id="r6",
            episode_id="e3",
            participant_id="p3",
            labels=[],
            canonical_label="nothing",
            freeform="  pushed  ",
        ),
        dict(
            response_id="r7",
            episode_id="e3",
            participant_id="p4",
            labels=["touch", "catch"],
            canonical_label="catch",
            freeform="grabbed",
            passed_quality_checks=False,
            quality_reason="attention check",
        ),
        dict(response_id="r8", participant_id="p5", source="in_the_wild", freeform="Pushed"),
    ]
    participants = [
        dict(participant_id="p1", sex="female", robot_familiarity="never", english_first=True),
        dict(participant_id="p2", sex="male", robot_familiarity="lt10", english_first=True),
        dict(participant_id="p3", sex="female", robot_familiarity="never", english_first=False),
        dict(participant_id="p4", sex="male", robot_familiarity="gt10", english_first=True),
    ]  # p5 (in the wild) has no participants row
    episodes = [
        dict(episode_id="e1", object_id="025_mug", a_x0=0.1, e_dx=0.02),
        dict(episode_id="e2", object_id="011_banana", a_x0=0.25, e_qw=0.5),
        dict(episode_id="e3", object_id="025_mug"),
    ]
    return make_lake(
        tmp_path_factory.mktemp("fixture_lake"),
        rows,
        labels=VOCAB,
        episodes=episodes,
        participants=participants,
    )


def _matrix(table) -> dict[tuple[str, str], object]:
    return {(r["a"], r["b"]): r["value"] for r in table.to_pylist()}


def test_cooccurrence_by_hand(lake):
    m = _matrix(run_query(lake, "cooccurrence"))
    assert len(m) == 36
    nonzero = {k: v for k, v in m.items() if v}
    assert nonzero == {
        ("nothing", "nothing"): 1, ("nothing", "miss"): 1, ("miss", "nothing"): 1,
        ("miss", "miss"): 1,
        ("touch", "touch"): 3, ("touch", "push"): 2, ("push", "touch"): 2,
        ("touch", "knock"): 2, ("knock", "touch"): 2,
        ("push", "push"): 2, ("push", "knock"): 1, ("knock", "push"): 1,
        ("knock", "knock"): 2,
    }  # fmt: skip
    # rows in label order: the first row is (nothing, nothing), the last (catch, catch)
    table = run_query(lake, "cooccurrence")
    assert table.column("a").to_pylist()[:6] == ["nothing"] * 6
    assert table.column("b").to_pylist()[:6] == VOCAB


def test_cooccurrence_parameters(lake):
    # r7 (failed) adds touch+catch
    m = _matrix(run_query(lake, "cooccurrence", {"passed_only": False}))
    assert m[("touch", "touch")] == 4 and m[("catch", "catch")] == 1 and m[("touch", "catch")] == 1
    # min_labels=1 adds r3 (touch alone)
    m = _matrix(run_query(lake, "cooccurrence", {"min_labels": 1}))
    assert m[("touch", "touch")] == 4 and m[("touch", "push")] == 2
    # min_labels=3: only r2
    m = _matrix(run_query(lake, "cooccurrence", {"min_labels": "3"}))
    assert {k for k, v in m.items() if v} == {
        (a, b) for a in ("touch", "push", "knock") for b in ("touch", "push", "knock")
    }


def test_cp_matrix_by_hand(lake):
    rows = {(r["a"], r["b"]): r for r in run_query(lake, "cp_matrix").to_pylist()}
    cp = {k: r["value"] for k, r in rows.items()}
    assert cp[("touch", "knock")] == 1.0  # both responses with knock have touch
    assert cp[("knock", "touch")] == pytest.approx(2 / 3)  # 2 of the 3 with touch have knock
    assert cp[("touch", "push")] == 1.0
    assert cp[("push", "touch")] == pytest.approx(2 / 3)
    assert cp[("push", "knock")] == 0.5 and cp[("knock", "push")] == 0.5
    assert cp[("nothing", "miss")] == 1.0 and cp[("miss", "nothing")] == 1.0
    assert cp[("catch", "touch")] == 0.0
    assert cp[("touch", "catch")] is None  # nobody (who passed) gave catch
    assert all(cp[(x, x)] == 1.0 for x in VOCAB)  # the diagonal, catch included
    assert (rows[("knock", "touch")]["n_ab"], rows[("knock", "touch")]["n_b"]) == (2, 3)


def test_cp_matrix_reads_like_fig7(tmp_path):
    """Fig. 7: X=knock, Y=touch shows 0.93, "93% of the time knock was given, touch was too"."""
    rows = (
        [dict(response_id=f"k{i}", labels=["knock", "touch"]) for i in range(14)]
        + [dict(response_id="k14", labels=["knock", "push"])]
        + [dict(response_id=f"t{i}", labels=["touch", "move"]) for i in range(20)]
    )
    lake = make_lake(tmp_path, rows, labels=["touch", "push", "move", "knock"])
    cp = _matrix(run_query(lake, "cp_matrix"))
    # knock (15) appears less than half as often as touch (34), ...
    assert cp[("touch", "knock")] == pytest.approx(14 / 15)  # P(touch | knock) = 0.93
    assert round(cp[("touch", "knock")], 2) == 0.93
    assert cp[("knock", "touch")] == pytest.approx(14 / 34)  # P(knock | touch) = 0.41


def test_hierarchy_at_two_thresholds(lake):
    def edges(t):
        return [
            (r["a"], r["b"], r["relation"], round(r["cp_ab"], 3), round(r["cp_ba"], 3))
            for r in run_query(lake, "hierarchy", {"t": t}).to_pylist()
        ]

    # t = 0.5: touch/push (1, 0.667) and touch/knock (1, 0.667) both above -> equivalent;
    # push/knock (0.5, 0.5) is not above 0.5 -> unrelated.
    assert edges(0.5) == [
        ("nothing", "miss", "equivalent", 1.0, 1.0),
        ("touch", "push", "equivalent", 1.0, 0.667),
        ("touch", "knock", "equivalent", 1.0, 0.667),
    ]
    # t = 0.7: CP(push, touch) = 0.667 <= 0.7 -> push is a child of touch; same for knock.
    assert edges(0.7) == [
        ("nothing", "miss", "equivalent", 1.0, 1.0),
        ("touch", "push", "parent_of", 1.0, 0.667),
        ("touch", "knock", "parent_of", 1.0, 0.667),
    ]
    # t = 1: nothing is strictly above 1
    assert edges(1.0) == []


def test_hierarchy_all_pairs_lists_each_pair_once(lake):
    table = run_query(lake, "hierarchy", {"t": 0.5, "all_pairs": True})
    assert table.num_rows == 6 * 5 // 2
    pairs = {frozenset((r["a"], r["b"])) for r in table.to_pylist()}
    assert len(pairs) == 15
    none = [r for r in table.to_pylist() if r["relation"] == "none"]
    assert ("push", "knock") in {(r["a"], r["b"]) for r in none}


@pytest.mark.slow
def test_label_frequencies_by_hand(lake):
    got = [
        (r["kind"], r["label"], r["count"], round(r["share"], 4))
        for r in run_query(lake, "label_frequencies").to_pylist()
    ]
    assert got == [
        # freeform of r1..r6, r8 (7 answers), lemmatised: push x3 ("pushed", "  pushed  ",
        # "Pushed"), knock x2 ("Knocked  over", "knocked over"), touch, miss -> other
        ("freeform", "push", 3, round(3 / 7, 4)),
        ("freeform", "knock", 2, round(2 / 7, 4)),
        ("freeform", "other", 2, round(2 / 7, 4)),
        # canonical of the 6 passed responses that have one
        ("canonical", "nothing", 1, round(1 / 6, 4)),
        ("canonical", "miss", 1, round(1 / 6, 4)),
        ("canonical", "touch", 1, round(1 / 6, 4)),
        ("canonical", "push", 1, round(1 / 6, 4)),
        ("canonical", "knock", 2, round(2 / 6, 4)),
        ("canonical", "catch", 0, 0.0),
        # valid labels of r1, r2, r4, r5 (4 responses with >= 2 labels)
        ("valid", "nothing", 1, 0.25),
        ("valid", "miss", 1, 0.25),
        ("valid", "touch", 3, 0.75),
        ("valid", "push", 2, 0.5),
        ("valid", "knock", 2, 0.5),
        ("valid", "catch", 0, 0.0),
    ]


def test_label_frequencies_parameters(lake):
    rows = run_query(lake, "label_frequencies", {"freeform_source": "in_the_wild"}).to_pylist()
    assert [(r["label"], r["count"]) for r in rows if r["kind"] == "freeform"] == [("other", 1)]
    rows = run_query(lake, "label_frequencies", {"min_count": 1, "min_labels": 1}).to_pylist()
    freeform = {r["label"]: r["count"] for r in rows if r["kind"] == "freeform"}
    assert freeform == {"push": 3, "knock": 2, "touch": 1, "miss": 1}
    valid = {r["label"]: r["count"] for r in rows if r["kind"] == "valid"}
    assert valid["touch"] == 4  # r3 counts now
    rows = run_query(lake, "label_frequencies", {"min_count": 1, "passed_only": False}).to_pylist()
    assert ("grab", 1) in [(r["label"], r["count"]) for r in rows if r["kind"] == "freeform"]


def test_freeform_without_a_verb_is_kept_as_written(tmp_path):
    rows = [
        dict(response_id=f"r{i}", freeform=text)
        for i, text in enumerate(["  Zzz ", "zzz", "pushed"])
    ]
    lake = make_lake(tmp_path, rows, labels=["push"])
    got = run_query(lake, "label_frequencies", {"min_count": 1}).to_pylist()
    assert [(r["label"], r["count"]) for r in got if r["kind"] == "freeform"] == [
        ("zzz", 2),
        ("push", 1),
    ]


def test_participant_stats_by_hand(lake):
    got = [
        (r["metric"], r["value"], r["responses"], r["responses_pct"], r["participants"],
         r["participants_pct"])
        for r in run_query(lake, "participant_stats").to_pylist()
    ]  # fmt: skip
    # 7 passed responses (r1-r6, r8) from 4 participants (p1, p2, p3, p5); p4 only failed.
    assert got == [
        ("total", "all", 7, 100.0, 4, 100.0),
        ("sex", "female", 4, 57.1, 2, 50.0),
        ("sex", "male", 2, 28.6, 1, 25.0),
        ("sex", "unknown", 1, 14.3, 1, 25.0),
        ("robot_familiarity", "never", 4, 57.1, 2, 50.0),
        ("robot_familiarity", "lt10", 2, 28.6, 1, 25.0),
        ("robot_familiarity", "unknown", 1, 14.3, 1, 25.0),
        ("english_first", "yes", 4, 57.1, 2, 50.0),
        ("english_first", "no", 2, 28.6, 1, 25.0),
        ("english_first", "unknown", 1, 14.3, 1, 25.0),
    ]
    everyone = run_query(lake, "participant_stats", {"passed_only": False}).to_pylist()
    assert ("robot_familiarity", "gt10", 1) in [
        (r["metric"], r["value"], r["responses"]) for r in everyone
    ]


def test_episode_labels_majority_vote(lake):
    got = [
        (r["episode_id"], r["object_id"], r["responses"], r["labels"], r["canonical_label"],
         r["canonical_votes"])
        for r in run_query(lake, "episode_labels").to_pylist()
    ]  # fmt: skip
    assert got == [
        # touch 3/3, push 2/3 are majorities, knock 1/3 is not; canonical tie push/knock/touch
        # (1 each) goes to the earliest in label order: touch
        ("e1", "025_mug", 3, ["touch", "push"], "touch", 1),
        # every label 1/2: no strict majority; canonical tie knock/miss -> miss
        ("e2", "011_banana", 2, [], "miss", 1),
        # r7 failed: only r6 (no labels) counts
        ("e3", "025_mug", 1, [], "nothing", 1),
    ]
    low = {
        r["episode_id"]: r["labels"]
        for r in run_query(lake, "episode_labels", {"majority": 0.3}).to_pylist()
    }
    assert low == {
        "e1": ["touch", "push", "knock"],
        "e2": ["nothing", "miss", "touch", "knock"],
        "e3": [],
    }
    two = run_query(lake, "episode_labels", {"min_responses": 2})
    assert two.column("episode_id").to_pylist() == ["e1", "e2"]


def test_training_set_by_hand(lake):
    table = run_query(lake, "training_set")
    label_columns = [f"label_{x}" for x in VOCAB]
    assert table.column_names == [
        "response_id", "episode_id", "object_id", "participant_id", "source",
        "a_x0", "a_y0", "a_z0", "a_xf", "a_yf", "a_zf", "action_type", "action_params",
        "e_dx", "e_dy", "e_dz", "e_qx", "e_qy", "e_qz", "e_qw",
        *label_columns, "n_labels", "canonical_label", "robot_familiarity", "sex", "english_first",
    ]  # fmt: skip
    rows = table.to_pylist()
    # r7 failed, r8 has no episode
    assert [r["response_id"] for r in rows] == ["r1", "r2", "r3", "r4", "r5", "r6"]
    flags = {r["response_id"]: [r[c] for c in label_columns] for r in rows}
    assert flags == {
        "r1": [0, 0, 1, 1, 0, 0],
        "r2": [0, 0, 1, 1, 1, 0],
        "r3": [0, 0, 1, 0, 0, 0],
        "r4": [0, 0, 1, 0, 1, 0],
        "r5": [1, 1, 0, 0, 0, 0],
        "r6": [0, 0, 0, 0, 0, 0],
    }
    by_id = {r["response_id"]: r for r in rows}
    assert [by_id[r]["n_labels"] for r in ("r1", "r2", "r3", "r4", "r5", "r6")] == [
        2,
        3,
        1,
        2,
        2,
        0,
    ]
    assert by_id["r4"]["a_x0"] == 0.25 and by_id["r4"]["e_qw"] == 0.5
    assert by_id["r4"]["object_id"] == "011_banana"
    assert by_id["r1"]["e_dx"] == 0.02
    assert (by_id["r3"]["sex"], by_id["r3"]["robot_familiarity"], by_id["r3"]["english_first"]) == (
        "female",
        "never",
        False,
    )
    assert by_id["r2"]["canonical_label"] == "knock"


def test_training_set_parameters(lake):
    ids = lambda p: run_query(lake, "training_set", p).column("response_id").to_pylist()  # noqa: E731
    assert ids({"min_labels": 2}) == ["r1", "r2", "r4", "r5"]
    assert ids({"passed_only": False}) == ["r1", "r2", "r3", "r4", "r5", "r6", "r7"]
    assert ids({"source": "in_the_wild"}) == []
    assert ids({"source": "simulated", "passed_only": "false"})[-1] == "r7"


@pytest.mark.parametrize(
    ("name", "params", "message"),
    [
        ("nosuch", {}, "unknown query 'nosuch'"),
        ("cooccurrence", {"min_label": 2}, "query cooccurrence has no parameter 'min_label'"),
        ("cooccurrence", {"min_labels": "two"}, "parameter min_labels='two' is not integer"),
        ("hierarchy", {"t": "high"}, "parameter t='high' is not double"),
        ("hierarchy", {"all_pairs": "maybe"}, "parameter all_pairs='maybe' is not boolean"),
        ("training_set", {"source": 3}, "parameter source=3 is not varchar"),
    ],
)
def test_bad_query_or_parameter_is_named(lake, name, params, message):
    with pytest.raises(AffordlakeError, match=message.replace("(", r"\(")) as info:
        run_query(lake, name, params)
    assert "\n" not in str(info.value)


@pytest.mark.slow
def test_every_query_runs_on_a_fresh_lake(tmp_path):
    from affordlake.queries.named_queries import list_queries

    lake = make_lake(tmp_path, [], labels=VOCAB)
    for query in list_queries():
        table = run_query(lake, query.name)
        if query.name in ("cooccurrence", "cp_matrix"):
            assert table.num_rows == 36
        elif query.name == "label_frequencies":
            assert table.num_rows == 12  # canonical and valid, 0 each
        elif query.name == "participant_stats":
            assert table.num_rows == 0
        elif query.name == "quality_checks":  # every (policy, rule), 0 answers each
            assert table.num_rows == 8
            assert set(table.column("answers").to_pylist()) == {0}
        else:
            assert table.num_rows == 0, query.name


def test_episode_outcomes_by_hand(tmp_path):
    """Four mug episodes and two can episodes; the shares are counted by hand."""
    support = '{"action_frame": "support"}'
    episodes = [
        # mug: 3 of 4 touched, 2 moved > 1 cm, 1 tipped > 45 deg
        {"episode_id": "m0", "any_contact": True, "translation_m": 0.05, "final_tilt_deg": 80.0},
        {"episode_id": "m1", "any_contact": True, "translation_m": 0.02, "final_tilt_deg": 10.0},
        {"episode_id": "m2", "any_contact": True, "translation_m": 0.005, "final_tilt_deg": 0.0},
        {"episode_id": "m3", "any_contact": False, "translation_m": 0.0, "final_tilt_deg": 0.0},
        # can: 1 of 2 touched, none moved
        {"episode_id": "c0", "object_id": "005_tomato_soup_can", "any_contact": True},
        {"episode_id": "c1", "object_id": "005_tomato_soup_can"},
    ]
    for e in episodes:
        e["sim_params"] = support
    responses = [
        {"response_id": "r1", "episode_id": "m0", "canonical_label": "knock"},
        {"response_id": "r2", "episode_id": "m3", "canonical_label": "nothing"},
        {"response_id": "r3", "episode_id": "m3", "canonical_label": "miss"},
        {"response_id": "r4", "episode_id": "c1", "canonical_label": "nothing"},
        {
            "response_id": "r5",
            "episode_id": "c1",
            "canonical_label": "nothing",
            "passed_quality_checks": False,
        },  # fmt: skip
        {"response_id": "r6", "episode_id": "c0", "canonical_label": None},
    ]
    lake = make_lake(tmp_path, responses, labels=["nothing", "miss", "knock"], episodes=episodes)
    rows = {r["object_id"]: r for r in run_query(lake, "episode_outcomes").to_pylist()}
    assert list(rows) == ["005_tomato_soup_can", "025_mug", "all"]  # 'all' last
    mug, can, every = rows["025_mug"], rows["005_tomato_soup_can"], rows["all"]
    assert (mug["episodes"], mug["contact_share"], mug["moved_share"], mug["tipped_share"]) == (
        4,
        0.75,
        0.5,
        0.25,
    )
    assert (can["contact_share"], can["moved_share"], can["answers"]) == (0.5, 0.0, 1)
    assert every["episodes"] == 6 and every["contact_share"] == pytest.approx(4 / 6)
    assert every["answers"] == 4  # r5 failed the checks, r6 gave no canonical label
    assert every["nothing_share"] == 0.5 and every["miss_share"] == 0.25
    assert every["canonical_shares"] == [
        {"label": "nothing", "share": 0.5}, {"label": "miss", "share": 0.25},
        {"label": "knock", "share": 0.25},
    ]  # fmt: skip
    assert {r["action_frame"] for r in rows.values()} == {"support"}
    counted = run_query(lake, "episode_outcomes", {"passed_only": False}).to_pylist()
    assert counted[-1]["answers"] == 5


def test_episode_outcomes_keeps_frames_apart(tmp_path):
    episodes = [
        {"episode_id": "a", "sim_params": "{}", "any_contact": True},  # no frame: centroid
        {"episode_id": "b", "sim_params": '{"action_frame": "support"}'},
    ]
    lake = make_lake(tmp_path, [], labels=["nothing"], episodes=episodes)
    rows = [(r["action_frame"], r["object_id"], r["contact_share"])
            for r in run_query(lake, "episode_outcomes").to_pylist()]  # fmt: skip
    assert rows == [("centroid", "025_mug", 1.0), ("centroid", "all", 1.0),
                    ("support", "025_mug", 0.0), ("support", "all", 0.0)]  # fmt: skip


def test_distractor_moves_by_hand(tmp_path):
    """Three mug episodes with distractors, one without, one can episode; counted by hand."""

    def ep(eid, ids, moved, oid="025_mug", target=0.0):
        return {"episode_id": eid, "object_id": oid, "translation_m": target,
                "distractor_count": len(ids), "distractor_ids": ids,
                "distractor_translation_m": moved}  # fmt: skip

    episodes = [
        ep("m0", ["055_baseball", "004_sugar_box"], [0.2, 0.0], target=0.05),  # one moved
        ep("m1", ["055_baseball"], [0.005]),  # below 1 cm: not moved
        ep("m2", ["004_sugar_box", "005_tomato_soup_can"], [0.03, 0.02], target=0.1),  # both
        ep("m3", [], []),  # no distractors: not counted
        ep("c0", ["025_mug"], [0.0], oid="005_tomato_soup_can"),
    ]
    lake = make_lake(tmp_path, [], episodes=episodes)
    rows = {r["object_id"]: r for r in run_query(lake, "distractor_moves").to_pylist()}
    assert list(rows) == ["005_tomato_soup_can", "025_mug", "all"]
    mug, every = rows["025_mug"], rows["all"]
    assert (mug["episodes"], mug["distractors"], mug["moved_episodes"]) == (3, 5, 2)
    assert mug["moved_episode_share"] == pytest.approx(2 / 3)
    assert (mug["moved_distractors"], mug["moved_distractor_share"]) == (3, 0.6)
    assert mug["target_moved_share"] == pytest.approx(2 / 3)
    assert (every["episodes"], every["distractors"], every["moved_distractors"]) == (4, 6, 3)
    assert rows["005_tomato_soup_can"]["moved_episode_share"] == 0.0
    # a stricter threshold: only the baseball's 0.2 m and the box's 0.03 m count
    strict = run_query(lake, "distractor_moves", {"moved_m": 0.025}).to_pylist()
    assert strict[-1]["moved_distractors"] == 2


# rows_sha256 of the lake below as training_set returned it before the query was
# sped up (issue 20): any change to its rows, columns or order changes it
TRAINING_HASH = "ad45724b3957a052409f8001642f99cf259f6a2af48db8c75c8cd7e6dbca638e"


def test_training_set_order_and_hash_over_commits(tmp_path):
    """Ids committed shuffled over three snapshots come back in response_id (byte) order."""
    import random

    from toy_lake import append_responses

    from affordlake.models.features import load_training

    rng = random.Random(5)
    episodes = [
        dict(episode_id=f"e{i}", a_x0=0.01 * i, a_zf=-0.02 * i, e_dx=0.003 * i, e_qw=1 - 0.1 * i)
        for i in range(4)
    ]
    ids = [f"simulated-{rng.getrandbits(40):010x}" for _ in range(24)]
    ids += ["simulated-", "simulated-0", "simulated-00", "mturk-Z9", "mturk-a1", "simulated-~"]
    rng.shuffle(ids)
    specs = [
        dict(
            response_id=r,
            episode_id=f"e{k % 5}" if k % 5 < 4 else None,  # e4: not in the lake
            participant_id=f"p{k % 3}",
            labels=rng.sample(VOCAB, rng.randint(0, 3)),
            canonical_label=rng.choice(VOCAB),
            passed_quality_checks=k % 7 != 3,
        )
        for k, r in enumerate(ids)
    ]
    people = [dict(participant_id=f"p{i}", robot_familiarity="never", sex="female",
                   english_first=True) for i in range(2)]  # fmt: skip
    lake = make_lake(tmp_path / "lake", specs[:10], labels=VOCAB, episodes=episodes,
                     participants=people)  # fmt: skip
    append_responses(lake, specs[20:])
    append_responses(lake, specs[10:20])
    kept = sorted(s["response_id"] for s in specs
                  if s["episode_id"] is not None and s["passed_quality_checks"])  # fmt: skip
    table = run_query(lake, "training_set")
    assert table.column("response_id").to_pylist() == kept
    assert run_query(lake, "training_set", {"passed_only": False}).num_rows > len(kept)
    data = load_training(lake.root)
    assert data.response_ids == kept
    assert data.rows_sha256() == TRAINING_HASH
