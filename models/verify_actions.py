"""Verifying chosen actions: simulate them in PyBullet and judge what happened, two ways.

1. The effect classifier: P(label | e) of the episode's measured effect, called
   true above the label's threshold (the Youden point of its out-of-fold ROC,
   stored in model.json).
2. The simulated crowd's perception, independent of the model: a panel of
   simulated people (``survey.crowd_model``) watches the episode's logged
   trajectory and contacts (``survey.perception``); the label is called true
   when most of the panel perceives it. The panel is the crowd version that
   labelled the lake (``lake_crowd_version``: its simulated answers'
   ``responses.crowd_version``): a lake labelled by crowd ``image`` is judged
   by what the video shows, one labelled by ``logged`` by the logged contacts,
   so a lift never measures the gap between two crowds.

The base rate uses the same two judges on ``BASE_RATE_EPISODES`` fresh
physics-only random-action episodes of the object and the model's action
type. Neither they nor the verified episodes are the lake's own or the
search's rollouts: each set has an episode seed none of those used
(``verify_seeds``), so a verification can never re-score what the model was
trained on or what the search already saw. Both run with the lake's
``sim_params`` when given.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from affordlake.lake import Lake
from affordlake.progress import progress_bar
from affordlake.queries.runner import run_sql
from affordlake.rotations import quat_mul, yaw_quat
from affordlake.schemas.tool_orientation import TOOL_QUATS
from affordlake.sim_logger.actions import frame_origin
from affordlake.sim_logger.collision import collision_model
from affordlake.sim_logger.episode import (
    EpisodeFailure,
    SimParams,
    arm_is_clear,
    below_table_clearance,
    reach_error,
    run_episode,
)
from affordlake.sim_logger.mcap_writer import collision_metadata, episode_metadata
from affordlake.sim_logger.objects import load_catalog, select
from affordlake.sim_logger.reader import Contact, EpisodeLog
from affordlake.sim_logger.robot import JOINT_NAMES, PARK_POSE
from affordlake.sim_logger.scene import build, connect
from affordlake.survey.crowd import DEFAULT_CROWD_VERSION, check_crowd_version
from affordlake.survey.crowd_model import draw_people, perceive_as, version_traits
from affordlake.survey.perception import crowd_cues

PANEL = 5  # simulated people per episode; the label needs a majority
VERIFY_SEED_OFFSET = 1_000_003  # verification episodes draw yaws apart from the lake's
BASE_SEED_OFFSET = 2_000_003  # and the fresh base-rate episodes apart from both
BASE_RATE_EPISODES = 20  # fresh random episodes of the object the base rate is measured on


@dataclass(frozen=True)
class VerifySeeds:
    """The episode seeds of the verified and the base-rate episodes, and what they avoid."""

    verify: int
    base_rate: int
    avoided: tuple[int, ...]  # the lake's episode seeds and the search's rollouts' seed


def verify_seeds(lake_seeds, excluded, seed: int) -> VerifySeeds:
    """Two seeds apart from each other, from every seed of ``lake_seeds`` and ``excluded``."""
    used = {int(s) for s in lake_seeds} | {int(s) for s in excluded}
    avoided = tuple(sorted(used))
    verify = VERIFY_SEED_OFFSET + seed
    while verify in used:
        verify += 1
    used.add(verify)
    base = BASE_SEED_OFFSET + seed
    while base in used:
        base += 1
    return VerifySeeds(verify, base, avoided)


def lake_seeds(lake: Lake, object_id: str) -> set[int]:
    """The episode seeds of the lake's episodes of ``object_id`` (every frame and type)."""

    rows = run_sql(
        lake, "SELECT DISTINCT seed FROM episodes WHERE object_id = $object", {"object": object_id}
    ).column("seed")
    return {int(s) for s in rows.to_pylist() if s is not None}


@dataclass
class Judged:
    effect_says: bool
    crowd_says: bool


def lake_crowd_version(lake: Lake) -> str:
    """The crowd version of the lake's simulated answers (``responses.crowd_version``).

    The one with the most answers where a lake holds both; the default
    (``survey.crowd.DEFAULT_CROWD_VERSION``) where it holds none (people's answers
    only, or none yet).
    """
    rows = run_sql(
        lake,
        "SELECT crowd_version, count(*) AS answers FROM responses"
        " WHERE crowd_version IS NOT NULL GROUP BY crowd_version"
        " ORDER BY answers DESC, crowd_version",
    ).column("crowd_version")
    return check_crowd_version(rows[0].as_py()) if len(rows) else DEFAULT_CROWD_VERSION


def crowd_panel(seed: int, version: str = DEFAULT_CROWD_VERSION):
    """The ``PANEL`` simulated people of crowd ``version`` that judge verified episodes."""
    people = draw_people(np.random.default_rng([seed, 0xBA5E]), PANEL)
    return version_traits(people, version, seed)


