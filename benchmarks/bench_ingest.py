"""Ingest speed, as ratios against baselines run in the same invocation.

1. ``ingest episodes`` on N episode MCAPs with video (default 2,000) versus
   decoding every message of the same files with the ``mcap`` reader
   (mcap-protobuf decoders). Target: at least 20x faster.
2. ``ingest responses`` of a 1,000,000-row interchange CSV. Target: under a
   minute; also shown against a bare ``pyarrow.csv`` read of the same file.

The episode files are real simulated episodes with video (4 are simulated
first, or taken from ``--from-lake``), each cloned to N/4 files whose
``episode`` Metadata record is rewritten (messages copied as raw bytes, not
decoded). ``--synthetic`` writes look-alike files instead (Foxglove Protobuf
FrameTransforms at 60 Hz, 75 H.264-sized CompressedVideo frames, zstd).

    python benchmarks/bench_ingest.py [--episodes 2000] [--rows 1000000] [--keep DIR]
        [--from-lake LAKE | --synthetic]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from affordlake.lake import Lake

OBJECTS = ["006_mustard_bottle", "002_master_chef_can", "025_mug", "004_sugar_box"]


def _messages(rng: np.random.Generator):
    from foxglove_schemas_protobuf.CompressedVideo_pb2 import CompressedVideo
    from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

    out = []
    for i in range(300):
        ns = int(i * 1e9 / 60)
        msg = FrameTransforms()
        for child in ("object", "ee"):
            tf = msg.transforms.add()
            tf.parent_frame_id, tf.child_frame_id = "world", child
            tf.timestamp.FromNanoseconds(ns)
            tf.translation.x, tf.translation.y, tf.translation.z = rng.normal(size=3)
            tf.rotation.w = 1.0
        out.append((ns, "/tf", msg))
    for i in range(75):
        ns = int(i * 1e9 / 15)
        size = 6000 if i % 15 == 0 else 1100
        msg = CompressedVideo(frame_id="camera", data=rng.bytes(size), format="h264")
        msg.timestamp.FromNanoseconds(ns)
        out.append((ns, "/camera/video", msg))
    out.sort(key=lambda m: m[0])
    return out


def _metadata(object_id: str, episode_id: str, index: int, rng: np.random.Generator) -> dict:
    effect = [*rng.normal(0, 0.02, 3), 0.0, 0.0, 0.0, 1.0]
    return {
        "episode_id": episode_id,
        "object_id": object_id,
        "seed": "0",
        "index": str(index),
        "yaw0": repr(float(rng.uniform(-3, 3))),
        "action": json.dumps([float(x) for x in rng.uniform(-0.15, 0.15, 6)]),
        "effect": json.dumps([float(x) for x in effect]),
        "sim": json.dumps({"timestep": 1 / 240, "duration_s": 4.0, "settle_s": 1.0}),
        "schema_version": "1",
        "software_version": "0.1.0",
        "object": json.dumps(
            {
                "object_id": object_id,
                "name": object_id[4:].replace("_", " "),
                "mass_kg": 0.5,
                "dimensions_m": [0.1, 0.1, 0.2],
                "mesh_source": "procedural",
                "mesh_sha256": "0" * 64,
                "friction_lateral": 1.0,
                "friction_spinning": 0.001,
            }
        ),
        "contacts": json.dumps(
            {
                "any_contact": True,
                "first_contact_s": 2.5,
                "max_normal_force_n": 3.0,
                "contact_steps": 40,
            }
        ),
        "start_pose": json.dumps([0, 0, 0.05, 0, 0, 0, 1]),
        "end_pose": json.dumps([*effect[:2], 0.05, 0, 0, 0, 1]),
        "video": f"videos/{object_id}/{episode_id}.mp4",
    }


def make_episodes(lake: Path, n: int) -> list[Path]:
    from mcap_protobuf.writer import Writer

    rng = np.random.default_rng(0)
    messages = _messages(rng)
    paths = []
    for i in range(n):
        object_id = OBJECTS[i % len(OBJECTS)]
        episode_id = f"{object_id}-s0-{i:04d}"
        path = lake / "episodes" / object_id / f"{episode_id}.mcap"
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as f:
            writer = Writer(f)
            writer._writer.add_metadata("episode", _metadata(object_id, episode_id, i, rng))
            for ns, topic, msg in messages:
                writer.write_message(topic, msg, log_time=ns, publish_time=ns)
            writer.finish()
        paths.append(path)
    return paths


def real_sources(base: Path, from_lake: Path | None) -> list[Path]:
    if from_lake is None:
        from affordlake.sim_logger.batch import simulate

        from_lake = base / "sim"
        simulate(
            from_lake, objects=OBJECTS, episodes_per_object=1, seed=0, video=True, progress=False
        )
    files = Lake(Path(from_lake)).episode_files()
    if not files:
        raise SystemExit(f"{from_lake}: no episode MCAPs")
    return files


def clone_episodes(lake: Path, sources: list[Path], n: int) -> list[Path]:
    """``n`` files: copies of ``sources`` (round robin) with a rewritten episode record."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    loaded = []
    for src in sources:
        with open(src, "rb") as f:
            reader = make_reader(f)
            meta = next(dict(m.metadata) for m in reader.iter_metadata() if m.name == "episode")
            summary = reader.get_summary()
            messages = [
                (c.id, m.log_time, m.data, m.publish_time) for _, c, m in reader.iter_messages()
            ]
        loaded.append((meta, summary, messages))
    paths = []
    for i in range(n):
        meta, summary, messages = loaded[i % len(loaded)]
        episode_id = f"{meta['object_id']}-s9-{i:04d}"
        path = lake / "episodes" / meta["object_id"] / f"{episode_id}.mcap"
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "wb") as f:
            w = Writer(f)
            w.start()
            schemas = {
                sid: w.register_schema(s.name, s.encoding, s.data)
                for sid, s in summary.schemas.items()
            }
            channels = {
                cid: w.register_channel(c.topic, c.message_encoding, schemas.get(c.schema_id, 0))
                for cid, c in summary.channels.items()
            }
            w.add_metadata(
                "episode", meta | {"episode_id": episode_id, "index": str(i), "seed": "9"}
            )
            for cid, log_time, data, publish_time in messages:
                w.add_message(channels[cid], log_time, data, publish_time)
            w.finish()
        paths.append(path)
    return paths


