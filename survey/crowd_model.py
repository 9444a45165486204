"""The simulated crowd's people: traits, what they perceive, what they tick.

A stand-in for people (every output says ``source = simulated``); the model
and its constants are documented in ``docs/simulated-crowd.md``. Each
participant has perception thresholds (how far an object must move, turn or
tilt before they notice), an acuity for light touches, a laziness (the paper:
57% give at most one valid label) and a taste for specific or general
canonical labels (the paper: no consensus on specificity). Each answer adds
perceptual noise to the episode's cues.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from affordlake.schemas.demographics import ROBOT_FAMILIARITY, SEX, YES_NO
from affordlake.schemas.interchange import CROWD_VERSIONS
from affordlake.survey.image_cues import ImageCues
from affordlake.survey.perception import EpisodeCues

# How specific a label is (0 = most general): the canonical-label choice uses it.
SPECIFICITY = {
    "nothing": 0,
    "miss": 1,
    "touch": 0,
    "move": 1,
    "hit": 2,
    "push": 2,
    "slide": 3,
    "rotate": 3,
    "tip": 3,
    "knock": 4,
    "catch": 4,
    "grab": 3,
    "lift": 3,
    "pick": 4,
    "drop": 4,
    "fail": 4,
}
NO_EFFECT = ("nothing", "miss")
CONTACT_LABELS = ("hit", "push", "slide", "tip", "knock", "catch", "grab", "pick", "lift", "drop")

# Freeform completions of "The robot ___ the object", most common first.
VERBS = {
    "nothing": ("did nothing to", "did not touch", "ignored"),
    "miss": ("missed", "went past", "reached for"),
    "touch": ("touched", "grazed", "brushed"),
    "hit": ("hit", "bumped", "struck"),
    "push": ("pushed", "shoved", "nudged"),
    "move": ("moved", "shifted", "displaced"),
    "slide": ("slid", "dragged", "slid across the table"),
    "rotate": ("rotated", "turned", "spun"),
    "tip": ("tipped", "tilted", "rocked"),
    "knock": ("knocked over", "toppled", "knocked down"),
    "catch": ("caught", "grabbed", "snagged"),
    "grab": ("grabbed", "gripped", "grasped"),
    "pick": ("picked up", "picked up", "took"),
    "lift": ("lifted", "raised", "lifted up"),
    "drop": ("dropped", "let go of", "released"),
    "fail": ("failed to pick up", "failed to grab", "failed to lift"),
}

# Demographics as in the paper's Table II.
FAMILIARITY = tuple(zip(ROBOT_FAMILIARITY, (0.803, 0.123, 0.074), strict=True))
SEX_SHARES = tuple(zip(SEX, (0.513, 0.478, 0.009), strict=True))
ENGLISH_FIRST = 0.951
MEAN_ANSWERS_PER_PARTICIPANT = 448 / 319  # paper: 448 responses from 319 participants


@dataclass(frozen=True)
class Person:
    """One simulated participant's fixed traits."""

    index: int
    robot_familiarity: str
    sex: str
    english_first: bool
    move_m: float  # smallest centroid travel they notice
    turn_deg: float  # smallest heading change they notice
    tilt_deg: float  # smallest tilt they notice
    knock_deg: float  # final tilt they call "knocked over"
    hit_mps: float  # object speed that reads as a hit
    near_m: float  # gripper gap that reads as "missed" (it went for it)
    acuity: float  # chance of seeing a touch that did not visibly move the object
    laziness: float  # chance of ticking only the canonical label
    specificity: float  # chance of picking the most specific label as canonical
    miss_taste: float  # chance of "miss" over "nothing" as canonical when nothing moved
    catch_reading: float  # chance of reading a long, lifting contact as "caught"
    noise: float  # sigma of the multiplicative noise on every cue, per answer
    # crowd version image only (``draw_image_traits``; 0 for version logged):
    visible_px: float = 0.0  # smallest object displacement in the video they notice
    near_px: float = 0.0  # gripper-object gap in the video that reads as "missed"


