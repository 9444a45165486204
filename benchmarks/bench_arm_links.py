"""Cost of logging the arm's 11 link frames (schema_version 2), as ratios in one process.

1. physics-only episode (simulate + write MCAP) vs the same episode with the
   link poses neither read nor written                             target <= 1.05
2. MCAP write with link frames vs without                          (reported)

Pairs alternate (with, without) on the same episode so machine load hits both
(benchmarks/_episode_pairs.py).

usage: python benchmarks/bench_arm_links.py [--episodes N]
"""

from __future__ import annotations

import argparse

from _episode_pairs import OBJECT, paired_ratios

from affordlake.sim_logger.robot import EE_LINK


def _tool_only(robot) -> tuple:
    """Robot.frame_states without the links: the tool point's state alone."""
    import pybullet as p

    state = p.getLinkState(
        robot.body, EE_LINK, computeForwardKinematics=True, physicsClientId=robot.client
    )
    return (state,)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6)
    a = ap.parse_args()
    r = paired_ratios("bench_links_", "frame_states", _tool_only, ["link_poses"], a.episodes)
    print(f"{'measure':52s} {'ratio':>7s}  target")
    print(f"{'episode + MCAP, arm links / no arm links':52s} {r['episode']:7.3f}  <= 1.05")
    print(f"{'MCAP write, arm links / no arm links':52s} {r['write']:7.3f}")
    print(f"({a.episodes} paired physics-only episodes of {OBJECT}; medians of per-pair ratios)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
