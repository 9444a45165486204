"""Cost of logging the arm's 11 link frames (schema_version 2), as ratios in one process.

1. physics-only episode (simulate + write MCAP) vs the same episode with the
   link poses neither read nor written                             target <= 1.05
2. MCAP write with link frames vs without                          (reported)

Pairs alternate (with, without) on the same episode so machine load hits both.

usage: python benchmarks/bench_arm_links.py [--episodes N]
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
    tmp = Path(tempfile.mkdtemp(prefix="bench_links_"))
    spec = select(default_catalog(), [OBJECT])[0]
    model = collision_model(spec, tmp / "cache")
    params = SimParams(video=False)
    client = connect("tiny")
    real = robot_mod.Robot.link_poses
    empty = np.zeros((0, 7))

    def episode(index: int, links: bool) -> tuple[float, float]:
        robot_mod.Robot.link_poses = real if links else (lambda self: empty)
        t0 = time.perf_counter()
        rec = run_episode(client, spec, model, 0, index, params)
        if not links:
            rec.link_poses = None
        t1 = time.perf_counter()
        meta = episode_metadata(rec, spec.metadata(), "", {})
        write_episode_mcap(tmp / f"{links}.mcap", rec, [], meta)
        t2 = time.perf_counter()
        return t2 - t0, t2 - t1

    ratios, write_ratios = [], []
    for index in range(a.episodes):
        with_links, without = episode(index, True), episode(index, False)
        ratios.append(with_links[0] / without[0])
        write_ratios.append(with_links[1] / without[1])
    robot_mod.Robot.link_poses = real
    print(f"{'measure':52s} {'ratio':>7s}  target")
    print(f"{'episode + MCAP, arm links / no arm links':52s} {np.median(ratios):7.3f}  <= 1.05")
    print(f"{'MCAP write, arm links / no arm links':52s} {np.median(write_ratios):7.3f}")
    print(f"({a.episodes} paired physics-only episodes of {OBJECT}; medians of per-pair ratios)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
