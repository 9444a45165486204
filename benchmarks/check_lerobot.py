"""Load an ``affordlake export lerobot`` folder with LeRobot itself, reading every frame.

LeRobot depends on torch, which must not enter the project's environment, so
this script installs ``lerobot`` into a separate venv of its own (outside the
checkout; created on first use, reused after) and runs the loader there,
offline (``HF_HUB_OFFLINE=1``). lerobot 0.4.x is the newest line that runs on
Python 3.11 (0.5+ needs 3.12).

usage: python benchmarks/check_lerobot.py EXPORT_DIR [--venv DIR] [--lerobot 0.4.4]
       python benchmarks/check_lerobot.py EXPORT_DIR --install-only
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

DEFAULT_VENV = Path.home() / ".cache" / "affordlake" / "lerobot-venv"

# Runs inside the lerobot venv: every frame of every episode through __getitem__.
LOADER = r"""
import sys, time
import numpy as np
from lerobot.datasets.lerobot_dataset import LeRobotDataset
import lerobot

root = sys.argv[1]
t0 = time.perf_counter()
ds = LeRobotDataset("affordlake/export", root=root, video_backend="pyav")
t1 = time.perf_counter()
print(f"lerobot {lerobot.__version__}: loaded {root} in {t1 - t0:.2f} s")
print(f"codebase_version {ds.meta.info['codebase_version']}, fps {ds.fps},"
      f" episodes {ds.num_episodes}, frames {ds.num_frames}")
print("features:", ", ".join(f"{k} {v['dtype']}{v['shape']}" for k, v in ds.features.items()))
per_episode, last = {}, {}
image_key = "observation.images.camera"
for i in range(len(ds)):
    item = ds[i]
    ep = int(item["episode_index"])
    per_episode[ep] = per_episode.get(ep, 0) + 1
    assert int(item["index"]) == i, (i, item["index"])
    fi = int(item["frame_index"])
    assert abs(float(item["timestamp"]) - fi / ds.fps) < 1e-6, (i, item["timestamp"])
    assert tuple(item[image_key].shape) == (3, *ds.features[image_key]["shape"][:2]), item[image_key].shape
    last[ep] = item
t2 = time.perf_counter()
print(f"read {len(ds)} frames (video decoded, every frame) in {t2 - t1:.2f} s")
for ep in sorted(per_episode):
    item = last[ep]
    print(f"  episode {ep}: {per_episode[ep]} frames, task {item['task']!r},"
          f" state {tuple(item['observation.state'].shape)}, action {tuple(item['action'].shape)},"
          f" image {tuple(item[image_key].shape)} in [{float(item[image_key].min()):.2f},"
          f" {float(item[image_key].max()):.2f}]")
print("ok")
"""


def ensure_venv(venv: Path, version: str) -> Path:
    """The venv's python with lerobot installed; exits naming what failed."""
    python = venv / "bin" / "python"
    probe = [str(python), "-c", "import lerobot"]
    if python.is_file() and subprocess.run(probe, capture_output=True).returncode == 0:
        return python
    venv.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    steps = [
        ["python3", "-m", "venv", str(venv)],
        [str(python), "-m", "pip", "install", "-q", "--upgrade", "pip"],
        [str(python), "-m", "pip", "install", "-q", f"lerobot=={version}"],
    ]
    for cmd in steps:
        print("+", " ".join(cmd), flush=True)
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-15:]
            sys.exit("check_lerobot: install failed: " + " ".join(cmd) + "\n" + "\n".join(tail))
    print(f"installed lerobot=={version} into {venv} in {time.perf_counter() - t0:.0f} s")
    return python


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("export", type=Path, help="an `affordlake export lerobot` folder")
    ap.add_argument("--venv", type=Path, default=DEFAULT_VENV, help=f"default {DEFAULT_VENV}")
    ap.add_argument("--lerobot", default="0.4.4", help="lerobot version to install")
    ap.add_argument("--install-only", action="store_true")
    a = ap.parse_args()
    python = ensure_venv(a.venv, a.lerobot)
    if a.install_only:
        return 0
    with tempfile.TemporaryDirectory(prefix="lerobot_cache_") as cache:
        env = {
            **os.environ,
            "HF_HUB_OFFLINE": "1",
            "HF_DATASETS_OFFLINE": "1",
            "HF_DATASETS_CACHE": cache,
            "HF_HOME": cache,
        }
        return subprocess.run(
            [str(python), "-c", LOADER, str(a.export.resolve())], env=env
        ).returncode


if __name__ == "__main__":
    raise SystemExit(main())
