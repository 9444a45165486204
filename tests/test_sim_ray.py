"""The Ray executor on a local Ray of 2 CPUs: same bytes as local, killed workers, killed driver.

One Ray session serves the whole module (starting one costs ~5-10 s) and the
module runs in one xdist worker (``xdist_group``). The session starts after
the shared ``sim_lake`` exists: the local pool forks, and a process should
not fork once Ray's threads run in it.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip(
    "ray", reason="Ray is not installed (the optional extra: pip install 'affordlake[ray]')"
)

from affordlake.lake import Lake  # noqa: E402
from affordlake.sim_logger.batch import BatchResult, simulate  # noqa: E402
from affordlake.sim_logger.ray_executor import RayExecutor, run_episode_task  # noqa: E402

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("ray")]

AFFORDLAKE = [sys.executable, "-m", "affordlake.cli"]
PHYSICS_OBJECT = "002_master_chef_can"
PHYSICS_EPISODES = 6
TASK_TITLE = "ray::timed_task"  # the process title Ray gives a worker running a task


def _digests(lake: Path) -> dict[str, str]:
    """sha256 of every MCAP and MP4, by lake-relative path."""
    out = {}
    for folder in ("episodes", "videos"):
        for path in sorted((lake / folder).rglob("*")):
            if path.is_file():
                out[path.relative_to(lake).as_posix()] = hashlib.sha256(
                    path.read_bytes()
                ).hexdigest()
    return out


def _subset(digests: dict[str, str], objects: list[str]) -> dict[str, str]:
    return {k: v for k, v in digests.items() if k.split("/")[1] in objects}


@pytest.fixture(scope="module")
def ray_cluster(sim_lake):
    """A local Ray of 2 CPUs for this module; yields its GCS address."""
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        logging_level="ERROR",
        _node_ip_address="127.0.0.1",
    )
    try:
        yield ray.get_runtime_context().gcs_address
    finally:
        ray.shutdown()


@pytest.fixture(scope="module")
def physics_reference(tmp_path_factory) -> dict[str, str]:
    """The physics-only episodes simulated by the local executor (one process)."""
    lake = tmp_path_factory.mktemp("physics_reference")
    result = simulate(
        lake,
        objects=[PHYSICS_OBJECT],
        episodes_per_object=PHYSICS_EPISODES,
        video=False,
        progress=False,
    )
    assert len(result.finished) == PHYSICS_EPISODES
    return _digests(lake)


def _physics(lake: Path, executor: RayExecutor) -> BatchResult:
    return simulate(
        lake,
        objects=[PHYSICS_OBJECT],
        episodes_per_object=PHYSICS_EPISODES,
        video=False,
        progress=False,
        executor=executor,
    )


def test_same_bytes_as_local_executor(tmp_path, sim_lake, ray_cluster):
    """MCAP and MP4 bytes equal the local pool's (sim_lake), driver-written and --direct."""
    objects = ["055_baseball", "025_mug"]
    result = simulate(
        tmp_path / "lake", objects=objects, episodes_per_object=2, progress=False,
        executor=RayExecutor(max_in_flight=3),
    )  # fmt: skip
    assert result.finished == [f"{o}-s0-{i:04d}" for o in objects for i in range(2)]
    got = _digests(tmp_path / "lake")
    assert len(got) == 8  # 4 MCAPs + 4 MP4s
    assert got == _subset(_digests(sim_lake), objects)

    direct = simulate(
        tmp_path / "direct", objects=["005_tomato_soup_can"], episodes_per_object=2, progress=False,
        executor=RayExecutor(direct=True),
    )  # fmt: skip
    assert len(direct.finished) == 2 and not direct.failed
    assert _digests(tmp_path / "direct") == _subset(_digests(sim_lake), ["005_tomato_soup_can"])


