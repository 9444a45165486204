"""The Ray executor's driver memory: peak RSS at two batch sizes, physics-only episodes.

Each point runs in a fresh process (its own local Ray, ``--cpus`` CPUs) that
simulates N physics-only episodes of the 9 objects through ``RayExecutor``
(driver-written files, the default) and prints its own peak RSS
(``ru_maxrss``) and its RSS just before the batch (Ray joined, nothing
simulated). Back-pressure keeps the driver flat: the target is the larger
point's peak within 1.2x of the smaller's. Exits 1 when it is missed.

The episodes land in ``CACHE/ray-N`` and, when done, are moved into
``CACHE/mcaps`` (bench_scale.py's folder of real MCAPs: the same seed and
layout) unless already there. Time: ~2 episodes/s on 2 CPUs at best here
(1,008 took 985 s on the shared machine), so 10,000 take well over an hour.

    .venv/bin/python benchmarks/bench_ray.py [--points 1000,10000] [--cpus 2] [--cache DIR]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

DEFAULT_CACHE = Path(
    os.environ.get("AFFORDLAKE_BENCH_CACHE", Path.home() / ".cache/affordlake-bench")
)
OBJECTS = 9  # the default catalog


def rss_mb() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def child(episodes: int, cpus: int, lake: Path) -> None:
    """One point: a fresh local Ray, one batch, the driver's memory as JSON on stdout."""
    import ray

    from affordlake.sim_logger.batch import simulate
    from affordlake.sim_logger.ray_executor import RayExecutor

    shutil.rmtree(lake, ignore_errors=True)
    ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    try:
        before = rss_mb()
        start = time.perf_counter()
        result = simulate(
            lake,
            episodes_per_object=math.ceil(episodes / OBJECTS),
            video=False,
            progress=False,
            executor=RayExecutor(),
        )
        seconds = time.perf_counter() - start
    finally:
        ray.shutdown()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        json.dumps(
            {
                "episodes": len(result.finished) + len(result.failed),
                "finished": len(result.finished),
                "failed": len(result.failed),
                "seconds": seconds,
                "rss_before_mb": before,
                "peak_rss_mb": peak,
            }
        )
    )


def keep_mcaps(lake: Path, cache_lake: Path) -> int:
    """Move the point's MCAPs into the shared folder of real MCAPs (those not there yet)."""
    moved = 0
    for path in (lake / "episodes").rglob("*.mcap"):
        target = cache_lake / path.relative_to(lake)
        if not target.exists():
            target.parent.mkdir(parents=True, exist_ok=True)
            os.replace(path, target)
            moved += 1
    return moved


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--points", default="1000,10000", help="batch sizes, comma-separated")
    ap.add_argument("--cpus", type=int, default=2, help="CPUs of the local Ray")
    ap.add_argument("--cache", type=Path, default=DEFAULT_CACHE)
    ap.add_argument("--child", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--lake", type=Path, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child is not None:
        child(a.child, a.cpus, a.lake)
        return 0

    points = [int(p) for p in a.points.split(",")]
    rows = []
    for n in points:
        lake = a.cache / f"ray-{n}"
        cmd = [sys.executable, __file__, "--child", str(n), "--cpus", str(a.cpus)]
        out = subprocess.run([*cmd, "--lake", str(lake)], capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr[-2000:], file=sys.stderr)
            return 1
        row = json.loads(out.stdout.strip().splitlines()[-1])
        row["kept"] = keep_mcaps(lake, a.cache / "mcaps")
        shutil.rmtree(lake, ignore_errors=True)
        rows.append(row)
        print(
            f"{row['episodes']:>6} episodes ({row['failed']} failed) in {row['seconds']:7.1f} s"
            f" = {row['episodes'] / row['seconds']:5.2f}/s;"
            f" driver RSS before the batch {row['rss_before_mb']:6.1f} MB,"
            f" peak {row['peak_rss_mb']:6.1f} MB",
            flush=True,
        )
    if len(rows) < 2:
        return 0
    ratio = rows[-1]["peak_rss_mb"] / rows[0]["peak_rss_mb"]
    ok = ratio <= 1.2
    print(
        f"{'PASS' if ok else 'MISS'}  peak RSS at {rows[-1]['episodes']} / at"
        f" {rows[0]['episodes']} episodes: {ratio:.3f}x (target <= 1.2x;"
        f" local Ray, {a.cpus} CPUs, physics only, files written by the driver)"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
