"""Speed of the simulated episodes, as ratios against baselines run in the same invocation.

1. physics-only episode vs a raw PyBullet loop of the same scene, action and
   step count (resetSimulation + load, the arm put at the start, IK + motor
   command + step each step; each raw run replays the yaw, action and tool
   orientation our episode ran)                                     target <= 1.1x
2. episode with video vs that raw loop plus raw getCameraImage for the same
   frame count                                                     target <= 1.0x
3. --workers 2 vs --workers 1, episodes/s (physics only)           target >= 1.7x
4. per action primitive (line, poke, sweep, grasp), physics-only episode vs
   a raw PyBullet loop of the same motion (the primitive's per-step targets
   and fingers from schemas/primitives.py's Primitive.plan, the episode's tool
   orientation, the arm put at the start, then IK + motor command + step)
                                                                   target <= 1.15x

usage: python benchmarks/bench_sim.py [--episodes N] [--primitives-only]
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from affordlake.lake import Lake
from affordlake.schemas.action_types import ACTION_TYPES, GRASP, action_of
from affordlake.schemas.primitives import primitive
from affordlake.schemas.tool_orientation import TOOL_QUATS
from affordlake.sim_logger.actions import frame_origin
from affordlake.sim_logger.batch import Task, _Worker, simulate
from affordlake.sim_logger.collision import collision_model
from affordlake.sim_logger.episode import SimParams, reach_error
from affordlake.sim_logger.objects import default_catalog, select
from affordlake.sim_logger.reader import read_metadata
from affordlake.sim_logger.scene import build

OBJECT = "002_master_chef_can"


def raw_loop(client, spec, model, params: SimParams, frames: bool, yaw: float, meta) -> None:
    """The same scene, motion and steps with nothing but PyBullet calls (no logging, no files).

    The motion is the episode's primitive (``meta``'s type and parameters):
    its per-step targets and fingers from ``schemas/primitives.py's Primitive.plan``
    (a line's: start + (end - start) * k / n), with the tool pointing as the
    episode's did (``params.tool_orientation``; a grasp's own turn).
    """
    import pybullet as p

    yaw_q = np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])
    scene = build(client, spec, model, yaw_q, visual=frames)
    robot = scene.robot
    centroid = np.asarray(
        p.getBasePositionAndOrientation(scene.object_body, physicsClientId=client)[0]
    )
    action_type, values = action_of(meta)
    origin = frame_origin(params.action_frame, centroid)
    path = primitive(action_type).plan(values, origin, params.timestep, params.primitives)
    if action_type != GRASP:  # the tool orientation the episode ran (a grasp turns its own)
        path = replace(path, quat=TOOL_QUATS[params.tool_orientation])
    view, proj = params.camera.view_matrix(), params.camera.projection_matrix()
    motion, total = path.steps, path.steps + params.steps(params.settle_s)
    frame_every = int(round(1.0 / (params.fps * params.timestep)))
    # the arm stands at the start, as an episode leaves it after its reach checks: from
    # the parked arm it would still be swinging in when the motion starts, and miss the
    # object the episode's motion pushes (a cheaper, different motion)
    reach_error(robot, path.start, path.quat)
    robot.command(robot.ik(path.start, path.quat), float(path.fingers[0]))
    for _ in range(params.steps(params.pre_settle_s)):
        p.stepSimulation(physicsClientId=client)
    for k in range(total + 1):
        if frames and k % frame_every == 0:
            p.getCameraImage(
                params.camera.width,
                params.camera.height,
                view,
                proj,
                renderer=p.ER_TINY_RENDERER,
                shadow=0,
                flags=p.ER_NO_SEGMENTATION_MASK,
                physicsClientId=client,
            )
        if k == total:
            break
        if k < motion:
            robot.command(robot.ik(path.targets[k + 1], path.quat), float(path.fingers[k + 1]))
        p.stepSimulation(physicsClientId=client)


def paired(worker: _Worker, spec, model, params: SimParams, indices, frames: bool):
    """Median seconds of ours and of the raw loop, and the median of the per-episode ratios.

    Each raw run replays the yaw and action of the episode just timed, right
    after it: a pair sees the same machine load, so the ratio of each pair is
    steadier on a shared machine than the ratio of two medians.
    """
    ours, raw = [], []
    for index in indices:
        task = Task(OBJECT, 0, index)
        t = time.perf_counter()
        outcome = worker.run(task)
        ours.append(time.perf_counter() - t)
        if outcome.status != "finished":
            raise RuntimeError(f"{task.episode_id}: {outcome.reason}")
        meta = read_metadata(worker.lake.episode_mcap(OBJECT, task.episode_id))
        t = time.perf_counter()
        raw_loop(worker.client, spec, model, params, frames, float(meta["yaw0"]), meta)
        raw.append(time.perf_counter() - t)
    ratio = float(np.median(np.array(ours) / np.array(raw)))
    return float(np.median(ours)), float(np.median(raw)), ratio


def _paper_rows(tmp: Path, spec, model, models, episodes: int, reps: int) -> list:
    """Rows 1-3: the paper's lines against raw loops, and two workers against one."""
    rows = []
    # 1. physics only
    params = SimParams(video=False)
    worker = _Worker(tmp / "lake1", [spec], models, params)
    ours, raw, ratio = paired(worker, spec, model, params, range(episodes), frames=False)
    rows.append(("physics-only episode / raw PyBullet loop", ours, raw, ratio, "<= 1.1"))

    # 2. with video
    vparams = SimParams(video=True)
    vworker = _Worker(tmp / "lake2", [spec], models, vparams)
    ours_v, raw_v, ratio_v = paired(vworker, spec, model, vparams, range(reps), frames=True)
    rows.append(("video episode / raw loop + getCameraImage", ours_v, raw_v, ratio_v, "<= 1.0"))

    # 3. workers
    n = 4 * episodes

    def batch(workers: int) -> float:
        lake = tmp / f"lake_w{workers}"
        t = time.perf_counter()
        simulate(
            lake,
            objects=[OBJECT],
            episodes_per_object=n,
            workers=workers,
            video=False,
            progress=False,
        )
        dt = time.perf_counter() - t
        shutil.rmtree(Lake(lake).episodes_dir)
        return n / dt

    simulate(tmp / "warm", objects=[OBJECT], episodes_per_object=1, video=False, progress=False)
    shutil.copytree(tmp / "warm" / "cache", tmp / "lake_w1" / "cache")
    shutil.copytree(tmp / "warm" / "cache", tmp / "lake_w2" / "cache")
    # alternate, best of two rounds each: a burst of load on a shared
    # machine then spoils one round, not the comparison
    rounds = [(batch(1), batch(2)) for _ in range(2)]
    w1, w2 = max(r[0] for r in rounds), max(r[1] for r in rounds)
    rows.append(("episodes/s, --workers 2 / --workers 1", w2, w1, w2 / w1, ">= 1.7"))

    return rows


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6, help="episodes per timing")
    ap.add_argument("--primitives-only", action="store_true", help="only the rows per primitive")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_sim_"))
    try:
        spec = select(default_catalog(), [OBJECT])[0]
        model = collision_model(spec, tmp / "cache")
        models = {OBJECT: model}
        rows = []
        reps = max(2, a.episodes // 2)
        if not a.primitives_only:
            rows += _paper_rows(tmp, spec, model, models, a.episodes, reps)

        # 4. per primitive (a batch of one type: every index is that type)
        for action_type in ACTION_TYPES:
            tparams = SimParams(video=False, action_types=(action_type,))
            tworker = _Worker(tmp / f"lake_{action_type}", [spec], models, tparams)
            ours_t, raw_t, ratio_t = paired(
                tworker, spec, model, tparams, range(a.episodes), frames=False
            )
            name = f"{action_type} episode / raw loop of its motion"
            rows.append((name, ours_t, raw_t, ratio_t, "<= 1.15"))

        print(f"{'measure':44s} {'ours':>9s} {'baseline':>9s} {'ratio':>7s}  target")
        for name, x, y, r, target in rows:
            print(f"{name:44s} {x:9.3f} {y:9.3f} {r:7.2f}  {target}")
        print(
            "(seconds per episode, episodes/s for the workers row; "
            f"{OBJECT}; medians of {a.episodes} physics / {reps} video episodes, ratio ="
            " median of per-episode ratios; workers: best of 2 alternating rounds; a"
            " primitive's episode includes its re-draws and reach checks, the raw loop"
            " replays only the motion that ran)"
        )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