def crowd_judges(
    cues, label: str, panel, seed: int, round_object: bool, version: str = DEFAULT_CROWD_VERSION
) -> bool:
    """Does most of the panel (crowd ``version``) perceive ``label`` in this episode?"""

    rng = np.random.default_rng([seed, zlib.crc32(cues.episode_id.encode())])
    votes = sum(label in perceive_as(version, cues, p, rng, round_object) for p in panel)
    return votes * 2 > len(panel)


def _log_of(record, spec, model):
    """An in-memory episode as the MCAP reader would return it (for the crowd's perception).

    The joints included: a grasp's cues (the fingers shut, on the object) come
    from their commands, so without them no one would see a pick or a lift.
    The metadata is the MCAP's own (``episode_metadata``: the camera, the
    collision centroid) and the hull's vertices are there, so crowd version
    image sees what the video would show.
    """

    contacts = [
        Contact(c.time_s, c.positions[i], c.normals[i], float(c.forces[i]))
        for c in record.contacts
        for i in range(len(c.forces))
    ]
    return EpisodeLog(
        metadata=episode_metadata(record, spec.metadata(), "", collision_metadata(model)),
        times_s=np.asarray(record.times_s, float),
        object_poses=np.asarray(record.object_poses, float),
        ee_poses=np.asarray(record.ee_poses, float),
        contacts=contacts,
        frame_count=0,
        joint_names=tuple(JOINT_NAMES),
        joint_positions=np.asarray(record.joint_positions, float),
        joint_velocities=np.asarray(record.joint_velocities, float),
        joint_commands=np.asarray(record.joint_commands, float),
        object_points=np.concatenate(model.parts),
    )


class Simulator:
    """One PyBullet client (physics only) that runs given actions on one object."""

    def __init__(self, lake: Lake, object_id: str, frame: str, params=None) -> None:
        """``params``: the lake's ``SimParams`` (``SimParams.from_json`` of its episodes'
        ``sim_params``), so these episodes run as the lake's ran; default: the defaults."""

        self.spec = select(load_catalog(), [object_id])[0]
        self.model = collision_model(self.spec, lake.cache_dir)
        self.params = replace(params or SimParams(), video=False, action_frame=frame)
        self.client = connect("tiny")
        self._scene = None  # the world start_is_clear checks in (run() builds its own)
        self._centroid = np.zeros(3)  # where that world's object rests

    def run(self, action: np.ndarray | None, seed: int, index: int, action_type: str = "line"):
        """(effect, log) of one episode, or None when the action cannot start clear at this yaw.

        ``action``: a parameter vector of ``action_type`` (a line's six without
        its duration take the default 4 s); None draws a random one of that
        type, as ``affordlake simulate`` does.
        """

        rec = self._episode(action, seed, index, action_type)
        return None if rec is None else (rec.effect, _log_of(rec, self.spec, self.model))

    def rollout(self, action: np.ndarray | None, seed: int, index: int, action_type: str):
        """(the parameters run, effect) of one episode with no log kept, or None (see ``run``)."""

        rec = self._episode(action, seed, index, action_type)
        return None if rec is None else (np.asarray(rec.action_params, float), rec.effect)

    def _episode(self, action, seed: int, index: int, action_type: str):
        """One episode in this simulator's scene (rebuilt by ``run_episode``), or None."""
        self._scene = None
        try:
            return run_episode(self.client, self.spec, self.model, seed, index, self.params,
                               None, action, action_type)  # fmt: skip
        except EpisodeFailure:
            return None

    def start_is_clear(self, start: np.ndarray, yaw: float) -> bool:
        """Would an episode with this start (action frame) begin, the object at ``yaw``?

        The episode's own test: above the table clearance, within IK reach,
        and the arm there at least ``clearance_m`` from the object (arm moved
        from its park pose).
        """
        import pybullet as p

        if self._scene is None:
            self._scene = build(
                self.client, self.spec, self.model, np.array([0.0, 0.0, 0.0, 1.0]), visual=False
            )
            self._centroid = np.asarray(
                p.getBasePositionAndOrientation(
                    self._scene.object_body, physicsClientId=self.client
                )[0]
            )
        scene, centroid = self._scene, self._centroid
        # PyBullet places the inertial frame: the yaw, then the mesh's principal axes
        yawed = yaw_quat(yaw)
        q = quat_mul(yawed, self.model.mass.principal_axes_quat)
        p.resetBasePositionAndOrientation(
            scene.object_body,
            tuple(map(float, centroid)),
            tuple(map(float, q)),
            physicsClientId=self.client,
        )
        target = frame_origin(self.params.action_frame, centroid) + start
        if below_table_clearance(target, self.params):
            return False
        scene.robot.reset(PARK_POSE)
        tool = TOOL_QUATS[self.params.tool_orientation]  # where the episode points the hand
        if reach_error(scene.robot, target, tool) > self.params.ik_tolerance_m:
            return False
        return arm_is_clear(scene, self.params)

    def close(self) -> None:
        import pybullet as p

        p.disconnect(self.client)