def decode_everything(paths: list[Path]) -> int:
    from mcap.reader import make_reader
    from mcap_protobuf.decoder import DecoderFactory

    count = 0
    for path in paths:
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _ in reader.iter_decoded_messages():
                count += 1
    return count


def make_responses_csv(path: Path, episode_ids: list[str], rows: int) -> None:
    rng = np.random.default_rng(1)
    eps = np.array(episode_ids)
    labels = np.array(["push", "touch;push", "nothing", "tip;touch;knock", "move;slide", ""])
    canon = np.array(["push", "push", "nothing", "knock", "slide", "nothing"])
    pick = rng.integers(0, len(labels), rows)
    # Ten answers per worker, each about a different episode (as the survey assigns them).
    i = np.arange(rows)
    workers = i // 10
    episode = (workers * 7 + i % 10) % len(eps)
    table = pa.table(
        {
            "response_id": np.char.add("r", i.astype(str)),
            "episode_id": eps[episode],
            "participant_id": np.char.add("A", workers.astype(str)),
            "source": np.full(rows, "simulated"),
            "valid_labels": labels[pick],
            "canonical_label": canon[pick],
            "freeform": np.full(rows, "pushed it"),
            "robot_familiarity": np.array(["never", "lt10", "gt10"])[rng.integers(0, 3, rows)],
            "sex": np.array(["female", "male", "undisclosed"])[rng.integers(0, 3, rows)],
            "english_first": np.array(["true", "false"])[rng.integers(0, 2, rows)],
            "submitted_at": np.full(rows, "2025-10-09T07:30:20Z"),
            "work_time_s": rng.uniform(10, 90, rows).round(1).astype(str),
        }
    )
    pacsv.write_csv(table, path)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=2000)
    parser.add_argument("--rows", type=int, default=1_000_000)
    parser.add_argument("--keep", type=Path, default=None, help="build the lake here and keep it")
    parser.add_argument("--from-lake", type=Path, default=None, help="clone this lake's MCAPs")
    parser.add_argument("--synthetic", action="store_true", help="look-alike files, no simulation")
    args = parser.parse_args()

    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.ingest.responses import ingest_responses
    from affordlake.tables import read_table

    base = args.keep or Path(tempfile.mkdtemp(prefix="bench-ingest-"))
    lake = base / "lake"
    try:
        t0 = time.perf_counter()
        if args.synthetic:
            paths = make_episodes(lake, args.episodes)
        else:
            paths = clone_episodes(lake, real_sources(base, args.from_lake), args.episodes)
        size = sum(p.stat().st_size for p in paths)
        print(
            f"made {len(paths)} episode MCAPs ({size / len(paths) / 1e3:.0f} kB each)"
            f" in {time.perf_counter() - t0:.1f} s"
        )

        # pyarrow imports pandas (when installed) on first use, ~0.2 s once per
        # process: paid here, before either timing, as library imports are.
        pa.array([0])
        t0 = time.perf_counter()
        messages = decode_everything(paths)
        baseline = time.perf_counter() - t0
        t0 = time.perf_counter()
        report = ingest_episodes(lake)
        ingest = time.perf_counter() - t0
        assert report.added == len(paths), report.summary()
        t0 = time.perf_counter()
        again = ingest_episodes(lake)
        rerun = time.perf_counter() - t0
        assert again.unchanged == len(paths)
        print(f"decode every message (mcap reader): {baseline:7.2f} s  ({messages} messages)")
        print(f"ingest episodes                   : {ingest:7.2f} s")
        print(f"  ratio: {baseline / ingest:.1f}x faster (target >= 20x)")
        print(f"ingest episodes again (no change) : {rerun:7.2f} s")

        csv_path = base / "responses.csv"
        t0 = time.perf_counter()
        make_responses_csv(
            csv_path, read_table(Lake(lake), "episodes")["episode_id"].to_pylist(), args.rows
        )
        print(
            f"made {args.rows} response rows ({csv_path.stat().st_size / 1e6:.0f} MB)"
            f" in {time.perf_counter() - t0:.1f} s"
        )
        t0 = time.perf_counter()
        pacsv.read_csv(csv_path)
        floor = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = ingest_responses(lake, csv_path, fmt="csv")
        took = time.perf_counter() - t0
        assert result.accepted + result.rejected == args.rows, result.summary()
        print(f"pyarrow.csv read alone            : {floor:7.2f} s")
        print(
            f"ingest responses                  : {took:7.2f} s  ({args.rows / took:,.0f} rows/s;"
            f" {result.accepted} accepted, {result.rejected} rejected)"
        )
        print(f"  {took / floor:.1f}x a bare CSV read; target < 60 s for 1,000,000 rows")
    finally:
        if args.keep is None:
            shutil.rmtree(base, ignore_errors=True)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(main())
