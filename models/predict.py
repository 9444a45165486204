"""Applying a trained labeling function: P(l | a, e) for every modelled label, and l_best.

Eq. 3 of the paper: the labeling function f(o, a, e, l) estimated per label;
Eq. 4: l_best = argmax_l P(l | a, e). Probabilities are the calibrated ones
(sigmoid on out-of-fold decision values), not raw SVM scores.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.lake_state import LakeState
from affordlake.models.features import (
    ACTION_FEATURES,
    EFFECT_FEATURES,
    FEATURE_SETS,
    action_columns,
)
from affordlake.models.persist import load
from affordlake.models.train import MODEL_FORMAT
from affordlake.queries.runner import run_sql
from affordlake.schemas.action_frame import LEGACY_ACTION_FRAME, action_frame_of
from affordlake.schemas.tool_orientation import LEGACY_TOOL_ORIENTATION, tool_orientation_of
from affordlake.schemas.vocabulary import in_label_order
from affordlake.tables import read_table

# Format 1 (raw-unit SVMs, centroid-frame lakes) still predicts: each skops
# file holds its whole estimator, scaling included where there is one.
READABLE_FORMATS = (1, MODEL_FORMAT)


@dataclass(frozen=True)
class LabelModel:
    """A loaded model folder."""

    root: Path
    info: dict
    valid: dict  # feature set -> {label: calibrated classifier}

    @property
    def labels(self) -> list[str]:
        return list(self.info["labels"])

    @property
    def lake_state(self) -> LakeState:
        """The lake snapshot it was trained on (``model.json``'s ``lake``)."""
        return LakeState.from_json(self.info["lake"], f"{self.root}: model.json lake")

    @property
    def action_frame(self) -> str:
        """The frame of the actions it was trained on (models before format 2: centroid)."""
        return str(self.info.get("action_frame", LEGACY_ACTION_FRAME))

    @property
    def tool_orientation(self) -> str:
        """Where the gripper pointed in its episodes (models before the option: down)."""
        return str(self.info.get("tool_orientation", LEGACY_TOOL_ORIENTATION))

    @property
    def action_type(self) -> str:
        """The primitive it was trained on (models before primitives: line)."""
        return str(self.info.get("action_type", "line"))

    @property
    def action_features(self) -> tuple[str, ...]:
        """Its action features, in order (``model.json`` features.actions; before: the six)."""
        return tuple(self.info.get("features", {}).get("actions", ACTION_FEATURES))

    def features(self, action: np.ndarray, effect: np.ndarray, feature_set: str) -> np.ndarray:
        """One row of ``feature_set`` from an action (the model's action features) and an
        effect (7), or many rows."""
        a = np.atleast_2d(np.asarray(action, float))
        e = np.atleast_2d(np.asarray(effect, float))
        names = self.action_features
        if a.shape[1] != len(names) or e.shape[1] != len(EFFECT_FEATURES):
            raise AffordlakeError(
                f"{self.root}: a {self.action_type} model's action has {len(names)} numbers"
                f" ({','.join(names)}) and an effect {len(EFFECT_FEATURES)};"
                f" got {a.shape[1]} and {e.shape[1]}"
            )
        if feature_set == "actions":
            return a
        if feature_set == "effects":
            return e
        return np.hstack([np.broadcast_to(a, (len(e), a.shape[1])) if len(a) == 1 else a, e])

    def no_action(self) -> np.ndarray:
        """A placeholder action for the effects-only feature set (its models never read it)."""
        return np.zeros(len(self.action_features))

    def probabilities(
        self, action: np.ndarray, effect: np.ndarray, feature_set: str = "combined"
    ) -> dict[str, np.ndarray]:
        """label -> P(label | x) for each row."""
        check_feature_set(feature_set)
        X = self.features(action, effect, feature_set)
        return {label: m.predict_proba(X)[:, 1] for label, m in self.valid[feature_set].items()}

    def decision_values(self, X: np.ndarray, feature_set: str = "combined") -> np.ndarray:
        """(rows, labels) raw SVM decision values f_k(x), in ``labels`` order (before calibration).

        The calibrated model's own estimator, fitted on all rows: its sign is the
        SVM's side of the boundary, |f| its distance in margin units.
        """
        check_feature_set(feature_set)
        models = self.valid[feature_set]
        return np.column_stack(
            [
                models[label].calibrated_classifiers_[0].estimator.decision_function(X)
                for label in self.labels
            ]
        )

    def best_label(self, probabilities: dict[str, float]) -> str:
        """Eq. 4's l_best: the label of highest probability, ties to the earlier in label order."""
        return max(self.labels, key=lambda label: (probabilities[label], -self.labels.index(label)))

    def threshold(self, label: str, feature_set: str) -> float:
        """The probability above which the label is called (the ROC's Youden point)."""
        return float(self.info["thresholds"][feature_set][label])

    def check_label(self, label: str) -> None:
        if label not in self.labels:
            raise AffordlakeError(
                f"--label {label!r}: not modelled by {self.root} (labels: {', '.join(self.labels)})"
            )


def check_feature_set(name: str) -> None:
    if name not in FEATURE_SETS:
        raise AffordlakeError(f"unknown feature set {name!r} ({', '.join(FEATURE_SETS)})")


def read_info(model_dir: Path) -> dict:
    path = Path(model_dir) / "model.json"
    if not path.is_file():
        raise AffordlakeError(
            f"{model_dir}: not a model folder (no model.json; run `affordlake train`)"
        )
    try:
        info = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise AffordlakeError(f"{path}: not valid JSON ({exc})") from None
    if info.get("format") not in READABLE_FORMATS:
        raise AffordlakeError(f"{path}: unknown model format {info.get('format')!r}")
    return info


def load_model(model_dir: Path | str) -> LabelModel:
    """A model folder, with each skops file loaded under the trusted-type list."""

    root = Path(model_dir)
    info = read_info(root)
    valid = {}
    for name in FEATURE_SETS:
        models = load(root / info["files"][f"valid_{name}"])
        if not isinstance(models, dict) or sorted(models) != sorted(info["labels"]):
            raise AffordlakeError(
                f"{root / info['files'][f'valid_{name}']}: its labels do not match model.json's"
            )
        valid[name] = models
    return LabelModel(root=root, info=info, valid=valid)


@lru_cache(maxsize=8)
def _cached(model_dir: str, mtime_ns: int) -> LabelModel:
    return load_model(model_dir)


def cached_model(model_dir: Path | str) -> LabelModel:
    """The loaded model, reloaded when its model.json changes (a viewer calls this per frame)."""
    path = Path(model_dir) / "model.json"
    mtime = path.stat().st_mtime_ns if path.exists() else 0
    return _cached(str(Path(model_dir).resolve()), mtime)


def predict_labels(model_dir: Path | str, action, effect, feature_set: str = "combined") -> dict:
    """``{"probabilities": {label: p}, "best": label, "feature_set": ...}`` for one (a, e).

    ``best`` is Eq. 4's l_best, the label of highest probability.
    """
    model = cached_model(model_dir)
    probs = {k: float(v[0]) for k, v in model.probabilities(action, effect, feature_set).items()}
    return {"probabilities": probs, "best": model.best_label(probs), "feature_set": feature_set}


def episode_features(
    lake: Path | str, episode_id: str, frame: str | None = None, model: LabelModel | None = None
) -> tuple[np.ndarray, np.ndarray, str]:
    """The action, effect and object of one lake episode (or a one-line error).

    With ``frame`` (a model's action frame), an episode of another frame is refused:
    its action's numbers mean other positions. With ``model``, the action is
    that model's action features, and an episode of another type is refused;
    without, a line's six.
    """

    columns = ", ".join(["object_id", "sim_params", "action_type", "action_params",
                         *FEATURE_SETS["combined"]])  # fmt: skip
    table = run_sql(
        lake, f"SELECT {columns} FROM episodes WHERE episode_id = $id", {"id": episode_id}
    )  # a point lookup: the store prunes files, not a scan of every episode
    if not table.num_rows:
        raise AffordlakeError(f"--episode {episode_id!r}: no such episode in {lake}")
    row = table.slice(0, 1).to_pylist()[0]
    found = action_frame_of(row["sim_params"])
    if frame is not None and found != frame:
        raise AffordlakeError(
            f"--episode {episode_id!r}: its action is in the {found} frame, the model was"
            f" trained on {frame}-frame actions"
        )
    tool = tool_orientation_of(row["sim_params"])
    if model is not None and tool != model.tool_orientation:
        raise AffordlakeError(
            f"--episode {episode_id!r}: its tool pointed {tool}, the model was trained on"
            f" episodes with the tool pointing {model.tool_orientation}"
        )
    action_type = model.action_type if model else "line"
    if row["action_type"] != action_type:
        raise AffordlakeError(
            f"--episode {episode_id!r}: a {row['action_type']} episode, the model is of"
            f" {action_type} actions"
        )
    names = model.action_features if model else ACTION_FEATURES
    _, action = action_columns(table.slice(0, 1), action_type, names, f"--episode {episode_id}")
    return (
        np.array([c[0] for c in action], float),
        np.array([row[c] for c in EFFECT_FEATURES], float),
        str(row["object_id"]),
    )


def check_vocabulary(model: LabelModel, lake: Path | str) -> None:
    """The lake must speak the model's label vocabulary (same labels, same order)."""

    table = read_table(Lake.of(lake), "labels", ["label_id", "label_order"])
    lake_vocab = [r["label_id"] for r in in_label_order(table.to_pylist())]
    if lake_vocab != list(model.info["vocabulary"]):
        raise AffordlakeError(
            f"{model.root}: trained on vocabulary [{', '.join(model.info['vocabulary'])}],"
            f" but {lake} has [{', '.join(lake_vocab)}]; retrain on this lake"
        )
