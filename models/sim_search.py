"""``select-action --search sim``: choose actions by simulating them, not by predicting.

A lake of 90 episodes has 10 of an object: too few for a forward model to
tell one action's effect from another's (issue 31: the k-NN gave the top five
actions one neighbour's effect). The project owns the simulator, so this
search runs each candidate action in PyBullet, physics only, with the lake's
own ``sim_params`` (frame, cubes, clearance, timing, primitives), the object
yawed as the lake's episodes were (each rollout is an episode of its own
seed and index: the yaw comes from ``episode_rng``), and scores each
rollout's measured effect with the effects-only labeling function
P(label | e) (``feature_set``, default ``effects``).

Why P(label | e) and not P(label | a, e): the crowd labels what happened,
which the effect measures and the action only causes; given a simulated
effect, the action's features add what they correlated with in the lake's
few episodes, and a search that chooses the action exploits exactly that (a
pass near the object scored "touch" although it moved nothing). On held-out
episodes the demo lake's combined classifier is near chance (grouped-fold
macro AUROC 0.58, actions 0.53) and the effects-only one is not (0.83), and
most candidates are actions the lake never ran (docs/models.md, "Action
selection").

The cross-entropy method over rollouts, after a screening round:

1. Round 0 screens: a third of the budget draws candidates as the lake's
   episodes drew their actions, one rollout each (an episode with no action
   given, so ``run_episode`` draws a start clear of the object at its yaw,
   ``_clear_action``). The object's lake episodes are draws already run
   once (their recorded effects), ranked beside them. The best quarter of
   the fresh draws' number (at least 2; lake episodes at most half of them)
   replay their action at the other yaws. A lake episode's recorded effect
   promotes it but is not one of its scores: the classifier was fitted on
   it, so its score there is in-sample. Why screen: where the label is rare among random
   actions (a can knocked over by 1 in 6), the few candidates a round of full
   three-yaw evaluations can afford often hold none that shows it, and the
   Gaussian then refits to actions that never come near it. Why the lake's
   episodes: they are the actions people already saw get the label, where
   the labeling function is surest (it was fitted on them).
2. Later rounds sample a Gaussian refit to the best candidates, clipped to
   the search box (``select.search_box``); a start that meets the object at
   a yaw cannot run there and scores 0 for that yaw, as it would for a user.
3. A candidate's expected score is its rollouts' mean P(label | e),
   shrunk towards the search's overall mean by ``PRIOR_ROLLOUTS`` pseudo
   rollouts, so that one lucky yaw does not win. Only candidates run at every
   yaw are candidates: a screened draw that was not promoted is counted in
   the record (``screened``), never chosen.

Rollouts are never written to the lake. They run in this process, in
forked worker processes (``workers``) or as Ray tasks through
``RayExecutor`` (``ray_address``).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.models.verify_actions import Simulator
from affordlake.progress import progress_bar
from affordlake.schemas.action_types import LINE
from affordlake.schemas.primitives import primitive
from affordlake.sim_logger.batch import Task
from affordlake.sim_logger.episode import SimParams
from affordlake.sim_logger.ray_executor import RayExecutor

ROLLOUT_SEED_OFFSET = 3_000_017  # the search's episodes: apart from the lake's and verify's
DEFAULT_ROLLOUTS = 120  # ~30 s of physics-only episodes on 2 workers (docs/models.md)
YAWS = 3  # rollouts per candidate, each its own yaw
ROUNDS = 3  # the screening round and the Gaussian rounds after it
SCREEN_SHARE = 1 / 3  # of the budget: round 0's draws, one rollout each
ELITE_SHARE = 0.25
PRIOR_ROLLOUTS = 1.0
MIN_SD = 0.005  # metres (or radians, seconds): the Gaussian never collapses below this


@dataclass(frozen=True)
class RolloutTask(Task):
    """One rollout: an episode (seed, index) of the object; ``action`` None draws one."""

    action: tuple[float, ...] | None = None
    action_type: str = LINE


@dataclass(frozen=True)
class RolloutJob:
    """What every rollout worker needs: the lake (its mesh cache), the object, the parameters."""

    lake_root: Path
    object_id: str
    params: object  # SimParams, the lake's


@dataclass(frozen=True)
class Rollout:
    """What one rollout gave: the parameters run, and the effect (None: could not start)."""

    index: int
    action: tuple[float, ...] | None
    effect: tuple[float, ...] | None
    episode_id: str = ""
    status: str = "finished"


@dataclass
class SimSearch:
    """Every candidate tried, its rollouts' scores, and the search's record."""

    candidates: np.ndarray  # (m, model's action features)
    scores: list[list[float]]  # per candidate, one P(label | e) per rollout (0: no start)
    effects: list[list[np.ndarray]]  # per candidate, the effects of the rollouts that ran
    seed: int  # the rollouts' episode seed
    rollouts: int
    sim_params: dict  # the lake's, as the rollouts ran them
    screened: int = 0  # round 0's draws (only the promoted ones are candidates)
    lake_screened: int = 0  # the object's lake episodes ranked beside the draws
    from_lake: int = 0  # promoted candidates that are lake episodes' actions

    def expected(self) -> np.ndarray:
        """Each candidate's mean score, shrunk towards the overall mean (``PRIOR_ROLLOUTS``)."""
        flat = [s for row in self.scores for s in row]
        prior = float(np.mean(flat)) if flat else 0.0
        return np.array(
            [
                (sum(row) + PRIOR_ROLLOUTS * prior) / (len(row) + PRIOR_ROLLOUTS)
                for row in self.scores
            ]
        )