def _quota(rng: np.random.Generator, n: int, shares: tuple[tuple[str, float], ...]) -> list[str]:
    """``n`` values with exactly the given shares (largest remainder), shuffled."""
    raw = np.array([s for _, s in shares]) / sum(s for _, s in shares) * n
    counts = np.floor(raw).astype(int)
    for i in np.argsort(raw - counts)[::-1][: n - counts.sum()]:
        counts[i] += 1
    values = [v for (v, _), c in zip(shares, counts, strict=True) for _ in range(c)]
    rng.shuffle(values)
    return values


def draw_people(rng: np.random.Generator, n: int) -> list[Person]:
    """``n`` participants with Table II demographics and individual perception."""
    fam = _quota(rng, n, FAMILIARITY)
    sex = _quota(rng, n, SEX_SHARES)
    eng = _quota(rng, n, tuple(zip(YES_NO, (ENGLISH_FIRST, 1 - ENGLISH_FIRST), strict=True)))

    def lognormal(median: float, sigma: float) -> float:
        return float(median * np.exp(rng.normal(0.0, sigma)))

    people = []
    for i in range(n):
        people.append(
            Person(
                index=i,
                robot_familiarity=fam[i],
                sex=sex[i],
                english_first=YES_NO[eng[i]],
                move_m=lognormal(0.012, 0.4),
                turn_deg=lognormal(15.0, 0.35),
                tilt_deg=lognormal(12.0, 0.35),
                knock_deg=min(85.0, lognormal(70.0, 0.1)),
                hit_mps=lognormal(0.3, 0.4),
                near_m=lognormal(0.06, 0.4),
                acuity=float(rng.beta(3, 2)),
                laziness=float(rng.beta(1.1, 1.2)),
                specificity=float(rng.beta(2, 2)),
                miss_taste=float(rng.beta(3, 3.5)),
                catch_reading=float(rng.beta(1.5, 4)),
                noise=0.25,
            )
        )
    return people


# Crowd version image: perception thresholds in video pixels, from display geometry
# (docs/simulated-crowd.md): log-uniform in these ranges, one draw per person.
VISIBLE_PX = (1.0, 3.0)
NEAR_PX = (2.0, 12.0)
FOCAL_PX = 207.8  # the default camera's focal length: 1 px = 4.8 mm at the table, ~1 m away


def draw_image_traits(rng: np.random.Generator, people: list[Person]) -> list[Person]:
    """``people`` with their pixel thresholds drawn (from their own stream, so crowd version
    logged's people and answers stay those of the same seed)."""

    def log_uniform(lo: float, hi: float) -> float:
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    return [
        replace(p, visible_px=log_uniform(*VISIBLE_PX), near_px=log_uniform(*NEAR_PX))
        for p in people
    ]


def version_traits(people: list[Person], version: str, seed: int) -> list[Person]:
    """``people`` as crowd ``version`` draws them: ``image`` adds pixel thresholds, from a
    stream of ``seed`` of their own (``draw_image_traits``); ``logged`` keeps them as drawn."""
    if version != CROWD_VERSIONS[0]:  # image
        return people
    return draw_image_traits(np.random.default_rng([seed, 0x1A6E]), people)


def perceive_as(
    version: str,
    cues: EpisodeCues,
    person: Person,
    rng: np.random.Generator,
    round_object: bool = False,
) -> set[str]:
    """The labels this person calls true as crowd ``version`` perceives (``image`` reads
    ``cues.image``, what the video shows; ``logged`` the logged cues)."""
    if version == CROWD_VERSIONS[0]:
        return perceive_image(cues, cues.image, person, rng, round_object)
    return perceive(cues, person, rng, round_object)


def answers_per_person(rng: np.random.Generator, cap: int) -> int:
    """How many episodes one participant answers: 1 + geometric, mean as in the paper, <= cap."""
    p = 1.0 / MEAN_ANSWERS_PER_PARTICIPANT
    return int(min(cap, rng.geometric(p)))


