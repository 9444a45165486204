"""Shared fixtures. ``sim_lake``: a small lake of real simulated episodes, built once per run.

Under pytest-xdist every worker asks for it; the first one builds it under the
run's shared base temp folder while holding a file lock, the others wait and
reuse it. Tests must not modify it (copy it first).
"""

from __future__ import annotations

import fcntl
import json
import os
from pathlib import Path

import pytest

SIM_LAKE_OBJECTS = None  # all 9
SIM_LAKE_EPISODES = 2
SIM_LAKE_SEED = 0
REPO = Path(__file__).resolve().parents[1]
YCB_SAMPLE = REPO.parent / "shared" / "ycb-sample"
# Fixtures that simulate a batch of episodes (sim_lake takes ~30 s on 2 cores):
# a test that uses one is slow, so `make test-fast` leaves it to `make test`.
SLOW_FIXTURES = {"sim_lake", "labelled_lake"}

# One BLAS/OpenMP thread per xdist worker (and the commands it starts): `-n 2` already
# gives each worker one of the 2 cores, and two threads per worker spin against each
# other's (an SVD of 240 x 240 took 3x the CPU). Set before numpy loads OpenBLAS.
if os.environ.get("PYTEST_XDIST_WORKER"):
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if SLOW_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)
        if _uses_module_fixture(item) and item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def _uses_module_fixture(item: pytest.Item) -> bool:
    """Whether ``item`` needs a module- or class-scoped fixture. `--dist loadgroup` spreads
    ungrouped tests over the workers one by one, so every worker that ran one of the
    module's tests built its fixture again (a survey behind a TLS proxy, nine collision
    models, an episode): grouped, the module runs on one worker and builds it once."""
    info = getattr(item, "_fixtureinfo", None)
    if info is None:
        return False
    return any(
        fixture.scope in ("module", "class")
        for defs in info.name2fixturedefs.values()
        for fixture in defs
    )


def _run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder this whole run shares: under xdist each worker's basetemp is
    <run>/popen-gwN, so <run>; without xdist basetemp is <run> itself (its parent
    holds every earlier run)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def sim_lake(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """9 objects x 2 episodes, seed 0, TinyRenderer, with video (about 30 s on 2 cores)."""
    from affordlake.sim_logger.batch import simulate

    shared = _run_dir(tmp_path_factory)
    lake = shared / "sim_lake"
    done = shared / "sim_lake.done"
    with open(shared / "sim_lake.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not done.exists():
                result = simulate(
                    lake,
                    objects=SIM_LAKE_OBJECTS,
                    episodes_per_object=SIM_LAKE_EPISODES,
                    seed=SIM_LAKE_SEED,
                    workers=2,
                    video=True,
                    renderer="tiny",
                    progress=False,
                )
                done.write_text(json.dumps({"finished": result.finished, "failed": result.failed}))
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return lake


@pytest.fixture(scope="session")
def ycb_sample() -> Path:
    """The 3 real YCB meshes next to the repository; tests using it skip where absent."""
    if not YCB_SAMPLE.is_dir():
        pytest.skip(f"{YCB_SAMPLE} not present (real YCB meshes are test data only)")
    return YCB_SAMPLE


@pytest.fixture(scope="session")
def sim_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A V-HACD cache folder shared by this run's sim tests, across xdist workers: each
    mesh is decomposed once per run, and its atomic writes make a race harmless."""
    cache = _run_dir(tmp_path_factory) / "sim_cache"
    cache.mkdir(exist_ok=True)
    return cache


@pytest.fixture(scope="session")
def sim_episode(sim_cache: Path):
    """Run one episode in-process: ``sim_episode(object_id, index=0, action=None, params=None,
    action_type=None)``."""
    import numpy as np

    from affordlake.sim_logger.collision import collision_model
    from affordlake.sim_logger.episode import SimParams, run_episode
    from affordlake.sim_logger.objects import default_catalog
    from affordlake.sim_logger.scene import connect

    client = connect("tiny")
    specs = {s.object_id: s for s in default_catalog()}

    def run(object_id, index=0, seed=0, action=None, params=None, renderer=None, action_type=None):
        spec = specs[object_id]
        model = collision_model(spec, sim_cache)
        params = params or SimParams(video=renderer is not None)
        act = None if action is None else np.asarray(action, float)
        return run_episode(client, spec, model, seed, index, params, renderer, act, action_type)

    run.client = client
    yield run
    import pybullet

    pybullet.disconnect(client)


# Raw ids a labelled_lake's responses were given: a release must never hold them.
RAW_WORKER_IDS = ("A1RAWWORKERX77", "A2RAWWORKERY88")


@pytest.fixture(scope="session")
def labelled_lake(sim_lake: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """sim_lake ingested and labelled: 40 simulated answers, plus 3 csv answers from raw
    worker ids (one refused, so rejected_responses holds a raw id), a survey SQLite and a
    cache file. Built once per run under a lock, like sim_lake; tests must copy it to change it.
    """
    import csv

    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.ingest.responses import ingest_responses
    from affordlake.survey.crowd import simulate_crowd

    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
    lake = shared / "labelled_lake"
    done = shared / "labelled_lake.done"
    with open(shared / "labelled_lake.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            if not done.exists():
                import shutil

                shutil.rmtree(lake, ignore_errors=True)
                shutil.copytree(sim_lake, lake)
                ingest_episodes(lake)
                simulate_crowd(lake, responses=40, seed=0)
                answers = shared / "raw_answers.csv"
                with open(answers, "w", newline="") as f:
                    w = csv.writer(f)
                    w.writerow(
                        ["episode_id", "participant_id", "source", "valid_labels",
                         "canonical_label", "freeform", "robot_familiarity", "sex",
                         "english_first", "submitted_at"]
                    )  # fmt: skip
                    w.writerow(["025_mug-s0-0000", RAW_WORKER_IDS[0], "web", "touch;push",
                                "push", "pushed", "never", "female", "true",
                                "2026-01-02T03:04:05Z"])  # fmt: skip
                    w.writerow(["025_mug-s0-0001", RAW_WORKER_IDS[1], "web", "nothing",
                                "nothing", "", "lt10", "male", "false",
                                "2026-01-02T03:05:05Z"])  # fmt: skip
                    w.writerow(["025_mug-s0-0001", RAW_WORKER_IDS[1], "web", "flyaway",
                                "flyaway", "", "lt10", "male", "false",
                                "2026-01-02T03:06:05Z"])  # fmt: skip
                ingest_responses(lake, answers, allow_rejects=True)
                (lake / "survey").mkdir(exist_ok=True)
                (lake / "survey" / "answers.sqlite").write_bytes(
                    b"SQLite format 3\x00" + RAW_WORKER_IDS[0].encode()
                )
                (lake / "cache").mkdir(exist_ok=True)
                (lake / "cache" / "note.txt").write_text("CACHEMARKER " + RAW_WORKER_IDS[1])
                done.write_text("ok")
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
    return lake
