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


@pytest.fixture(scope="session")
def sim_lake(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """9 objects x 2 episodes, seed 0, TinyRenderer, with video (about 30 s on 2 cores)."""
    from affordlake.sim_logger.batch import simulate

    # Under xdist each worker's basetemp is <run>/popen-gwN: share <run>. Without
    # xdist basetemp is <run> itself (its parent holds every earlier run).
    base = tmp_path_factory.getbasetemp()
    shared = base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base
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
    """A V-HACD cache folder shared by this worker's sim tests."""
    return tmp_path_factory.mktemp("sim_cache")


@pytest.fixture(scope="session")
def sim_episode(sim_cache: Path):
    """Run one episode in-process: ``sim_episode(object_id, index=0, action=None, params=None)``."""
    import numpy as np

    from affordlake.sim_logger.catalog import default_catalog
    from affordlake.sim_logger.collision import collision_model
    from affordlake.sim_logger.episode import SimParams, run_episode
    from affordlake.sim_logger.scene import connect

    client = connect("tiny")
    specs = {s.object_id: s for s in default_catalog()}

    def run(object_id, index=0, seed=0, action=None, params=None, renderer=None):
        spec = specs[object_id]
        model = collision_model(spec, sim_cache)
        params = params or SimParams(video=renderer is not None)
        act = None if action is None else np.asarray(action, float)
        return run_episode(client, spec, model, seed, index, params, renderer, act)

    run.client = client
    yield run
    import pybullet

    pybullet.disconnect(client)
