"""Cost of logging the arm's joint states (schema_version 3), as ratios in one process.

1. physics-only episode (simulate + write MCAP) with the joint states and
   commands vs the same episode as schema_version 2 logged it (no joint
   states read, none written)                                      target <= 1.05
2. MCAP write with the two JointStates topics vs without           (reported)
3. MCAP size with vs without                                       (reported)

Pairs alternate (with, without) on the same episode so machine load hits both;
the per-pair ratios' median is reported.

usage: python benchmarks/bench_joint_states.py [--episodes N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from affordlake.sim_logger import robot as robot_mod
from affordlake.sim_logger.catalog import default_catalog, select
from affordlake.sim_logger.collision import collision_model
from affordlake.sim_logger.episode import SimParams, run_episode
from affordlake.sim_logger.mcap_writer import episode_metadata, write_episode_mcap
from affordlake.sim_logger.scene import connect

OBJECT = "002_master_chef_can"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6)
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench_joints_"))
    spec = select(default_catalog(), [OBJECT])[0]
    model = collision_model(spec, tmp / "cache")
    params = SimParams(video=False)
    client = connect("tiny")
    real = robot_mod.Robot.joint_states

    def episode(index: int, joints: bool) -> tuple[float, float, int]:
        robot_mod.Robot.joint_states = real if joints else (lambda self: ([], []))
        t0 = time.perf_counter()
        rec = run_episode(client, spec, model, 0, index, params)
        if not joints:
            rec.joint_positions = rec.joint_velocities = rec.joint_commands = None
        t1 = time.perf_counter()
        meta = episode_metadata(rec, spec.metadata(), "", {})
        path = tmp / f"{joints}.mcap"
        write_episode_mcap(path, rec, [], meta)
        t2 = time.perf_counter()
        return t2 - t0, t2 - t1, path.stat().st_size

    episode(0, True)  # warm: the URDF's sha256s are computed once per process
    ratios, write_ratios, sizes = [], [], []
    for index in range(a.episodes):
        with_joints, without = episode(index, True), episode(index, False)
        ratios.append(with_joints[0] / without[0])
        write_ratios.append(with_joints[1] / without[1])
        sizes.append(with_joints[2] / without[2])
    robot_mod.Robot.joint_states = real
    print(f"{'measure':52s} {'ratio':>7s}  target")
    print(f"{'episode + MCAP, joint states / schema 2':52s} {np.median(ratios):7.3f}  <= 1.05")
    print(f"{'MCAP write, joint states / schema 2':52s} {np.median(write_ratios):7.3f}")
    print(f"{'MCAP bytes, joint states / schema 2':52s} {np.median(sizes):7.3f}")
    print(f"({a.episodes} paired physics-only episodes of {OBJECT}; medians of per-pair ratios)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