def is_round(dims: tuple[float, float, float] | None) -> bool:
    return bool(dims) and max(dims) - min(dims) < 0.1 * max(dims)


def perceive(
    cues: EpisodeCues, person: Person, rng: np.random.Generator, round_object: bool = False
) -> set[str]:
    """The labels this person would call true after watching, with this answer's noise."""

    def seen(value: float) -> float:
        return value * float(np.exp(rng.normal(0.0, person.noise)))

    travel, travel_end = seen(cues.travel_max_m), seen(cues.travel_final_m)
    tilt_max, tilt_end = seen(cues.tilt_max_deg), seen(cues.tilt_final_deg)
    yaw, turn = seen(cues.yaw_final_deg), seen(cues.turn_final_deg)
    moved = travel > person.move_m
    tilted = not round_object and tilt_max > person.tilt_deg
    contact = cues.any_contact and (moved or tilted or rng.random() < person.acuity)
    if not contact:
        labels = {"nothing"}
        if seen(cues.gap_min_m) < 2 * person.near_m or cues.any_contact or rng.random() < 0.5:
            labels.add("miss")
        return labels | _grasp_outcome(cues, person, seen, contact)
    labels = {"touch"}
    if moved and (seen(cues.peak_speed_mps) > person.hit_mps or cues.contact_s < 0.4):
        labels.add("hit")
    if moved and cues.follow_s > 0.3:
        labels.add("push")
    if travel_end > person.move_m or travel > 2 * person.move_m:
        labels.add("move")
    labels |= _change_labels(
        cues, person, rng, travel_end, tilted, tilt_end, yaw, turn, round_object
    )
    return labels | _grasp_outcome(cues, person, seen, contact)


def perceive_image(
    cues: EpisodeCues,
    seen_cues: ImageCues,
    person: Person,
    rng: np.random.Generator,
    round_object: bool = False,
) -> set[str]:
    """Crowd version image: the labels this person calls true from what the video shows.

    The object changed only if its visible pixels moved more than this
    answer's threshold (the person's, with this answer's noise, never below
    1 px); with no visible change the answer is "nothing", plus "miss" where
    the gripper passed near the object (in the image, or in 3-D at the
    person's distance). Contact itself is not seen: ``any_contact`` is never
    read. What kind of change it was comes from the logged motion.
    """

    def seen(value: float) -> float:
        return value * float(np.exp(rng.normal(0.0, person.noise)))

    threshold = max(1.0, seen(person.visible_px))
    moved = seen_cues.visible_px > threshold
    if not moved:
        labels = {"nothing"}
        near_m = person.near_px / FOCAL_PX  # the same gap at the table's ~1 m
        if seen_cues.image_gap_px < person.near_px or seen_cues.gap_3d_m < near_m:
            labels.add("miss")
        return labels | _grasp_outcome(cues, person, seen, False)
    travel_end = seen(cues.travel_final_m)
    tilt_max, tilt_end = seen(cues.tilt_max_deg), seen(cues.tilt_final_deg)
    yaw, turn = seen(cues.yaw_final_deg), seen(cues.turn_final_deg)
    tilted = not round_object and tilt_max > person.tilt_deg
    labels = {"touch"}
    if seen(cues.peak_speed_mps) > person.hit_mps or cues.contact_s < 0.4:
        labels.add("hit")
    if cues.follow_s > 0.3:
        labels.add("push")
    if seen_cues.visible_final_px > threshold or seen_cues.visible_px > 2 * threshold:
        labels.add("move")  # it ended elsewhere in the image, or went far on the way
    labels |= _change_labels(
        cues, person, rng, travel_end, tilted, tilt_end, yaw, turn, round_object
    )
    return labels | _grasp_outcome(cues, person, seen, True)


