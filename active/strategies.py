"""How ``survey next`` scores episodes and picks a diverse batch (pure numpy: no lake, no model).

Four strategies (docs/active-labeling.md, "Choosing the next episodes"):

- ``random``: a uniform draw among the eligible episodes (the baseline).
- ``margin``: model uncertainty, MU = exp(-min_k |f_k(x)|) over the modelled
  labels' SVM decision values f_k (Tong & Koller 2001; Brinker 2006's min over
  labels): 1 on a decision boundary, towards 0 far from every one. Decision
  values, not calibrated probabilities, so no Platt step decides the order.
- ``lmu``: label and model uncertainty, sqrt(LU * MU) (Sheng, Provost &
  Ipeirotis, KDD 2008). LU is how unsure the episode's own answers leave its
  majority label: per label, answers ticking it ~ Binomial, a Beta(1 + yes,
  1 + no) posterior, LU_k = 2 min(P(p < 1/2), P(p > 1/2)); LU = max over labels.
  A new episode has LU = 1, one with unanimous answers little, one with split
  answers near 1: so a split episode the model is unsure of beats a new one the
  model is sure of.

- ``balanced``: answers spread evenly, the episodes with the fewest answers
  first (so every eligible episode gets a first answer before any gets a
  second); among those with equal counts, the one whose own *and neighbours'*
  answers leave its labels least certain. Per label a kernel-smoothed Beta
  vote, Beta(1 + sum_j w_ij yes_j, 1 + sum_j w_ij no_j), w_ij = exp(-gamma
  d_ij^2) on standardised features (w_ii = 1), LU_k as above, score = mean over
  labels. An unanswered episode among unanimously answered ones is nearly
  certain; one in an unexplored region, or among split answers, is not: this
  score ranks episodes nobody has answered, which MU from the paper's gamma = 2
  SVM cannot (its kernel between two distinct episodes is ~0). gamma is picked
  from a grid by leave-one-episode-out likelihood of the answers (an inner CV on
  the answers themselves), so neither the model nor a fixed width decides it.
  Why counts first: the per-label SVMs are near lookup tables of the answered
  episodes, so a first answer teaches most, and a majority's accuracy is
  concave in its answer count, so even counts beat random's uneven ones
  (docs/active-labeling.md has the measurements).

Batches: ``margin`` and ``lmu`` take the best candidates greedily, each
score discounted by its RBF similarity to the episodes already picked
(``diverse_batch``), so one round does not spend its answers on ten
near-identical episodes.
"""

from __future__ import annotations

import numpy as np

from affordlake.schemas.strategy_names import DEFAULT_DIVERSITY, check_strategy

POOL_FACTOR = 4  # the diverse batch is drawn from the 4n best-scored candidates
# ``balanced``'s smoothing widths gamma, as multiples of 1 / (median squared distance)
SMOOTHING_GRID = (0.5, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0)


def model_uncertainty(decisions: np.ndarray) -> np.ndarray:
    """MU per row of an (episodes, labels) array of decision values: exp(-min_k |f_k|)."""
    return np.exp(-np.min(np.abs(np.asarray(decisions, float)), axis=1))


def label_uncertainty(answers: np.ndarray, ticked: np.ndarray) -> np.ndarray:
    """LU per episode from its answer count (n,) and per-label ticks (n, labels); 1 when unanswered."""
    from scipy.special import betainc

    answers = np.asarray(answers, float)[:, None]
    ticked = np.asarray(ticked, float)
    below = betainc(1.0 + ticked, 1.0 + answers - ticked, 0.5)  # P(p < 1/2) under Beta(1+y, 1+n-y)
    return np.max(2.0 * np.minimum(below, 1.0 - below), axis=1)


def squared_distances(features: np.ndarray) -> np.ndarray:
    """(n, n) squared Euclidean distances between rows, each column standardised over the rows."""
    X = np.asarray(features, float)
    sd = X.std(axis=0)
    X = (X - X.mean(axis=0)) / np.where(sd > 0, sd, 1.0)
    sq = np.sum(X**2, axis=1)
    return np.maximum(sq[:, None] + sq[None, :] - 2.0 * X @ X.T, 0.0)


def median_width(d2: np.ndarray) -> float:
    """The median squared distance between distinct rows (1 when there is none or it is 0)."""
    width = float(np.median(d2[np.triu_indices(len(d2), 1)])) if len(d2) > 1 else 1.0
    return width if width > 0 else 1.0


