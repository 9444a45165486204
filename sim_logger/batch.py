"""Many episodes: deterministic ids, an executor that runs them, resume, progress.

An episode is finished when its MCAP exists (it is written last, after the
MP4, each by atomic rename), so a run killed at any point resumes where it
stopped with no duplicate and no half file. Each episode's result depends only
on (seed, object, index), never on the worker count, the executor or the order.

An executor turns tasks into outcomes: :class:`LocalExecutor` here (one
process, or a pool of forked ones, writing into the lake), or
``affordlake.sim_logger.ray_executor.RayExecutor`` (Ray tasks that hand the
files back to this process, which writes them). Either way the driver here
plans, writes what comes back, counts and draws the progress bar.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Protocol

import numpy as np

from affordlake.atomic import atomic_open, is_temporary
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.progress import progress_bar
from affordlake.schemas.action_frame import LEGACY_ACTION_FRAME
from affordlake.schemas.action_types import action_of
from affordlake.sim_logger.choices import RENDERERS
from affordlake.sim_logger.collision import collision_model
from affordlake.sim_logger.episode import EpisodeFailure, SimParams, episode_id, run_episode
from affordlake.sim_logger.mcap_writer import (
    collision_metadata,
    episode_metadata,
    write_episode_mcap,
)
from affordlake.sim_logger.objects import ObjectSpec, load_catalog, select
from affordlake.sim_logger.reader import read_metadata
from affordlake.sim_logger.render import Renderer
from affordlake.sim_logger.scene import connect
from affordlake.sim_logger.video import encode_annexb, rgb_to_yuv420p, write_mp4


@dataclass
class BatchResult:
    finished: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)  # already done (resumed)
    failed: list[tuple[str, str]] = field(default_factory=list)  # (episode_id, reason)


@dataclass(frozen=True)
class Task:
    object_id: str
    seed: int
    index: int

    @property
    def episode_id(self) -> str:
        return episode_id(self.object_id, self.seed, self.index)


@dataclass(frozen=True)
class Outcome:
    """What became of one task.

    ``files`` are (lake-relative path, bytes) for the driver to write, in
    order (the MCAP last: it marks the episode done); empty when the worker
    wrote into the lake itself.
    """

    episode_id: str
    status: str  # finished | failed
    reason: str = ""
    files: tuple[tuple[str, bytes], ...] = ()


@dataclass(frozen=True)
class Job:
    """What every worker of one batch needs: where the lake is, the objects, the parameters.

    With distractors, ``specs`` is the whole catalog (in its order: the pool they are drawn
    from); without, only the objects of the tasks.
    """

    lake_root: Path
    specs: tuple[ObjectSpec, ...]
    models: dict
    params: SimParams


class Executor(Protocol):
    """Runs a batch's tasks; yields one outcome per task as each finishes, in any order."""

    def run(self, job: Job, tasks: Sequence[Task]) -> Iterator[Outcome]: ...


class _Worker:
    """One process's PyBullet client and the objects it simulates."""

    def __init__(self, lake_root: Path, specs, models, params: SimParams) -> None:

        self.lake = Lake.of(lake_root)
        self.specs = {s.object_id: s for s in specs}
        self.models = models
        self.params = params
        self.client = connect(params.renderer if params.video else "tiny")
        self.renderer = (
            Renderer(self.client, params.camera, params.renderer) if params.video else None
        )

    def close(self) -> None:
        import pybullet as p

        p.disconnect(self.client)

    def run(self, task: Task) -> Outcome:

        spec, model = self.specs[task.object_id], self.models[task.object_id]
        eid = task.episode_id
        pool = [(s, self.models[oid]) for oid, s in self.specs.items()]
        try:
            rec = run_episode(
                self.client,
                spec,
                model,
                task.seed,
                task.index,
                self.params,
                self.renderer,
                pool=pool if self.params.distractors else (),
            )
        except EpisodeFailure as exc:
            return Outcome(eid, "failed", str(exc))
        except Exception as exc:  # a PyBullet error must not stop the batch
            return Outcome(eid, "failed", f"{type(exc).__name__}: {exc}")
        video_rel = ""
        packets: list[bytes] = []
        if self.params.video:
            mp4 = self.lake.episode_video(task.object_id, eid)
            planes = [rgb_to_yuv420p(f) for f in rec.frames]  # once, for both encodes
            write_mp4(mp4, planes, self.params.fps)
            video_rel = self.lake.relative(mp4)
            packets = encode_annexb(planes, self.params.fps)
        meta = episode_metadata(rec, spec.metadata(), video_rel, collision_metadata(model))
        points = np.concatenate(model.parts)  # so the 3D view shows the object moving
        mesh = (spec.mesh.vertices, spec.mesh.faces)
        target = self.lake.episode_mcap(task.object_id, eid)
        write_episode_mcap(target, rec, packets, meta, points, mesh)
        return Outcome(eid, "finished")