# --- workers -----------------------------------------------------------------

_SIMULATORS: dict = {}  # (lake, object) -> this process's Simulator


def _simulator(job: RolloutJob):

    key = (str(job.lake_root), job.object_id)
    sim = _SIMULATORS.get(key)
    if sim is None:
        sim = _SIMULATORS[key] = Simulator(
            Lake.of(job.lake_root), job.object_id, job.params.action_frame, job.params
        )
    return sim


def run_rollout(job: RolloutJob, task: RolloutTask) -> Rollout:
    """One rollout in this process (its PyBullet client kept between rollouts)."""
    action = None if task.action is None else np.asarray(task.action, float)
    out = _simulator(job).rollout(action, task.seed, task.index, task.action_type)
    if out is None:
        return Rollout(task.index, task.action, None, task.episode_id)
    params, effect = out
    return Rollout(
        task.index, tuple(map(float, params)), tuple(map(float, effect)), task.episode_id
    )


def run_rollout_task(token: str, job_box: list, task: RolloutTask) -> Rollout:
    """``RayExecutor``'s task: one rollout in a Ray worker (``job_box[0]``: the job's ref)."""
    import ray

    return run_rollout(ray.get(job_box[0]), task)


_JOB: RolloutJob | None = None


def _init_pool(job: RolloutJob) -> None:
    global _JOB
    _JOB = job


def _in_pool(task: RolloutTask) -> Rollout:
    assert _JOB is not None
    return run_rollout(_JOB, task)


def run_rollouts(
    job: RolloutJob,
    tasks: Sequence[RolloutTask],
    workers: int = 1,
    ray_address: str | None = None,
    bar=None,
) -> list[Rollout]:
    """The tasks' rollouts in task order: here, in forked processes, or on Ray."""
    out: dict[int, Rollout] = {}

    def done(r: Rollout) -> None:
        out[r.index] = r
        if bar is not None:
            bar.advance()

    if ray_address is not None:
        executor = RayExecutor(
            address=None if ray_address == "local" else ray_address,
            episode_task=run_rollout_task,
        )
        by_id = {t.episode_id: t for t in tasks}
        for r in executor.run(job, tasks):
            if not isinstance(r, Rollout):  # the executor's failed outcome: no start
                t = by_id[r.episode_id]
                r = Rollout(t.index, t.action, None, t.episode_id, "failed")
            done(r)
    elif workers <= 1 or len(tasks) <= 1:
        for t in tasks:
            done(run_rollout(job, t))
    else:
        # fork, as LocalExecutor does: the parent's PyBullet clients are not used there
        ctx = multiprocessing.get_context("fork")
        with cf.ProcessPoolExecutor(
            max_workers=min(workers, len(tasks)),
            mp_context=ctx,
            initializer=_init_pool,
            initargs=(job,),
        ) as pool:
            for fut in cf.as_completed([pool.submit(_in_pool, t) for t in tasks]):
                done(fut.result())
    return [out[t.index] for t in tasks]