def smoothing_gamma(d2: np.ndarray, answers: np.ndarray, ticked: np.ndarray) -> float:
    """The grid's gamma under which the other episodes best predict each answered episode's ticks.

    Leave one episode out: its answers' log-likelihood under the Beta-smoothed
    rate from every other episode (posterior mean), summed over episodes and labels.
    """
    answers = np.asarray(answers, float)
    ticked = np.asarray(ticked, float)
    width = median_width(d2)
    seen = answers > 0
    if seen.sum() < 2:
        return SMOOTHING_GRID[len(SMOOTHING_GRID) // 2] / width
    best, best_ll = None, -np.inf
    for scale in SMOOTHING_GRID:
        gamma = scale / width
        W = np.exp(-gamma * d2[np.ix_(seen, seen)])
        np.fill_diagonal(W, 0.0)
        yes = W @ ticked[seen]
        no = W @ (answers[seen, None] - ticked[seen])
        p = (1.0 + yes) / (2.0 + yes + no)
        ll = float(
            np.sum(ticked[seen] * np.log(p) + (answers[seen, None] - ticked[seen]) * np.log1p(-p))
        )
        if ll > best_ll:
            best, best_ll = gamma, ll
    return float(best)


def neighbor_uncertainty(
    features: np.ndarray, answers: np.ndarray, ticked: np.ndarray
) -> np.ndarray:
    """Per episode: how unsure its own and its neighbours' answers leave its labels (mean LU)."""
    from scipy.special import betainc

    d2 = squared_distances(features)
    W = np.exp(-smoothing_gamma(d2, answers, ticked) * d2)
    ticked = np.asarray(ticked, float)
    yes = W @ ticked
    no = W @ (np.asarray(answers, float)[:, None] - ticked)
    below = betainc(1.0 + yes, 1.0 + no, 0.5)
    return np.mean(2.0 * np.minimum(below, 1.0 - below), axis=1)


def scores(
    strategy: str,
    decisions: np.ndarray,
    answers: np.ndarray,
    ticked: np.ndarray,
    rng: np.random.Generator,
    features: np.ndarray | None = None,
) -> np.ndarray:
    """Each eligible episode's score under ``strategy`` (higher = ask about it sooner)."""
    check_strategy(strategy, "strategy")
    if strategy == "random":
        return rng.random(len(answers))
    if strategy == "balanced":
        return neighbor_uncertainty(features, answers, ticked)
    mu = model_uncertainty(decisions)
    if strategy == "margin":
        return mu
    assert strategy == "lmu"
    return np.sqrt(label_uncertainty(answers, ticked) * mu)


def ranked(score: np.ndarray, tiebreak: np.ndarray) -> np.ndarray:
    """Indices by score, highest first; equal scores in ``tiebreak`` order (a seeded draw).

    An RBF SVM with the paper's gamma = 2 gives every episode far from its
    support vectors the same decision value, so ties are common: broken at
    random, they do not favour the first episode ids.
    """
    return np.lexsort((np.asarray(tiebreak, float), -np.asarray(score, float)))


def diverse_batch(
    score: np.ndarray, features: np.ndarray, n: int, diversity: float, tiebreak: np.ndarray
) -> np.ndarray:
    """``n`` indices: greedy on score * (1 - diversity * max RBF similarity to those picked).

    Features are standardised over the candidate pool; the RBF width is the
    pool's median squared distance, so "similar" means close for this pool.
    ``diversity`` 0 is the plain top n.
    """
    order = ranked(score, tiebreak)
    n = min(n, len(order))
    if diversity <= 0 or n <= 1:
        return order[:n]
    pool = order[: max(POOL_FACTOR * n, n + 50)]
    d2 = squared_distances(np.asarray(features, float)[pool])
    width = median_width(d2)
    s = np.asarray(score, float)[pool]  # in rank order: argmax's first = the better ranked
    nearest = np.zeros(len(pool))
    taken = np.zeros(len(pool), bool)
    picked = []
    for _ in range(n):
        adjusted = np.where(taken, -np.inf, s * (1.0 - min(diversity, 1.0) * nearest))
        i = int(np.argmax(adjusted))  # first of equal values: the better-ranked one
        picked.append(i)
        taken[i] = True
        nearest = np.maximum(nearest, np.exp(-d2[i] / width))
    return pool[np.array(picked)]


def choose(
    strategy: str,
    decisions: np.ndarray,
    answers: np.ndarray,
    ticked: np.ndarray,
    features: np.ndarray,
    n: int,
    seed: int,
    diversity: float = DEFAULT_DIVERSITY,
    eligible: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the ``n`` episodes to ask about, in order; every row's score).

    Rows are episodes; only the ``eligible`` ones (default: all) may be picked
    (the caller marks held-out and capped ones). The others still count as
    evidence for ``balanced`` (a capped episode's answers speak for its
    neighbours); ineligible rows score NaN. ``random`` is a uniform draw
    without replacement among the eligible; neither it nor ``balanced`` (whose
    counts already spread the picks) is thinned for diversity.
    """
    eligible = np.ones(len(answers), bool) if eligible is None else np.asarray(eligible, bool)
    rows = np.flatnonzero(eligible)
    rng = np.random.default_rng([seed, 0x5E1EC7])
    if strategy == "balanced":
        score = scores(strategy, decisions, answers, ticked, rng, features)[rows]
    else:
        score = scores(strategy, np.asarray(decisions)[rows], np.asarray(answers)[rows],
                       np.asarray(ticked)[rows], rng)  # fmt: skip
    tiebreak = rng.random(len(score))
    full = np.full(len(eligible), np.nan)
    full[rows] = score
    if strategy == "random":
        return rows[ranked(score, tiebreak)[:n]], full
    if strategy == "balanced":  # fewest answers first, then the score, then the draw
        order = np.lexsort((tiebreak, -score, np.asarray(answers)[rows]))
        return rows[order[:n]], full
    return rows[diverse_batch(score, np.asarray(features)[rows], n, diversity, tiebreak)], full