_WORKER: _Worker | None = None


def _init_worker(job: Job) -> None:
    global _WORKER
    _WORKER = _Worker(job.lake_root, job.specs, job.models, job.params)


def _run_in_worker(task: Task) -> Outcome:
    assert _WORKER is not None
    return _WORKER.run(task)


@dataclass(frozen=True)
class LocalExecutor:
    """This machine: the tasks in this process (``workers=1``) or in forked worker processes."""

    workers: int = 1

    def run(self, job: Job, tasks: Sequence[Task]) -> Iterator[Outcome]:
        if self.workers == 1 or len(tasks) == 1:
            worker = _Worker(job.lake_root, job.specs, job.models, job.params)
            try:
                for task in tasks:
                    yield worker.run(task)
            finally:
                worker.close()
            return
        # fork: no re-import of the caller's __main__; the parent holds no
        # PyBullet client, and the workers exist before the progress thread.
        ctx = multiprocessing.get_context("fork")
        with cf.ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)),
            mp_context=ctx,
            initializer=_init_worker,
            initargs=(job,),
        ) as pool:
            futures = [pool.submit(_run_in_worker, t) for t in tasks]
            try:
                for fut in cf.as_completed(futures):
                    yield fut.result()
            finally:
                for f in futures:
                    f.cancel()


def is_done(lake: Lake, task: Task, video: bool) -> bool:
    """A finished episode: its MCAP exists (and, if video is wanted, it has one)."""
    mcap = lake.episode_mcap(task.object_id, task.episode_id)
    if not mcap.is_file():
        return False
    if not video:
        return True

    try:
        rel = read_metadata(mcap).get("video", "")
    except Exception:
        return False
    return bool(rel) and (lake.root / rel).is_file()


def remove_leftovers(lake: Lake, object_ids: list[str]) -> None:
    """Delete temporary files of an interrupted run (never seen as episodes)."""
    for oid in object_ids:
        for folder in (lake.episodes_dir / oid, lake.videos_dir / oid):
            if folder.is_dir():
                for path in folder.iterdir():
                    if is_temporary(path):
                        path.unlink(missing_ok=True)


def check_renderer(renderer: str) -> None:
    """Fail early, in one line, when the renderer cannot run here."""
    if renderer not in RENDERERS:
        raise AffordlakeError(f"unknown renderer {renderer!r} (choose tiny or egl)")
    if renderer == "egl":
        import pybullet as p

        try:
            client = connect("egl")
        except RuntimeError as exc:
            raise AffordlakeError(f"--renderer egl: {exc}") from None
        p.disconnect(client)


def _prepare_models(specs: list[ObjectSpec], cache_dir: Path) -> dict:
    """Collision models, decomposed once here (serially) and shared with every worker."""

    return {s.object_id: collision_model(s, cache_dir) for s in specs}


def simulate(
    lake_root: Path,
    *,
    objects: list[str] | None = None,
    episodes_per_object: int = 2,
    seed: int = 0,
    workers: int = 1,
    video: bool = True,
    ycb_dir: Path | None = None,
    renderer: str = "tiny",
    progress: bool = True,
    params: SimParams | None = None,
    executor: Executor | None = None,
) -> BatchResult:
    """Simulate ``episodes_per_object`` episodes of each object into the lake; resumable.

    ``executor`` runs the episodes (default: ``LocalExecutor(workers)``).
    """
    if episodes_per_object < 0:
        raise AffordlakeError(f"--episodes-per-object must be >= 0, not {episodes_per_object}")
    if workers < 1:
        raise AffordlakeError(f"--workers must be >= 1, not {workers}")
    executor = executor or LocalExecutor(workers)
    catalog = load_catalog(ycb_dir, objects)
    specs = select(catalog, objects)
    params = replace(params or SimParams(), renderer=renderer, video=video)
    check_distractors(params.distractors, len(catalog))
    if video:
        check_renderer(renderer)
    elif renderer not in RENDERERS:
        raise AffordlakeError(f"unknown renderer {renderer!r} (choose tiny or egl)")
    given = Lake.of(lake_root)
    lake = Lake(given.root.absolute(), given.catalog)
    remove_leftovers(lake, [s.object_id for s in specs])

    result = BatchResult()
    todo: list[Task] = []
    for spec in specs:
        for index in range(episodes_per_object):
            task = Task(spec.object_id, seed, index)
            if is_done(lake, task, video):
                result.skipped.append(task.episode_id)
            else:
                todo.append(task)
    if result.skipped:
        _check_same_frame(lake, result.skipped[0], params.action_frame)
        _check_same_distractors(lake, result.skipped[0], params.distractors)
        _check_same_types(lake, result.skipped, params)
    if not todo:
        return result
    needed = tuple(s for s in specs if any(t.object_id == s.object_id for t in todo))
    if params.distractors:
        needed = tuple(catalog)
    job = Job(lake.root, needed, _prepare_models(list(needed), lake.cache_dir), params)
    outcomes = executor.run(job, todo)
    try:
        with _progress(progress, len(todo), len(result.skipped)) as bar:
            for outcome in outcomes:
                write_files(lake, outcome.files)
                _record(result, outcome, bar)
    finally:
        outcomes.close()  # stops the executor's workers when the driver is interrupted
    order = {t.episode_id: i for i, t in enumerate(todo)}
    result.finished.sort(key=order.__getitem__)
    result.failed.sort(key=lambda f: order[f[0]])
    return result


