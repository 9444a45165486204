"""Agreement (Krippendorff's alpha, nominal) and aggregation (majority, Dawid-Skene)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from affordlake.survey.agreement import agreement
from affordlake.survey.dawid_skene import dawid_skene

# The krippendorff package's documented example: 3 coders x 15 units, nominal alpha 0.691358.
KRIPPENDORFF_EXAMPLE = [
    [None, None, None, None, None, 3, 4, 1, 2, 1, 1, 3, 3, None, 3],
    [1, None, 2, 1, 3, 3, 4, 3, None, None, None, None, None, None, None],
    [None, None, 2, 1, 3, 4, 4, None, 2, 1, 1, 3, 3, None, 4],
]


def _rows(matrix):
    return [
        {
            "episode_id": f"e{u:02d}",
            "participant_id": f"c{c}",
            "canonical_label": f"l{v}",
            "valid": [f"l{v}"],
        }
        for c, coder in enumerate(matrix)
        for u, v in enumerate(coder)
        if v is not None
    ]


def test_alpha_matches_the_reference_example():
    labels = ["l1", "l2", "l3", "l4"]
    report = agreement(_rows(KRIPPENDORFF_EXAMPLE), labels)
    assert report.alpha_canonical == pytest.approx(0.691358, abs=1e-6)


def test_perfect_agreement_is_one_and_majority_is_the_label():
    rows = [
        {
            "episode_id": e,
            "participant_id": f"p{i}",
            "canonical_label": lab,
            "valid": [lab, "touch"],
        }
        for e, lab in (("a", "push"), ("b", "nothing"), ("c", "tip"))
        for i in range(3)
    ]
    report = agreement(rows, ["nothing", "touch", "push", "tip"])
    assert report.alpha_canonical == pytest.approx(1.0)
    assert report.alpha_valid["touch"] is None  # everyone ticked it: alpha undefined
    got = {
        ep.episode_id: (ep.majority, ep.dawid_skene, ep.valid_majority) for ep in report.per_episode
    }
    assert got == {
        "a": ("push", "push", ["touch", "push"]),
        "b": ("nothing", "nothing", ["nothing", "touch"]),
        "c": ("tip", "tip", ["touch", "tip"]),
    }


def test_dawid_skene_only_where_three_or_more_answers():
    rows = [
        {"episode_id": "two", "participant_id": f"p{i}", "canonical_label": "push", "valid": []}
        for i in range(2)
    ] + [
        {"episode_id": "three", "participant_id": f"p{i}", "canonical_label": "push", "valid": []}
        for i in range(3)
    ]
    per = {ep.episode_id: ep for ep in agreement(rows, ["push", "tip"]).per_episode}
    assert per["two"].dawid_skene is None and per["three"].dawid_skene == "push"


def test_dawid_skene_outvotes_spammers_where_majority_fails():
    rng = np.random.default_rng(0)
    classes = ["nothing", "touch", "push"]
    truth = {f"i{i}": classes[rng.integers(3)] for i in range(200)}
    answers = []
    for item, true in truth.items():
        for w in range(5):  # careful: right 70% of the time
            answers.append(
                (item, f"good{w}", true if rng.random() < 0.7 else classes[rng.integers(3)])
            )
        for w in range(5):  # spammers: uniform
            answers.append((item, f"spam{w}", classes[rng.integers(3)]))
    result = dawid_skene(answers, classes)
    majority = {
        i: Counter(lab for it, _, lab in answers if it == i).most_common(1)[0][0] for i in truth
    }
    ds_acc = np.mean([result.labels[i] == truth[i] for i in truth])
    mv_acc = np.mean([majority[i] == truth[i] for i in truth])
    assert ds_acc > mv_acc + 0.05 and ds_acc > 0.9
    assert result.labels == dawid_skene(answers, classes).labels  # deterministic
