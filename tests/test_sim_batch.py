"""Batches: resume, a killed run, failing episodes, the CLI's one-line errors."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from affordlake.lake import Lake
from affordlake.schemas.primitives import ActionSpace
from affordlake.sim_logger.batch import simulate
from affordlake.sim_logger.episode import SimParams
from affordlake.sim_logger.reader import read_metadata

AFFORDLAKE = [sys.executable, "-m", "affordlake.cli"]


def _files(lake: Path) -> list[Path]:
    return sorted(p for p in lake.rglob("*") if p.is_file() and "cache" not in p.parts)


@pytest.mark.slow
def test_rerun_skips_finished(tmp_path):
    lake = tmp_path / "lake"
    first = simulate(
        lake, objects=["055_baseball"], episodes_per_object=2, video=False, progress=False
    )
    assert first.finished == ["055_baseball-s0-0000", "055_baseball-s0-0001"]
    stamps = {p: p.stat().st_mtime_ns for p in _files(lake)}
    again = simulate(
        lake, objects=["055_baseball"], episodes_per_object=3, video=False, progress=False
    )
    assert again.skipped == first.finished
    assert again.finished == ["055_baseball-s0-0002"]
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())


@pytest.mark.slow
def test_video_wanted_redoes_no_video_episode(tmp_path):
    lake = tmp_path / "lake"
    simulate(lake, objects=["055_baseball"], episodes_per_object=1, video=False, progress=False)
    redo = simulate(lake, objects=["055_baseball"], episodes_per_object=1, progress=False)
    assert redo.finished == ["055_baseball-s0-0000"]
    meta = read_metadata(Lake(lake).episode_mcap("055_baseball", "055_baseball-s0-0000"))
    assert meta["video"] and (lake / meta["video"]).is_file()


@pytest.mark.slow
def test_killed_run_resumes_without_duplicate_or_partial_file(tmp_path):
    lake = tmp_path / "lake"
    cmd = AFFORDLAKE + [
        "simulate",
        "--lake",
        str(lake),
        "--objects",
        "005_tomato_soup_can",
        "--episodes-per-object",
        "6",
        "--workers",
        "2",
        "--no-progress",
    ]
    proc = subprocess.Popen(
        cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True
    )
    episodes = Lake(lake).episodes_dir / "005_tomato_soup_can"
    deadline = time.monotonic() + 120
    while not list(episodes.glob("*.mcap")) and proc.poll() is None:
        assert time.monotonic() < deadline, "no episode finished in time"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its workers, mid-batch
    proc.wait()
    done_before = sorted(p.name for p in episodes.glob("*.mcap"))
    assert 1 <= len(done_before) < 6
    for mcap in episodes.glob("*.mcap"):
        read_metadata(mcap)  # every file under a final name is whole
    resumed = simulate(
        lake, objects=["005_tomato_soup_can"], episodes_per_object=6, workers=2, progress=False
    )
    assert sorted(f"{e}.mcap" for e in resumed.skipped) == done_before
    assert len(resumed.skipped) + len(resumed.finished) == 6 and not resumed.failed
    names = [p.name for p in _files(lake)]
    assert not [n for n in names if n.endswith(".tmp")]
    assert sorted(n for n in names if n.endswith(".mcap")) == [
        f"005_tomato_soup_can-s0-{i:04d}.mcap" for i in range(6)
    ]
    assert len([n for n in names if n.endswith(".mp4")]) == 6


@pytest.mark.slow
def test_failing_episode_is_reported_and_batch_goes_on(tmp_path):
    # A start cube 1.4 m long reaches behind the robot's base: those starts are unreachable.
    # pointing down (pointing forward, the arm reaches round to every start of these 6)
    wide = SimParams(action_space=ActionSpace(start_size=(1.4, 0.2, 0.2))).for_tool("down")
    result = simulate(
        tmp_path / "lake",
        objects=["004_sugar_box"],
        episodes_per_object=6,
        video=False,
        progress=False,
        params=wide,
    )
    assert result.failed and result.finished
    for eid, reason in result.failed:
        assert eid.startswith("004_sugar_box-s0-")
        assert reason.startswith("IK failure")
        assert not Lake(tmp_path / "lake").episode_mcap("004_sugar_box", eid).exists()
    assert len(result.failed) + len(result.finished) == 6


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(AFFORDLAKE + list(args), capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_cli_unknown_object_is_one_line(tmp_path):
    out = _cli("simulate", "--lake", str(tmp_path), "--objects", "025_mug,999_teapot")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "999_teapot" in lines[0]


@pytest.mark.slow
def test_cli_missing_ycb_dir_is_one_line(tmp_path):
    out = _cli("simulate", "--lake", str(tmp_path), "--ycb-dir", str(tmp_path / "no-such"))
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "no-such" in lines[0]


@pytest.mark.slow
def test_cli_simulates_with_ycb_dir(tmp_path, ycb_sample):
    out = _cli(
        "simulate",
        "--lake",
        str(tmp_path / "lake"),
        "--objects",
        "006_mustard_bottle",
        "--episodes-per-object",
        "1",
        "--no-video",
        "--ycb-dir",
        str(ycb_sample),
    )
    assert out.returncode == 0, out.stderr
    assert "1 episodes simulated" in out.stdout
    meta = read_metadata(
        Lake(tmp_path / "lake").episode_mcap("006_mustard_bottle", "006_mustard_bottle-s0-0000")
    )
    assert '"mesh_source": "ycb"' in meta["object"]


def test_commands_module_imports_nothing_heavy():
    code = (
        "import sys, affordlake.sim_logger.commands; "
        "print([m for m in ('pybullet', 'av', 'mcap', 'trimesh', 'numpy') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_cli_unreachable_ray_address_is_one_line(tmp_path):
    pytest.importorskip("ray", reason="Ray is not installed (pip install 'affordlake[ray]')")
    address = f"127.0.0.1:{_free_port()}"  # nothing listens there
    start = time.monotonic()
    out = _cli(
        "simulate", "--lake", str(tmp_path / "lake"), "--objects", "055_baseball",
        "--no-video", "--executor", "ray", "--ray-address", address,
    )  # fmt: skip
    assert time.monotonic() - start < 60
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and address in lines[0] and "no Ray cluster reachable" in lines[0]
    assert not (tmp_path / "lake" / "episodes").exists()


@pytest.mark.slow
def test_cli_ray_not_installed_is_one_line(tmp_path):
    # an interpreter in which `import ray` fails, as where the extra is missing
    code = (
        "import sys; sys.modules['ray'] = None; from affordlake.cli import main; "
        "sys.exit(main(sys.argv[1:]))"
    )
    args = ["simulate", "--lake", str(tmp_path / "lake"), "--no-video", "--executor", "ray"]
    out = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "pip install 'affordlake[ray]'" in lines[0]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("flags", "named"),
    [
        (["--direct"], "--direct"),
        (["--ray-address", "auto"], "--ray-address"),
        (["--executor", "ray", "--workers", "2"], "--workers"),
        (["--executor", "dask"], "--executor"),
    ],
)
def test_cli_executor_options_that_do_not_fit_are_one_line(tmp_path, flags, named):
    out = _cli("simulate", "--lake", str(tmp_path / "lake"), "--no-video", *flags)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert named in lines[-1]
    assert not (tmp_path / "lake").exists()