def verify_actions(
    lake: Lake,
    model,
    object_id: str,
    label: str,
    actions: np.ndarray,
    trials: int,
    seed: int,
    round_object: bool,
    progress: bool = False,
    sim_params: str | None = None,
    episode_seed: int | None = None,
    crowd_version: str | None = None,
) -> dict:
    """Simulate each action ``trials`` times (new random yaws) and judge every episode.

    ``progress``: a bar over the episodes (seconds each); ``sim_params``: the
    lake's (JSON), else the defaults; ``episode_seed``: their seed
    (``verify_seeds``), else ``VERIFY_SEED_OFFSET + seed``; ``crowd_version``:
    the judging crowd's, else the lake's (``lake_crowd_version``).
    """

    version = lake_crowd_version(lake) if crowd_version is None else crowd_version
    sim = Simulator(lake, object_id, model.action_frame, sim_params_of(sim_params))
    episode_seed = VERIFY_SEED_OFFSET + seed if episode_seed is None else episode_seed
    panel = crowd_panel(seed, version)
    threshold = model.threshold(label, "effects")
    effect_hits = crowd_hits = ran = failed = 0
    per_action = []
    with progress_bar("verifying", len(actions) * trials, progress) as bar:
        try:
            for i, action in enumerate(actions):
                hits = [0, 0, 0]
                for t in range(trials):
                    # the model's action features are its type's parameters, in order
                    # (a line's six leave out the duration: the default 4 s)
                    out = sim.run(
                        np.asarray(action, float),
                        episode_seed,
                        i * trials + t,
                        model.action_type,
                    )
                    bar.advance()
                    if out is None:
                        failed += 1
                        continue
                    effect, log = out
                    p = model.probabilities(model.no_action(), effect, "effects")[label][0]
                    by_effect = bool(p >= threshold)
                    cues = crowd_cues(log, version)
                    by_crowd = crowd_judges(cues, label, panel, seed, round_object, version)
                    hits[0] += by_effect
                    hits[1] += by_crowd
                    hits[2] += 1
                per_action.append({"episodes": hits[2], "effect": hits[0], "crowd": hits[1]})
                effect_hits += hits[0]
                crowd_hits += hits[1]
                ran += hits[2]
        finally:
            sim.close()
    return {
        "episodes": ran,
        "episode_seed": episode_seed,
        "crowd_version": version,
        "could_not_start": failed,
        "success_effect_classifier": effect_hits / ran if ran else None,
        "success_crowd": crowd_hits / ran if ran else None,
        "per_action": per_action,
    }


def sim_params_of(sim_params: str | None) -> SimParams | None:
    """The lake's ``SimParams`` from its episodes' ``sim_params`` JSON (None: the defaults)."""
    return None if sim_params is None else SimParams.from_json(sim_params)


@lru_cache(maxsize=32)
def _fresh_episodes(
    lake: Lake,
    object_id: str,
    frame: str,
    n: int,
    episode_seed: int,
    action_type: str,
    sim_params: str | None,
    crowd_version: str,
):
    """(effects, cues as ``crowd_version`` sees them) of ``n`` new random episodes of
    ``action_type`` (physics only, not kept)."""

    sim = Simulator(lake, object_id, frame, sim_params_of(sim_params))
    effects, cues = [], []
    try:
        index = 0
        while len(effects) < n and index < 10 * n:
            out = sim.run(None, episode_seed, index, action_type)
            index += 1
            if out is not None:
                effects.append(out[0])
                cues.append(crowd_cues(out[1], crowd_version))
    finally:
        sim.close()
    return np.array(effects, float).reshape(-1, 7), cues


def base_rates(
    lake: Lake,
    model,
    object_id: str,
    label: str,
    seed: int,
    round_object: bool,
    sim_params: str | None = None,
    episode_seed: int | None = None,
    episodes: int = BASE_RATE_EPISODES,
    crowd_version: str | None = None,
) -> dict:
    """The label's rate on ``episodes`` fresh random-action episodes of the object, by both judges.

    Fresh, of the episode seed ``episode_seed`` (``verify_seeds``; else
    ``BASE_SEED_OFFSET + seed``): none of the lake's, whose labels the model
    was fitted on. The crowd: ``crowd_version``'s, else the lake's.
    """
    frame, action_type = model.action_frame, model.action_type
    version = lake_crowd_version(lake) if crowd_version is None else crowd_version
    episode_seed = BASE_SEED_OFFSET + seed if episode_seed is None else episode_seed
    effects, cues = _fresh_episodes(
        lake, object_id, frame, episodes, episode_seed, action_type, sim_params, version
    )
    p = model.probabilities(model.no_action(), effects, "effects")[label]
    panel = crowd_panel(seed, version)
    crowd = [crowd_judges(c, label, panel, seed, round_object, version) for c in cues]
    return {
        "episodes": len(effects),
        "fresh_episodes": len(effects),
        "episode_seed": episode_seed,
        "crowd_version": version,
        "effect_classifier": float(np.mean(p >= model.threshold(label, "effects"))),
        "crowd": float(np.mean(crowd)) if crowd else None,
    }
