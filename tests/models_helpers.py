"""Small lakes for the models tests: episodes with known effects, labels by a known rule."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from toy_lake import ACTION, EFFECT, make_lake

from affordlake.schemas.quality_policy import CANONICAL_OUTSIDE_VALID

VOCABULARY = ("nothing", "push", "tip")


FLAGGED_CANONICAL = {"passed_quality_checks": False, "quality_reason": CANONICAL_OUTSIDE_VALID}


def rule_lake(
    root: Path,
    rule: str = "threshold",
    episodes: int = 120,
    responses_per_episode: int = 1,
    seed: int = 0,
    vocabulary: tuple[str, ...] = VOCABULARY,
    frames: tuple[str | None, ...] = (None,),
    tools: tuple[str | None, ...] = (None,),
    flag_every: int = 0,
):
    """A lake whose ``push`` label follows ``rule``; every other response says ``nothing``.

    ``flag_every`` k > 0: every k-th response is flagged as ingest flags a canonical
    label outside the ticked ones (quality policy ``strict`` drops it, ``paper`` keeps it).

    - ``threshold``: push iff the effect's dx > 0 (a threshold of one effect feature);
    - ``shuffled``: the threshold labels, permuted across episodes;
    - ``random``: push with probability 1/2 per episode, the same in all its responses;
    - ``split``: each response on its own says push with probability 0.8 where the
      threshold says push, 0.2 where not, so an episode's answers disagree.

    ``frames`` cycles over the episodes as their ``sim_params.action_frame``,
    ``tools`` as their ``sim_params.tool_orientation`` (None: not recorded).
    Actions are uniform in a 0.3 m box; effects: displacement uniform in +-0.3 m,
    small rotations (quaternion near identity), as episodes' effects are.
    """
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-0.15, 0.15, (episodes, 6))
    effects = np.column_stack(
        [
            rng.uniform(-0.3, 0.3, (episodes, 3)),
            rng.normal(0, 0.05, (episodes, 3)),
            np.ones(episodes),
        ]
    )
    push = effects[:, 0] > 0
    if rule == "shuffled":
        push = rng.permutation(push)
    elif rule == "random":
        push = rng.random(episodes) < 0.5
    elif rule not in ("threshold", "split"):
        raise ValueError(rule)
    rows, responses = [], []
    for i in range(episodes):
        eid = f"ep{i:04d}"
        frame = frames[i % len(frames)]  # None: sim_params of before the action frame
        tool = tools[i % len(tools)]
        settings = {"action_frame": frame, "tool_orientation": tool}
        sim = json.dumps({k: v for k, v in settings.items() if v is not None})
        rows.append({"episode_id": eid, **dict(zip(ACTION, actions[i], strict=True)),
                     **dict(zip(EFFECT, effects[i], strict=True)), "sim_params": sim})  # fmt: skip
        label = "push" if push[i] else "nothing"
        for r in range(responses_per_episode):
            if rule == "split":
                label = "push" if rng.random() < (0.8 if push[i] else 0.2) else "nothing"
            flagged = flag_every > 0 and len(responses) % flag_every == 0
            responses.append(
                {
                    "response_id": f"r{i:04d}-{r}",
                    "episode_id": eid,
                    "participant_id": f"p{i % 17}",
                    "labels": [label],
                    "canonical_label": label,
                    **(FLAGGED_CANONICAL if flagged else {}),
                }
            )
    return make_lake(Path(root), responses, labels=vocabulary, episodes=rows)


def line_lake(root: Path, dxs, answers, pushes=None, vocabulary: tuple[str, ...] = VOCABULARY):
    """A lake whose episodes differ only in the effect's dx (actions 0, no rotation).

    Episode i is ``ep{i:04d}`` with dx = ``dxs[i]`` and ``answers[i]`` responses; the
    first ``pushes[i]`` of them say ``push`` (default: all when dx > 0), the rest
    ``nothing``. Standardised, every other feature is 0, so the per-label SVMs see
    one dimension: their boundary lies at dx = 0 and the margin shrinks towards it.
    """
    rows, responses = [], []
    for i, (dx, k) in enumerate(zip(dxs, answers, strict=True)):
        eid = f"ep{i:04d}"
        rows.append({"episode_id": eid, "e_dx": float(dx)})
        yes = (k if dx > 0 else 0) if pushes is None else pushes[i]
        for r in range(k):
            label = "push" if r < yes else "nothing"
            responses.append({"response_id": f"r{i:04d}-{r}", "episode_id": eid,
                              "participant_id": f"p{r}", "labels": [label],
                              "canonical_label": label})  # fmt: skip
    return make_lake(Path(root), responses, labels=vocabulary, episodes=rows)


def null_answers(seed: int, episodes: int, answers: int, signal: bool = False):
    """A null lake as arrays: (X per answer, y per answer, episode id per answer).

    Episodes have ``rule_lake``'s feature distributions (6 action, 7 effect
    features); labels are drawn per episode, independent of the features:
    each episode has its own chance of a 'yes' (Beta(1/2, 1/2): most
    episodes' answers agree) and its ``answers`` are drawn from it. That is
    the clustered null an episode-level permutation test is for.

    ``signal``: y follows the effect's dx (0.9 / 0.1), and X is the 3 displacement
    features only (gamma = 2 on 13 standardised features is nearly flat).
    """
    rng = np.random.default_rng(seed)
    V = np.column_stack(
        [
            rng.uniform(-0.15, 0.15, (episodes, 6)),
            rng.uniform(-0.3, 0.3, (episodes, 3)),
            rng.normal(0, 0.05, (episodes, 3)),
            np.ones(episodes),
        ]
    )
    chance = (V[:, 6] > 0) * 0.8 + 0.1 if signal else rng.beta(0.5, 0.5, episodes)
    y = (rng.random(episodes * answers) < np.repeat(chance, answers)).astype(int)
    ids = np.array([f"ep{i:04d}" for i in range(episodes)])
    if signal:
        V = V[:, 6:9]
    return V[np.repeat(np.arange(episodes), answers)], y, np.repeat(ids, answers)