def _task_processes() -> list[int]:
    """PIDs of Ray worker processes running an episode task now."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes()
        except OSError:
            continue
        if cmdline.startswith(TASK_TITLE.encode()):
            pids.append(int(entry.name))
    return pids


def test_killed_worker_is_retried_and_every_episode_lands_once(
    tmp_path, ray_cluster, physics_reference
):
    lake = tmp_path / "lake"
    box: dict[str, object] = {}

    def drive() -> None:
        try:
            box["result"] = _physics(lake, RayExecutor())
        except BaseException as exc:
            box["error"] = exc

    driver = threading.Thread(target=drive)
    driver.start()
    episodes = Lake(lake).episodes_dir / PHYSICS_OBJECT
    deadline = time.monotonic() + 120
    killed = None
    # once one episode is written the workers are warm: a kill now lands mid-episode
    while killed is None and driver.is_alive():
        assert time.monotonic() < deadline, "no episode task seen in time"
        running = _task_processes() if list(episodes.glob("*.mcap")) else []
        if running:
            killed = running[0]
            os.kill(killed, signal.SIGKILL)
        time.sleep(0.02)
    driver.join(180)
    assert not driver.is_alive(), "the Ray batch did not finish"
    assert killed is not None, "the batch finished before a worker could be killed"
    assert "error" not in box, box.get("error")
    result = box["result"]
    assert not result.failed  # the killed episode was retried, not lost
    assert result.finished == [f"{PHYSICS_OBJECT}-s0-{i:04d}" for i in range(PHYSICS_EPISODES)]
    assert _digests(lake) == physics_reference  # each once, whole, the same bytes
    assert not [p for p in lake.rglob("*.tmp")]


def test_killed_driver_resumes(tmp_path, ray_cluster, physics_reference):
    lake = tmp_path / "lake"
    cmd = AFFORDLAKE + [
        "simulate", "--lake", str(lake), "--objects", PHYSICS_OBJECT,
        "--episodes-per-object", str(PHYSICS_EPISODES), "--no-video", "--no-progress",
        "--executor", "ray", "--ray-address", ray_cluster, "--max-in-flight", "2",
    ]  # fmt: skip
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True
    )
    episodes = Lake(lake).episodes_dir / PHYSICS_OBJECT
    deadline = time.monotonic() + 120
    while not list(episodes.glob("*.mcap")) and proc.poll() is None:
        assert time.monotonic() < deadline, "no episode finished in time"
        time.sleep(0.02)
    assert proc.poll() is None, proc.stderr.read().decode()
    os.killpg(proc.pid, signal.SIGKILL)  # the driver, mid-batch
    proc.wait()
    done_before = sorted(p.name for p in episodes.glob("*.mcap"))
    assert 1 <= len(done_before) < PHYSICS_EPISODES

    resumed = _physics(lake, RayExecutor())
    assert sorted(f"{e}.mcap" for e in resumed.skipped) == done_before
    assert len(resumed.skipped) + len(resumed.finished) == PHYSICS_EPISODES
    assert not resumed.failed
    assert _digests(lake) == physics_reference
    assert not [p for p in lake.rglob("*.tmp")]


def _dies_on_index_1(token: str, job_box: list, task):
    """The real task, except that episode 1 kills its worker process every time."""
    if task.index == 1:
        os._exit(3)
    return run_episode_task(token, job_box, task)


def _hangs_on_index_0(token: str, job_box: list, task):
    if task.index == 0:
        time.sleep(120)
    return run_episode_task(token, job_box, task)


@pytest.fixture
def by_value():
    """Ship this module's task wrappers to Ray's workers by value (they cannot import tests/)."""
    from ray import cloudpickle  # the copy Ray pickles tasks with

    module = sys.modules[__name__]
    cloudpickle.register_pickle_by_value(module)
    yield
    cloudpickle.unregister_pickle_by_value(module)


def test_episode_that_kills_every_try_is_a_failed_episode(tmp_path, ray_cluster, by_value):
    start = time.monotonic()
    result = simulate(
        tmp_path / "lake", objects=[PHYSICS_OBJECT], episodes_per_object=3, video=False,
        progress=False, executor=RayExecutor(episode_task=_dies_on_index_1),
    )  # fmt: skip
    assert result.finished == [f"{PHYSICS_OBJECT}-s0-0000", f"{PHYSICS_OBJECT}-s0-0002"]
    [(eid, reason)] = result.failed
    assert eid == f"{PHYSICS_OBJECT}-s0-0001"
    assert reason == "its worker process died on every try (1 + 3 retries)"
    assert not Lake(tmp_path / "lake").episode_mcap(PHYSICS_OBJECT, eid).exists()
    assert time.monotonic() - start < 120


def test_episode_past_the_timeout_is_cancelled_and_failed(tmp_path, ray_cluster, by_value):
    """The timeout counts from the task's own start (its TaskClock report), not its submission.

    Counted from submission (as before), a cold Ray worker's start on loaded
    cores was part of the other episode's time too: past the timeout neither
    had a result, and both were cancelled. Now only running time counts.
    """
    start = time.monotonic()
    result = simulate(
        tmp_path / "lake", objects=[PHYSICS_OBJECT], episodes_per_object=2, video=False,
        progress=False, executor=RayExecutor(episode_task=_hangs_on_index_0, task_timeout_s=20),
    )  # fmt: skip
    assert result.finished == [f"{PHYSICS_OBJECT}-s0-0001"]
    assert result.failed == [
        (f"{PHYSICS_OBJECT}-s0-0000", "no result within 20 s (task cancelled)")
    ]
    elapsed = time.monotonic() - start
    assert 20 < elapsed < 100  # ran its 20 s, not the 120 s the hanging task sleeps


def test_failed_episodes_and_progress_bar_fed_by_ray_tasks(tmp_path, ray_cluster, capsys):
    from affordlake.schemas.primitives import ActionSpace
    from affordlake.sim_logger.episode import SimParams

    # a start cube reaching behind the robot's base: some starts are unreachable (IK failure)
    # pointing down (pointing forward, the arm reaches round to every start of these 6)
    wide = SimParams(action_space=ActionSpace(start_size=(1.4, 0.2, 0.2))).for_tool("down")
    result = simulate(
        tmp_path / "lake", objects=["004_sugar_box"], episodes_per_object=6, video=False,
        progress=True, params=wide, executor=RayExecutor(),
    )  # fmt: skip
    assert result.failed and result.finished
    assert len(result.failed) + len(result.finished) == 6
    assert all(reason.startswith("IK failure") for _, reason in result.failed)
    out = capsys.readouterr().err  # the bar is on stderr: stdout keeps the summary
    assert "6/6" in out and "episodes/s" in out
    assert f"{len(result.failed)} failed" in out
    for eid, _ in result.failed:
        assert f"episode {eid} failed: IK failure" in out
