"""The training data models/ learns from: the lake's ``training_set`` query, as arrays.

Features are the paper's (Sec. III-D): the action a = (x0, y0, z0, xf, yf, zf)
in metres, in the episodes' action frame (``schemas/action_frame.py``: one
frame per training set); the effect e = (dx, dy, dz, qx, qy, qz, qw), the
centroid's displacement in metres and the start-to-end rotation as a unit
quaternion. Three feature sets: actions (6), effects (7), combined (13).

A model is of one action type (``schemas/action_types.py``): its action
features are that type's parameters (a line's are the paper's six, plus its
duration when the lines trained on differ in it), its effect features the
same seven for every type.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from affordlake.errors import AffordlakeError
from affordlake.queries.runner import run_query, run_sql
from affordlake.schemas.action_frame import (
    DEFAULT_ACTION_FRAME,
    action_frame_of,
    single_action_frame,
)
from affordlake.schemas.action_types import LINE, check_action_type
from affordlake.schemas.primitives import Line, primitive
from affordlake.schemas.quality_policy import DEFAULT_QUALITY_POLICY
from affordlake.schemas.tool_orientation import (
    LEGACY_TOOL_ORIENTATION,
    single_tool_orientation,
    tool_orientation_of,
)

ACTION_FEATURES = Line.FEATURES  # the paper's (Table III)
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
    tool_orientation: str = LEGACY_TOOL_ORIENTATION  # where the gripper pointed (one per set)
    action_type: str = LINE  # every row's (schemas/action_types.py)
    action_features: tuple[str, ...] = ACTION_FEATURES  # the first columns of ``features``

    @property
    def n_rows(self) -> int:
        return len(self.response_ids)

    def feature_names(self, feature_set: str) -> tuple[str, ...]:
        """The columns of one feature set: this type's actions, the shared effects, or both."""
        return {
            "actions": self.action_features,
            "effects": EFFECT_FEATURES,
            "combined": self.action_features + EFFECT_FEATURES,
        }[feature_set]

    def X(self, feature_set: str) -> np.ndarray:
        """The columns of one feature set."""
        combined = self.feature_names("combined")
        columns = [combined.index(n) for n in self.feature_names(feature_set)]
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


def load_training(
    lake: Path | str,
    source: str = "any",
    action_type: str | None = None,
    quality_policy: str = DEFAULT_QUALITY_POLICY,
) -> TrainingData:
    """The ``training_set`` query's rows of one action type: the answers ``quality_policy``
    keeps (schemas/quality_policy.py).

    ``action_type`` None: the one type of the labelled episodes (a lake of
    several types is refused: each type is its own model).
    """

    labelled = "episode_id IN (SELECT episode_id FROM responses)"
    action_type = _one_action_type(lake, labelled, action_type)
    table = run_query(
        lake,
        "training_set",
        {"source": source, "action_type": action_type, "quality_policy": quality_policy},
    )
    data = training_from_table(table, where=str(lake), action_type=action_type)
    frames, tools = episode_settings(lake, f"{labelled} AND action_type = $t", {"t": action_type})
    frame = single_action_frame(frames, f"{lake}: training_set")
    tool = single_tool_orientation(tools, f"{lake}: training_set")
    return replace(data, action_frame=frame, tool_orientation=tool)


def _one_action_type(lake, where_sql: str, wanted: str | None) -> str:
    """``wanted`` (checked), or the single action type of the episodes ``where_sql`` keeps."""

    if wanted is not None:
        return check_action_type(wanted, "--action-type")
    rows = run_sql(
        lake,
        f"SELECT action_type, count(*) AS n FROM episodes WHERE {where_sql}"
        " GROUP BY action_type ORDER BY action_type",
        what="action types",
    ).to_pylist()
    if len(rows) > 1:
        counts = ", ".join(f"{r['n']} {r['action_type']}" for r in rows)
        raise AffordlakeError(
            f"{lake}: labelled episodes of {len(rows)} action types ({counts}); a model is of"
            " one type: train each with --action-type TYPE"
        )
    return rows[0]["action_type"] if rows else LINE


def episode_settings(
    lake, where_sql: str = "TRUE", params: dict | None = None
) -> tuple[dict[str, int], dict[str, int]]:
    """({action frame: episodes}, {tool orientation: episodes}) over the episodes ``where_sql``
    keeps: the two settings that decide where an action's numbers put the hand.

    Grouped by the ``sim_params`` text first (one value per batch), so a
    million episodes cost one scan and a handful of JSON parses.
    """

    rows = run_sql(
        lake,
        f"SELECT sim_params, count(*) AS n FROM episodes WHERE {where_sql} GROUP BY sim_params",
        params,
        what="action frames",
    ).to_pylist()
    frames: dict[str, int] = {}
    tools: dict[str, int] = {}
    for r in rows:
        where = f"{lake}: episodes.sim_params"
        frame, tool = (
            action_frame_of(r["sim_params"], where),
            tool_orientation_of(r["sim_params"], where),
        )
        frames[frame] = frames.get(frame, 0) + int(r["n"])
        tools[tool] = tools.get(tool, 0) + int(r["n"])
    return frames, tools


def action_columns(
    table, action_type: str, names: tuple[str, ...] | None = None, where: str = "training_set"
) -> tuple[tuple[str, ...], list[np.ndarray]]:
    """(names, columns) of a type's action features in a table with ``action_params``.

    A line's are the paper's a_x0 ... a_zf, and its duration_s when the rows
    differ in it (the paper's lines all last 4 s: a constant is no feature);
    another type's are its parameters (``schemas/action_types.py``). ``names``
    (a trained model's features) picks exactly those instead, whatever the
    rows hold: the columns a model was trained on, from other rows.
    """
    kind = primitive(action_type)
    params = table.column("action_params").to_pylist()
    n_params = len(kind.parameters)
    if any(p is None or len(p) != n_params for p in params):
        raise AffordlakeError(
            f"{where}: an episode's action_params is not a {action_type}'s {n_params}"
        )
    matrix = np.asarray(params, float).reshape(len(params), n_params)
    columns = kind.feature_columns(matrix, table)
    names = kind.default_features(matrix) if names is None else names
    unknown = [n for n in names if n not in columns]
    if unknown:
        raise AffordlakeError(
            f"{where}: {', '.join(unknown)} is no action feature of a {action_type}"
            f" ({', '.join(columns)})"
        )
    return tuple(names), [columns[n] for n in names]


def training_from_table(
    table, where: str = "training_set", action_type: str = LINE
) -> TrainingData:
    """Arrays from a ``training_set`` result (an Arrow table) of one action type."""
    vocabulary = [c[len(LABEL_PREFIX) :] for c in table.column_names if c.startswith(LABEL_PREFIX)]
    if not vocabulary:
        raise AffordlakeError(f"{where}: the lake has no label vocabulary (labels table empty)")
    if table.num_rows == 0:
        raise AffordlakeError(
            f"{where}: training_set has no rows (no responses with an episode in the lake;"
            " run `affordlake ingest episodes` and `affordlake survey simulate` first)"
        )
    types = set(table.column("action_type").to_pylist())
    if types - {action_type}:
        raise AffordlakeError(
            f"{where}: training_set rows of action types {sorted(types)}; one type per model"
        )
    action_names, action_cols = action_columns(table, action_type)
    effects = [
        np.asarray(table.column(c).to_numpy(zero_copy_only=False), float) for c in EFFECT_FEATURES
    ]
    features = np.column_stack([*action_cols, *effects])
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
        action_type=action_type,
        action_features=tuple(action_names),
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
