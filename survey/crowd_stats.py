"""The crowd's label statistics next to the paper's (V-A, V-B, Table II, Table III).

Used by the demo (printed) and by a test (checked). The tolerances are
justified in ``docs/simulated-crowd.md``: with 448 answers the binomial
standard error of a share near 0.57 is 0.023, and answers are clustered by
participant, so a target holds when it is within about 3 standard errors.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

from affordlake.schemas.demographics import ROBOT_FAMILIARITY

# name -> (paper value, tolerance). Shares are of responses.
TARGETS: dict[str, tuple[float, float]] = {
    "share_le1_valid": (255 / 448, 0.07),  # "57% ... provided one or zero valid labels"
    "canonical_nothing": (0.33, 0.12),  # Table III: frequency of "none" as canonical label
    "cp_touch_given_knock": (0.93, 0.07),  # Fig. 7: P(touch | knock), CP(touch, knock) here
    "familiarity_never": (360 / 448, 0.06),  # Table II
    "familiarity_lt10": (55 / 448, 0.05),
    "familiarity_gt10": (33 / 448, 0.05),
    "female": (0.513, 0.07),
    "english_first": (426 / 448, 0.04),
}
# Relations the paper reports without a single number: (name, minimum).
AT_LEAST: dict[str, float] = {
    "cp_touch_given_tip": 0.8,  # Fig. 8: tip implies touch
    "cp_touch_given_push": 0.8,  # push implies touch
    "cp_miss_given_nothing": 0.5,  # Fig. 7: miss and nothing go together ...
    "cp_nothing_given_miss": 0.5,
    "knock_to_touch_gap": 0.5,  # knock appears less than half as often as touch: 1 - 2*knock/touch
}
AT_MOST: dict[str, float] = {
    "cp_touch_given_nothing": 0.1,  # ... and are largely disjoint from the rest
}
# Statistics that measure the episodes as much as the crowd: how often the arm
# touched, and knocked over, the objects. The crowd was calibrated on episodes
# of the centroid action frame; support-frame episodes touch far more often
# (docs/simulated-crowd.md), so these can miss on them whatever the crowd does.
EPISODE_DEPENDENT = ("canonical_nothing", "knock_to_touch_gap", "most_common")


@dataclass
class CrowdStats:
    responses: int
    participants: int
    canonical: dict[str, float]  # share of responses with this canonical label
    valid: dict[str, float]  # share of responses ticking this label
    values: dict[str, float] = field(default_factory=dict)  # the named statistics above

    def problems(self, episode_dependent: bool = True) -> list[str]:
        """Each statistic off its target, as one line (empty: all on target).

        ``episode_dependent=False`` leaves out ``EPISODE_DEPENDENT``: the
        statistics the crowd alone does not decide.
        """
        skip = () if episode_dependent else EPISODE_DEPENDENT
        out = []
        for name, (target, tol) in TARGETS.items():
            if name not in skip and abs(self.values[name] - target) > tol:
                out.append(f"{name} = {self.values[name]:.3f}, target {target:.3f} +/- {tol}")
        for name, low in AT_LEAST.items():
            if name not in skip and self.values[name] < low:
                out.append(f"{name} = {self.values[name]:.3f}, should be >= {low}")
        for name, high in AT_MOST.items():
            if name not in skip and self.values[name] > high:
                out.append(f"{name} = {self.values[name]:.3f}, should be <= {high}")
        top = max(self.canonical, key=self.canonical.get) if self.canonical else None
        if "most_common" not in skip and top != "nothing":
            out.append(f"most common canonical label is {top}, paper: nothing")
        return out


def _cp(rows: list[dict], given: str, label: str) -> float:
    """Paper eq. 5 over answers with >= 2 valid labels: P(label ticked | given ticked)."""
    multi = [set(r["valid_labels"]) for r in rows if len(r["valid_labels"]) >= 2]
    with_given = [s for s in multi if given in s]
    return sum(label in s for s in with_given) / len(with_given) if with_given else float("nan")


def crowd_stats(rows: list[dict], labels: list[str]) -> CrowdStats:
    """Statistics of interchange rows (valid_labels as lists)."""
    n = len(rows) or 1
    canon = Counter(r["canonical_label"] for r in rows)
    valid = Counter(lb for r in rows for lb in r["valid_labels"])
    values = {
        "share_le1_valid": sum(len(r["valid_labels"]) <= 1 for r in rows) / n,
        "canonical_nothing": canon["nothing"] / n,
        "cp_touch_given_knock": _cp(rows, "knock", "touch"),
        "cp_touch_given_tip": _cp(rows, "tip", "touch"),
        "cp_touch_given_push": _cp(rows, "push", "touch"),
        "cp_miss_given_nothing": _cp(rows, "nothing", "miss"),
        "cp_nothing_given_miss": _cp(rows, "miss", "nothing"),
        "cp_touch_given_nothing": _cp(rows, "nothing", "touch"),
        "knock_to_touch_gap": 1 - 2 * valid["knock"] / valid["touch"] if valid["touch"] else 0.0,
        **{
            f"familiarity_{v}": sum(r["robot_familiarity"] == v for r in rows) / n
            for v in ROBOT_FAMILIARITY
        },
        "female": sum(r["sex"] == "female" for r in rows) / n,
        "english_first": sum(bool(r["english_first"]) for r in rows) / n,
    }
    return CrowdStats(
        responses=len(rows),
        participants=len({r["participant_id"] for r in rows}),
        canonical={lb: canon[lb] / n for lb in labels},
        valid={lb: valid[lb] / n for lb in labels},
        values=values,
    )


def format_stats(stats: CrowdStats) -> str:
    """A small table for the terminal: simulated crowd vs paper."""
    lines = [
        f"simulated crowd (a stand-in for people; source=simulated): {stats.responses} responses"
        f" from {stats.participants} participants (paper: 448 from 319)",
        f"  {'label':<8} {'canonical':>9} {'valid':>7}",
    ]
    for lb in stats.canonical:
        lines.append(f"  {lb:<8} {stats.canonical[lb]:>9.3f} {stats.valid[lb]:>7.3f}")
    lines.append(f"  {'statistic':<24} {'crowd':>7} {'paper':>7}")
    for name, value in stats.values.items():
        if name in TARGETS:
            paper = f"{TARGETS[name][0]:.3f}"
        elif name in AT_LEAST:
            paper = f">={AT_LEAST[name]}"
        else:
            paper = f"<={AT_MOST[name]}"
        lines.append(f"  {name:<24} {value:>7.3f} {paper:>7}")
    problems = stats.problems()
    lines.append("  all on target" if not problems else "  OFF TARGET: " + "; ".join(problems))
    if problems and not stats.problems(episode_dependent=False):
        lines.append(
            "  (only statistics that depend on how often the episodes touched or knocked over"
            " the objects; the crowd's own are on target)"
        )
    return "\n".join(lines)
