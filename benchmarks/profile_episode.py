"""Where a physics-only episode's time goes, per action primitive: shares of cProfile time.

The MCAP write is split per message type: /tf (every frame's pose per sample),
the two joint-state topics, the contact clouds (each encoded for the whole
episode at once), then the MCAP records (mcap_chunks.py: messages into chunks,
indexes), the zstd chunks, and the file's fsync and rename. Contacts are split
into PyBullet's per-step query and their conversion to arrays at the end.

The counterpart of bench_sim.py's ratios: the raw loop does only stepping and
IK, so the shares of the other parts (the MCAP write, pose logging, the
re-draws and their reach checks) are what an episode adds to it.

With ``--video`` the episodes render and encode: the render, the YUV conversion and
the two x264 encodes are their own parts.

    .venv/bin/python benchmarks/profile_episode.py [--episodes 4] [--types line,sweep] [--video]
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import shutil
import tempfile
from pathlib import Path

from affordlake.schemas.action_types import ACTION_TYPES
from affordlake.sim_logger.batch import Task, _Worker
from affordlake.sim_logger.collision import collision_model
from affordlake.sim_logger.episode import SimParams
from affordlake.sim_logger.objects import default_catalog, select

OBJECT = "002_master_chef_can"  # bench_sim.py's
PARTS = {  # (file suffix, function) -> what it is
    ("batch.py", "run"): "whole episode",
    ("", "<built-in method pybullet.stepSimulation>"): "stepSimulation",
    ("", "<built-in method pybullet.calculateInverseKinematics>"): "IK",
    ("mcap_writer.py", "write_episode_mcap"): "MCAP write",
    # the MCAP write per message type (issue 30: encoded in bulk, bulk_encode.py)
    ("bulk_encode.py", "frame_transforms"): "  /tf encode",
    ("bulk_encode.py", "joint_states"): "  joints encode",
    ("mcap_writer.py", "_contact_events"): "  contacts encode",
    ("mcap_writer.py", "_write_blocks"): "  MCAP records",
    ("mcap_chunks.py", "_close_chunk"): "  zstd chunks",
    ("atomic.py", "atomic_open"): "  file (fsync, rename)",
    ("episode.py", "_log_pose"): "pose logging",
    ("", "<built-in method pybullet.getContactPoints>"): "contact queries",
    ("episode.py", "steps"): "contacts to arrays",
    ("episode.py", "_clear_action"): "draws and reach checks",
    ("scene.py", "build"): "scene build",
}
VIDEO_PARTS = {
    ("render.py", "render"): "render",
    ("video.py", "rgb_to_yuv420p"): "YUV",
    ("video.py", "write_mp4"): "MP4 encode",
    ("video.py", "encode_annexb"): "Annex-B encode",
}


def shares(action_type: str, episodes: int, tmp: Path, parts: dict, video: bool) -> dict:
    spec = select(default_catalog(), [OBJECT])[0]
    model = collision_model(spec, tmp / "cache")
    params = SimParams(video=video, action_types=(action_type,))
    worker = _Worker(tmp / f"lake_{action_type}", [spec], {OBJECT: model}, params)
    worker.run(Task(OBJECT, 0, 0))  # warm: imports, the first world
    profile = cProfile.Profile()
    profile.enable()
    for index in range(1, episodes + 1):
        worker.run(Task(OBJECT, 0, index))
    profile.disable()
    worker.close()
    stats = pstats.Stats(profile).stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    cumulative = {}
    for (file, _, name), (_, _, _, ct, _) in stats.items():
        for (suffix, function), part in parts.items():
            if name == function and file.endswith(suffix):
                cumulative[part] = cumulative.get(part, 0.0) + ct
    total = cumulative["whole episode"]
    return {part: cumulative.get(part, 0.0) / total for part in parts.values()} | {
        "seconds per episode": total / episodes
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=4)
    ap.add_argument("--types", default=",".join(ACTION_TYPES))
    ap.add_argument("--video", action="store_true", help="render and encode the episodes too")
    a = ap.parse_args()
    parts = PARTS | (VIDEO_PARTS if a.video else {})
    tmp = Path(tempfile.mkdtemp(prefix="profile_episode_"))
    try:
        rows = {t: shares(t, a.episodes, tmp, parts, a.video) for t in a.types.split(",")}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    names = [p for p in parts.values() if p != "whole episode"]
    print(f"{'type':8s} {'s/episode':>9s} " + " ".join(f"{n:>22s}" for n in names))
    for t, row in rows.items():
        cells = " ".join(f"{100 * row[n]:21.1f}%" for n in names)
        print(f"{t:8s} {row['seconds per episode']:9.3f} {cells}")
    kind = "video" if a.video else "physics-only"
    print(f"(cProfile, {a.episodes} {kind} episodes of {OBJECT} per type after one warm-up;"
          " shares of the whole episode, nested parts counted in their parents too)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