def close_simulators() -> None:
    """Disconnect this process's rollout clients."""
    for sim in _SIMULATORS.values():
        sim.close()
    _SIMULATORS.clear()


# --- the search --------------------------------------------------------------


def feature_indices(action_type: str, action_features: Sequence[str]) -> list[int]:
    """Where each of the model's action features sits in its type's parameter vector."""
    names = list(primitive(action_type).parameter_names)
    try:
        return [names.index(f.removeprefix("a_")) for f in action_features]
    except ValueError as exc:
        raise AffordlakeError(
            f"the model's action features {list(action_features)} are not all {action_type}"
            f" parameters ({', '.join(names)})"
        ) from exc


@dataclass(frozen=True)
class RoundPlan:
    """How a budget of rollouts is spent: screened draws, promotions, Gaussian rounds."""

    screen: int  # round 0's draws, one rollout each
    promote: int  # of them, replayed at the other yaws
    rounds: tuple[int, ...]  # candidates per later round, each at every yaw

    def rollouts(self, yaws: int) -> int:
        return self.screen + self.promote * (yaws - 1) + sum(self.rounds) * yaws


def plan_rounds(rollouts: int, yaws: int = YAWS, rounds: int = ROUNDS) -> RoundPlan:
    """Round 0's screening and the later rounds for a budget of ``rollouts``."""
    if rollouts < yaws * 2:
        raise AffordlakeError(
            f"--rollouts must be >= {yaws * 2} ({yaws} yaws per candidate, 2 candidates)"
        )
    screen = max(2, int(rollouts * SCREEN_SHARE))
    promote = max(2, int(round(ELITE_SHARE * screen)))
    left = (rollouts - screen - promote * (yaws - 1)) // yaws
    later = max(1, min(rounds - 1, left // 4)) if left > 0 else 0
    per = [left // later] * later if later else []
    if per:
        per[0] += left - sum(per)
    return RoundPlan(screen, promote, tuple(per))


def _promoted(ranked: np.ndarray, drawn: int, promote: int) -> np.ndarray:
    """Round 0's promoted indices, best first: lake episodes (indices from ``drawn`` on) take
    at most half the places, since their scores are in-sample; fresh draws the rest."""
    lake = [i for i in ranked if i >= drawn]
    fresh = [i for i in ranked if i < drawn][: promote - min(len(lake), promote // 2)]
    chosen = set(fresh) | set(lake[: promote - len(fresh)])
    return np.array([i for i in ranked if i in chosen], dtype=int)


def simulate_search(
    lake,
    model,
    object_id: str,
    label: str,
    low: np.ndarray,
    high: np.ndarray,
    sim_params_json: str,
    rollouts: int = DEFAULT_ROLLOUTS,
    seed: int = 0,
    feature_set: str = "effects",
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = False,
    yaws: int = YAWS,
    known: tuple[np.ndarray, np.ndarray] | None = None,
) -> SimSearch:
    """The cross-entropy method over simulated rollouts (module doc); nothing is written.

    ``known``: (actions, effects) of the object's lake episodes, in the model's action
    features: round 0's screening ranks them beside its fresh draws.
    """

    params = SimParams.from_json(sim_params_json)
    job = RolloutJob(lake.root, object_id, params)
    action_type, features = model.action_type, model.action_features
    pick = feature_indices(action_type, features)
    rollout_seed = ROLLOUT_SEED_OFFSET + seed
    rng = np.random.default_rng([seed, 0x5105EA])
    plan = plan_rounds(rollouts, yaws)
    candidates: list[np.ndarray] = []
    scores: list[list[float]] = []
    effects: list[list[np.ndarray]] = []
    next_index = 0

    def tasks_for(actions: Sequence[np.ndarray | None], yaw_count: int) -> list[RolloutTask]:
        nonlocal next_index
        out = []
        for a in actions:
            for _ in range(yaw_count):
                value = None if a is None else tuple(map(float, a))
                out.append(RolloutTask(object_id, rollout_seed, next_index, value, action_type))
                next_index += 1
        return out

    def rated(actions: np.ndarray, found: np.ndarray) -> np.ndarray:
        """P(label | .) of each (action, effect) row."""
        return model.probabilities(actions, found, feature_set)[label]

    def score(actions: np.ndarray, runs: list[list[np.ndarray | None]]) -> None:
        """Record each candidate with its rollouts' effects (None: could not start there)."""
        for action, mine in zip(actions, runs, strict=True):
            ran = [e for e in mine if e is not None]
            row = [0.0] * (len(mine) - len(ran))
            if ran:
                a = np.repeat(action[None, :], len(ran), axis=0)
                row += [float(v) for v in rated(a, np.array(ran))]
            candidates.append(action)
            scores.append(row)
            effects.append([np.asarray(e) for e in ran])

    def effects_of(found: list[Rollout]) -> list[np.ndarray | None]:
        return [None if r.effect is None else np.asarray(r.effect) for r in found]

    try:
        with progress_bar(
            f"simulating {object_id} for {label}", plan.rollouts(yaws), progress
        ) as bar:
            # round 0: each draw's one rollout draws its action as the lake's episodes did;
            # the object's lake episodes are draws already run once
            first = run_rollouts(job, tasks_for([None] * plan.screen, 1), workers, ray_address, bar)
            drawn = [r for r in first if r.action is not None and r.effect is not None]
            actions = np.array([np.asarray(r.action)[pick] for r in drawn]).reshape(-1, len(pick))
            found = np.array([r.effect for r in drawn], float).reshape(-1, 7)
            lake_screened = 0
            if known is not None:
                whole = np.isfinite(known[0]).all(axis=1) & np.isfinite(known[1]).all(axis=1)
                actions = np.vstack([actions, known[0][whole]])
                found = np.vstack([found, known[1][whole]])
                lake_screened = int(whole.sum())
            ranked = np.argsort(-rated(actions, found), kind="stable")
            best = _promoted(ranked, len(drawn), plan.promote)
            from_lake = int(np.sum(best >= len(drawn)))
            actions, found = actions[best], found[best]
            rest = effects_of(
                run_rollouts(job, tasks_for(actions, yaws - 1), workers, ray_address, bar)
            )
            bar.advance((plan.promote - len(best)) * (yaws - 1))  # draws with no start
            step = yaws - 1
            score(
                actions,
                [
                    # a lake episode's own effect promoted it but does not score it: the
                    # classifier was fitted on it
                    [
                        *([found[c]] if best[c] < len(drawn) else []),
                        *rest[c * step : (c + 1) * step],
                    ]
                    for c in range(len(best))
                ],
            )
            for n in plan.rounds:
                if not candidates:
                    break
                values = np.array([np.mean(row) for row in scores])
                k = max(2, int(round(ELITE_SHARE * len(values))))
                elite = np.vstack(candidates)[np.argsort(-values, kind="stable")[:k]]
                mean, sd = elite.mean(axis=0), np.maximum(elite.std(axis=0), MIN_SD)
                actions = np.clip(rng.normal(mean, sd, size=(n, len(mean))), low, high)
                ran = effects_of(
                    run_rollouts(job, tasks_for(actions, yaws), workers, ray_address, bar)
                )
                score(actions, [ran[c * yaws : (c + 1) * yaws] for c in range(n)])
    finally:
        close_simulators()
    if not candidates:
        raise AffordlakeError(
            f"no rollout of {object_id} could start clear of it in {plan.screen} draws"
        )
    return SimSearch(
        candidates=np.vstack(candidates),
        scores=scores,
        effects=effects,
        seed=rollout_seed,
        rollouts=next_index,
        sim_params=params.to_json(),
        screened=plan.screen,
        lake_screened=lake_screened,
        from_lake=from_lake,
    )