def _change_labels(
    cues: EpisodeCues,
    person: Person,
    rng: np.random.Generator,
    travel_end: float,
    tilted: bool,
    tilt_end: float,
    yaw: float,
    turn: float,
    round_object: bool,
) -> set[str]:
    """What kind of change a person who saw the object change calls it (both crowd versions):
    slide, rotate, tip, knock, catch, from the motion as this answer perceived it."""
    labels = set()
    if (
        travel_end > 2 * person.move_m
        and not tilted
        and turn < 1.5 * person.turn_deg
        and not round_object
    ):
        labels.add("slide")
    if yaw > person.turn_deg and not round_object:
        labels.add("rotate")
    if tilted:
        labels.add("tip")
        if tilt_end > person.knock_deg:
            labels.add("knock")
    long_grip = cues.contact_s > 2.0 and (cues.lift_max_m > 0.008 or turn > person.turn_deg)
    if long_grip and rng.random() < person.catch_reading:
        labels.add("catch")
    return labels


def _grasp_outcome(cues: EpisodeCues, person: Person, seen, contact: bool) -> set[str]:
    """What a grasp did: grabbed, lifted, picked up, dropped, or failed to pick up.

    Only where the gripper visibly closed (a line's stays open). Grabbed: the
    closed fingers held it for a moment; lifted: the object rose more than
    twice the travel this person notices; picked up: lifted and grabbed; dropped: it then fell
    back that far; failed: the gripper closed and the object did not come up.
    """
    if cues.gripper_closed_s < 0.2:
        return set()
    rise = 2.0 * person.move_m
    lifted = seen(cues.lift_max_m) > rise
    out: set[str] = set()
    if contact and cues.gripped_s > 0.3:
        out.add("grab")
    if lifted:
        out.add("lift")
        if cues.gripped_s > 0.3:
            out.add("pick")
        if seen(cues.drop_m) > rise:
            out.add("drop")
    else:
        out.add("fail")
    return out


def canonical(perceived: set[str], person: Person, rng: np.random.Generator) -> str:
    """The single label: specific or general by the person's taste (people disagree here)."""
    if perceived <= set(NO_EFFECT):
        if "miss" in perceived and rng.random() < person.miss_taste:
            return "miss"
        return "nothing"
    ranked = sorted(perceived - set(NO_EFFECT), key=lambda lb: (SPECIFICITY[lb], lb))
    top = SPECIFICITY[ranked[-1]]
    specific = [lb for lb in ranked if SPECIFICITY[lb] == top]
    general = [lb for lb in ranked if SPECIFICITY[lb] < top]
    if not general or rng.random() < person.specificity:
        return specific[int(rng.integers(len(specific)))]
    # A generalist leans to the most general words ("touched", "moved").
    weights = np.array([0.4 ** SPECIFICITY[lb] for lb in general])
    return general[int(rng.choice(len(general), p=weights / weights.sum()))]


def tick(
    perceived: set[str], chosen: str, person: Person, rng: np.random.Generator, labels: list[str]
) -> list[str]:
    """The valid labels ticked: lazy answers tick one label (or none) only.

    A hurried participant ticks either the canonical label or the first true
    statement in the form's order (often "touched"), then moves on.
    """
    if rng.random() < person.laziness:
        if chosen == "nothing" and rng.random() < 0.3:
            return []
        if rng.random() < 0.5:
            return [chosen]
        return [next(lb for lb in labels if lb in perceived or lb == chosen)]
    # sorted: a set's order follows str hashing, which differs between processes,
    # and each draw here consumes the seeded RNG
    ticked = {chosen} | {lb for lb in sorted(perceived) if rng.random() < 0.85}
    if ticked & set(CONTACT_LABELS) and rng.random() < 0.92:
        ticked.add("touch")  # tip, knock, push... imply touch
    if ticked & {"push", "slide"} and rng.random() < 0.7:
        ticked.add("move")
    for lb in labels:
        if lb not in ticked and rng.random() < 0.005:
            ticked.add(lb)  # a slip of the mouse
    return [lb for lb in labels if lb in ticked]


def freeform(chosen: str, rng: np.random.Generator) -> str:
    verbs = VERBS.get(chosen, (chosen,))
    weights = np.array([0.6, 0.25, 0.15][: len(verbs)])
    return verbs[int(rng.choice(len(verbs), p=weights / weights.sum()))]
