"""The training data models/ learns from: the lake's ``training_set`` query, as arrays.

Features are the paper's (Sec. III-D): the action a = (x0, y0, z0, xf, yf, zf)
in metres, in the episodes' action frame (``schemas/action_frame.py``: one
frame per training set); the effect e = (dx, dy, dz, qx, qy, qz, qw), the
centroid's displacement in metres and the start-to-end rotation as a unit
quaternion. Three feature sets: actions (6), effects (7), combined (13).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from affordlake.errors import AffordlakeError
from affordlake.schemas.action_frame import (
    DEFAULT_ACTION_FRAME,
    action_frame_of,
    single_action_frame,
)

ACTION_FEATURES = ("a_x0", "a_y0", "a_z0", "a_xf", "a_yf", "a_zf")
EFFECT_FEATURES = ("e_dx", "e_dy", "e_dz", "e_qx", "e_qy", "e_qz", "e_qw")
FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "actions": ACTION_FEATURES,
    "effects": EFFECT_FEATURES,
    "combined": ACTION_FEATURES + EFFECT_FEATURES,
}
UNITS = {
    **dict.fromkeys(ACTION_FEATURES, "m"),
    **dict.fromkeys(EFFECT_FEATURES[:3], "m"),
    **dict.fromkeys(EFFECT_FEATURES[3:], "quaternion component"),
}
LABEL_PREFIX = "label_"


@dataclass(frozen=True)
class TrainingData:
    """One row per response (several per episode): features, 0/1 labels, groups."""

    response_ids: list[str]
    episode_ids: np.ndarray  # (n,) the CV groups
    object_ids: np.ndarray  # (n,)
    features: np.ndarray  # (n, 13) ACTION_FEATURES + EFFECT_FEATURES
    vocabulary: list[str]  # every valid label of the lake, in label_order
    labels: np.ndarray  # (n, len(vocabulary)) 0/1
    canonical: np.ndarray  # (n,) canonical label, "" when none
    action_frame: str = DEFAULT_ACTION_FRAME  # the frame the actions are in

    @property
    def n_rows(self) -> int:
        return len(self.response_ids)

    def X(self, feature_set: str) -> np.ndarray:
        """The columns of one feature set."""
        names = FEATURE_SETS[feature_set]
        columns = [FEATURE_SETS["combined"].index(n) for n in names]
        return self.features[:, columns]

    def y(self, label: str) -> np.ndarray:
        return self.labels[:, self.vocabulary.index(label)]

    def rows_sha256(self) -> str:
        """A hash of exactly the rows trained on (ids, features, labels), order included."""
        h = hashlib.sha256()
        h.update("\n".join(self.response_ids).encode())
        h.update("\n".join(self.vocabulary).encode())
        h.update(np.ascontiguousarray(self.features, dtype="<f8").tobytes())
        h.update(np.ascontiguousarray(self.labels, dtype="u1").tobytes())
        h.update("\n".join(self.canonical.tolist()).encode())
        return h.hexdigest()


def load_training(lake: Path | str, source: str = "any") -> TrainingData:
    """The ``training_set`` query's rows (passed quality checks only) as arrays."""
    from affordlake.queries.runner import run_query

    table = run_query(lake, "training_set", {"source": source})
    data = training_from_table(table, where=str(lake))
    frames = action_frames(lake, "episode_id IN (SELECT episode_id FROM responses)")
    frame = single_action_frame(frames, f"{lake}: training_set")
    return replace(data, action_frame=frame)


def action_frames(lake, where_sql: str = "TRUE", params: dict | None = None) -> dict[str, int]:
    """{action frame: episodes} over the lake's episodes that satisfy ``where_sql``.

    Grouped by the ``sim_params`` text first (one value per batch), so a
    million episodes cost one scan and a handful of JSON parses.
    """
    from affordlake.queries.runner import run_sql

    rows = run_sql(
        lake,
        f"SELECT sim_params, count(*) AS n FROM episodes WHERE {where_sql} GROUP BY sim_params",
        params,
        what="action frames",
    ).to_pylist()
    frames: dict[str, int] = {}
    for r in rows:
        frame = action_frame_of(r["sim_params"], f"{lake}: episodes.sim_params")
        frames[frame] = frames.get(frame, 0) + int(r["n"])
    return frames


def training_from_table(table, where: str = "training_set") -> TrainingData:
    """Arrays from a ``training_set`` result (an Arrow table)."""
    vocabulary = [c[len(LABEL_PREFIX) :] for c in table.column_names if c.startswith(LABEL_PREFIX)]
    if not vocabulary:
        raise AffordlakeError(f"{where}: the lake has no label vocabulary (labels table empty)")
    if table.num_rows == 0:
        raise AffordlakeError(
            f"{where}: training_set has no rows (no responses with an episode in the lake;"
            " run `affordlake ingest episodes` and `affordlake survey simulate` first)"
        )
    columns = FEATURE_SETS["combined"]
    features = np.column_stack(
        [np.asarray(table.column(c).to_numpy(zero_copy_only=False), float) for c in columns]
    )
    if not np.all(np.isfinite(features)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(features), axis=1))[0])
        raise AffordlakeError(
            f"{where}: training_set row {bad} (response"
            f" {table.column('response_id')[bad].as_py()}) has a missing or non-finite feature"
        )
    labels = np.column_stack(
        [
            np.asarray(table.column(LABEL_PREFIX + v).to_numpy(zero_copy_only=False), np.uint8)
            for v in vocabulary
        ]
    )
    canonical = np.array(
        [c or "" for c in table.column("canonical_label").to_pylist()], dtype=object
    )
    return TrainingData(
        response_ids=[str(r) for r in table.column("response_id").to_pylist()],
        episode_ids=np.array(table.column("episode_id").to_pylist(), dtype=object),
        object_ids=np.array(table.column("object_id").to_pylist(), dtype=object),
        features=features,
        vocabulary=vocabulary,
        labels=labels,
        canonical=canonical,
    )


def parse_vector(text: str, names: tuple[str, ...], option: str) -> np.ndarray:
    """``x,y,z,...`` from the command line, one float per name (or a one-line error)."""
    parts = [p for p in text.replace(" ", "").split(",") if p]
    if len(parts) != len(names):
        raise AffordlakeError(
            f"{option}: expected {len(names)} comma-separated numbers ({','.join(names)}),"
            f" got {len(parts)}"
        )
    try:
        values = np.array([float(p) for p in parts])
    except ValueError as exc:
        raise AffordlakeError(f"{option}: {exc}") from None
    if not np.all(np.isfinite(values)):
        raise AffordlakeError(f"{option}: values must be finite")
    return values