def _check_same_frame(lake: Lake, done_id: str, frame: str) -> None:
    """Resuming into episodes of another action frame would mix two frames under one seed."""

    mcap = lake.episode_mcap(done_id.rsplit("-s", 1)[0], done_id)
    found = read_metadata(mcap).get("action_frame", LEGACY_ACTION_FRAME)
    if found != frame:
        raise AffordlakeError(
            f"{mcap}: simulated with --action-frame {found}, this batch asks for {frame};"
            " use another --lake (or --seed) for the other frame"
        )


def check_distractors(count: int, catalog_size: int) -> None:
    """--distractors: 0 up to the number of other objects in the catalog."""
    if not 0 <= count < catalog_size:
        raise AffordlakeError(
            f"--distractors must be 0 to {catalog_size - 1} (the catalog's other objects),"
            f" not {count}"
        )


def _check_same_distractors(lake: Lake, done_id: str, count: int) -> None:
    """Resuming with another --distractors would give one seed two kinds of scene."""
    import json

    mcap = lake.episode_mcap(done_id.rsplit("-s", 1)[0], done_id)
    scene = read_metadata(mcap).get("scene")
    found = json.loads(scene)["distractor_count"] if scene else 0
    if found != count:
        raise AffordlakeError(
            f"{mcap}: simulated with --distractors {found}, this batch asks for {count};"
            " use another --lake (or --seed) for the other scene"
        )


def _check_same_types(lake: Lake, done_ids: list[str], params: SimParams) -> None:
    """Each episode already done must be of the primitive this batch gives its index.

    The type follows the index round robin over ``--actions``; resuming with
    another list would leave two primitives under one (seed, index).
    """

    for done_id in done_ids:
        object_id, rest = done_id.rsplit("-s", 1)
        mcap = lake.episode_mcap(object_id, done_id)
        found, _ = action_of(read_metadata(mcap), str(mcap))
        wanted = params.action_type_for(int(rest.rsplit("-", 1)[1]))
        if found != wanted:
            raise AffordlakeError(
                f"{mcap}: a {found} episode, where this batch's --actions"
                f" {','.join(params.action_types)} gives index a {wanted};"
                " use another --lake (or --seed) for other actions"
            )


def write_files(lake: Lake, files: Sequence[tuple[str, bytes]]) -> None:
    """Write an episode's files handed back by a worker, each atomically, in the given order."""
    for rel, data in files:
        with atomic_open(lake.root / rel, "wb") as f:
            f.write(data)


def _record(result: BatchResult, outcome: Outcome, bar) -> None:
    if outcome.status == "finished":
        result.finished.append(outcome.episode_id)
    else:
        result.failed.append((outcome.episode_id, outcome.reason))
        bar.log(f"episode {outcome.episode_id} failed: {outcome.reason}")
    bar.advance(failed=outcome.status != "finished")


class _Bar:
    """The simulation's progress bar (``affordlake.progress``) with episodes/s and failures."""

    def __init__(self, enabled: bool, total: int, skipped: int) -> None:
        self.enabled, self.total, self.skipped = enabled, total, skipped
        self._start = time.monotonic()
        self._done = 0
        self._failed = 0

    def __enter__(self) -> _Bar:

        self._context = progress_bar("simulating", self.total, self.enabled, note=True)
        self._bar = self._context.__enter__()
        if self.skipped:
            self._bar.log(f"resuming: {self.skipped} episodes already done")
        return self

    def advance(self, failed: bool = False) -> None:
        self._done += 1
        self._failed += failed
        rate = self._done / max(time.monotonic() - self._start, 1e-9)
        text = f"{rate:.2f} episodes/s" + (f", {self._failed} failed" if self._failed else "")
        self._bar.advance(note=text)

    def log(self, text: str) -> None:
        self._bar.log(text)

    def __exit__(self, *exc) -> None:
        self._context.__exit__(*exc)


def _progress(enabled: bool, total: int, skipped: int) -> _Bar:
    return _Bar(enabled, total, skipped)
