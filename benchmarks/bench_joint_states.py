"""Cost of logging the arm's joint states (schema_version 3), as ratios in one process.

1. physics-only episode (simulate + write MCAP) with the joint states and
   commands vs the same episode as schema_version 2 logged it (no joint
   states read, none written)                                      target <= 1.05
2. MCAP write with the two JointStates topics vs without           (reported)
3. MCAP size with vs without                                       (reported)

Pairs alternate (with, without) on the same episode so machine load hits both;
the per-pair ratios' median is reported (benchmarks/_episode_pairs.py).

usage: python benchmarks/bench_joint_states.py [--episodes N]
"""

from __future__ import annotations

import argparse

from _episode_pairs import OBJECT, paired_ratios

JOINT_FIELDS = ["joint_positions", "joint_velocities", "joint_commands"]


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--episodes", type=int, default=6)
    a = ap.parse_args()
    r = paired_ratios(
        "bench_joints_", "joint_states", lambda self: ([], []), JOINT_FIELDS, a.episodes
    )
    print(f"{'measure':52s} {'ratio':>7s}  target")
    print(f"{'episode + MCAP, joint states / schema 2':52s} {r['episode']:7.3f}  <= 1.05")
    print(f"{'MCAP write, joint states / schema 2':52s} {r['write']:7.3f}")
    print(f"{'MCAP bytes, joint states / schema 2':52s} {r['bytes']:7.3f}")
    print(f"({a.episodes} paired physics-only episodes of {OBJECT}; medians of per-pair ratios)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
