"""The cross-entropy method over a box: sample, keep the best few, refit a Gaussian, repeat."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CEMParams:
    samples: int = 256  # candidates per round
    elite: int = 26  # the best this many refit the Gaussian
    rounds: int = 5
    min_sd: float = 0.005  # metres: the search never collapses below this spread


def cem_maximize(
    objective: Callable[[np.ndarray], np.ndarray],
    low: np.ndarray,
    high: np.ndarray,
    rng: np.random.Generator,
    params: CEMParams | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Every candidate evaluated (rows) and its objective; the first round is uniform in the box."""
    params = params or CEMParams()
    low, high = np.asarray(low, float), np.asarray(high, float)
    candidates = rng.uniform(low, high, size=(params.samples, len(low)))
    seen, values = [], []
    for _ in range(params.rounds):
        score = np.asarray(objective(candidates), float)
        seen.append(candidates)
        values.append(score)
        elite = candidates[np.argsort(-score, kind="stable")[: params.elite]]
        mean, sd = elite.mean(axis=0), np.maximum(elite.std(axis=0), params.min_sd)
        candidates = np.clip(rng.normal(mean, sd, size=(params.samples, len(low))), low, high)
    return np.vstack(seen), np.concatenate(values)
