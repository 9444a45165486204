"""``train``: cross-validate and fit the labeling functions, write the model folder.

The folder holds ``valid_<features>.skops`` (one calibrated SVM per modelled
label), ``canonical_<features>.skops`` (Table III's predictors), ``model.json``
(what it was trained on and how), ``metrics.json`` (the cross-validated
numbers) and a model card ``README.md``. Every number depends only on the
lake's rows and the seed: the same lake and seed give the same
``metrics.json``, byte for byte.
"""

from __future__ import annotations

import json
import platform
import shutil
import tempfile
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from affordlake import __version__
from affordlake.atomic import publish_dir
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.models.card import model_card, protocol_blocks
from affordlake.models.collapse import fit_rows
from affordlake.models.episode_permutation import episode_permutation_p
from affordlake.models.estimators import (
    CANONICAL_MODELS,
    PAPER_PROTOCOL,
    PRIMARY_PROTOCOL,
    VARIANTS,
    Protocol,
    SVMParams,
    canonical_model,
    fit_calibrated,
    protocol_svm,
)
from affordlake.models.features import FEATURE_SETS, UNITS, TrainingData, load_training
from affordlake.models.persist import save
from affordlake.models.validation import (
    BOOTSTRAP_RESAMPLES,
    EpisodeBootstrap,
    canonical_accuracy,
    distinct_rows,
    interval95,
    label_cv,
    macro_roc,
    make_splits,
)
from affordlake.progress import Bar, progress_bar
from affordlake.schemas.quality_policy import DEFAULT_QUALITY_POLICY, QUALITY_POLICIES
from affordlake.survey.selection_record import selection_counts
from affordlake.tables import lake_state, read_table

MODEL_FORMAT = 2  # 2: standardised inputs (a Pipeline), action_frame, protocol
# 49 permutations resolve p down to 0.02 and keep `train` on the demo lake
# under a minute on 2 cores (99 took ~150 CPU-s); 999 (p down to 0.001) cost
# twenty times that: `--permutations 999`.
N_PERMUTATIONS = 49
DIGITS = 6


@dataclass(frozen=True)
class TrainParams:
    """Everything that decides a model, recorded in model.json."""

    labels: int = 7  # K most common valid (and canonical) labels, as the paper
    seed: int = 0
    n_splits: int = 4
    n_permutations: int = N_PERMUTATIONS
    variants: bool = True  # also run the variant protocols (raw units, tuned gamma)
    bootstrap: int = BOOTSTRAP_RESAMPLES  # episode resamples per 95% interval
    source: str = "any"  # training_set's source filter
    # which answers pass (schemas/quality_policy.py); the other policy's headline is in
    # metrics.json's other_quality_policy
    quality_policy: str = DEFAULT_QUALITY_POLICY
    action_type: str | None = None  # the primitive trained on (None: the lake's only one)
    n_jobs: int = 2  # worker processes (results do not depend on it)
    svm: SVMParams = field(default_factory=SVMParams)
    # exact SVMs fitted on (feature vector, label) rows weighted by their answer
    # counts: the same problem at a cost that grows with episodes (models/collapse.py)
    collapse: bool = True

    def to_json(self) -> dict:
        d = asdict(self)
        d["svm"] = self.svm.to_json()
        return d


def top_labels(data: TrainingData, k: int, n_splits: int) -> list[str]:
    """The ``k`` valid labels with most positive responses (ties: vocabulary order)."""
    if k < 1:
        raise AffordlakeError(f"--labels must be >= 1, not {k}")
    counts = data.labels.sum(axis=0).astype(int)
    order = sorted(range(len(data.vocabulary)), key=lambda i: (-counts[i], i))
    chosen = [data.vocabulary[i] for i in order[:k]]
    if k > len(data.vocabulary):
        raise AffordlakeError(
            f"--labels {k}: the lake's vocabulary has only {len(data.vocabulary)} labels"
        )
    for label in chosen:
        y = data.y(label)
        positives = len(set(data.episode_ids[y == 1]))
        negatives = len(set(data.episode_ids[y == 0]))
        if positives == 0:
            raise AffordlakeError(
                f"label {label!r} has no positive responses in training_set; choose fewer"
                f" labels (--labels {k - 1}) or label more episodes"
            )
        if positives < n_splits or negatives < n_splits:
            raise AffordlakeError(
                f"label {label!r}: {positives} episodes with it and {negatives} without;"
                f" {n_splits}-fold grouped CV needs >= {n_splits} of each (lake too small,"
                " or choose fewer --labels)"
            )
    return chosen


def top_canonical(data: TrainingData, k: int, n_splits: int) -> list[str]:
    """The ``k`` most common canonical labels (ties: alphabetical), each in >= n_splits episodes."""
    values, counts = np.unique(data.canonical[data.canonical != ""].astype(str), return_counts=True)
    ranked = sorted(zip(values.tolist(), counts.tolist(), strict=True), key=lambda t: (-t[1], t[0]))
    chosen = []
    for label, _ in ranked[:k]:
        if len(set(data.episode_ids[data.canonical == label])) >= n_splits:
            chosen.append(label)
    if len(chosen) < 2:
        raise AffordlakeError(
            f"training_set: fewer than 2 canonical labels appear in >= {n_splits} episodes"
            " (lake too small for the canonical-label models)"
        )
    return chosen


def check_size(data: TrainingData, n_splits: int) -> None:
    episodes = len(set(data.episode_ids))
    if episodes < 2 * n_splits:
        raise AffordlakeError(
            f"training_set: {data.n_rows} responses on {episodes} episodes; {n_splits}-fold"
            f" grouped CV needs >= {2 * n_splits} labelled episodes (lake too small)"
        )


def collapses(params: TrainParams, protocol: Protocol) -> bool:
    """Whether a protocol's exact SVMs train on collapsed rows: grouped folds only.

    Ungrouped folds (the paper's) hold copies of a test answer's episode in
    training; in theory those answers all score on the margin (+-1), and their
    order, hence the AUROC, is set by the solver's rounding: no rewrite of the
    rows can reproduce it, so they keep one row per answer (docs/models.md).
    """
    return params.collapse and protocol.grouped


def svm_rows(episode_ids: np.ndarray, collapse: bool, n_classes: int = 2) -> int:
    """The rows an exact SVC would fit, what ``label_svm`` decides exact vs Nystroem on.

    One per answer; collapsed, at most one per (episode, class) in any fold or
    permutation, since an episode's answers share its feature vector. So a
    grouped protocol stays exact while episodes, not answers, are few enough.
    """
    if not collapse:
        return len(episode_ids)
    return min(len(episode_ids), n_classes * len(np.unique(episode_ids)))


def _one_label(
    data: TrainingData,
    name: str,
    label: str,
    params: TrainParams,
    protocol: Protocol,
    permute: bool,
    splits,
):
    """CV (and the permutation p-value) of one label on one feature set: a parallel task."""
    X, y = data.X(name), data.y(label)
    collapse = collapses(params, protocol)
    rows = svm_rows(data.episode_ids, collapse)
    estimator = protocol_svm(protocol, params.svm, rows, params.seed)
    result = label_cv(estimator, X, y, splits, collapse)
    entry = result.to_json(DIGITS)
    entry["n_positive"] = int(y.sum())
    entry["p_value"] = None
    if protocol.gamma == "tuned":
        entry["gamma_per_fold"] = [float(e.best_params_["svc__gamma"]) for e in result.estimators]
    if permute and params.n_permutations:
        p = episode_permutation_p(
            estimator, X, y, data.episode_ids, splits, params.n_permutations, params.seed
        )
        entry["p_value"] = round(p, DIGITS)
    result.estimators = []  # not sent back between processes
    return name, label, result, entry


def _valid_label_metrics(
    data: TrainingData,
    labels: list[str],
    params: TrainParams,
    protocol: Protocol,
    bootstrap: EpisodeBootstrap,
    folds: dict,
    bar: Bar,
    permute: bool = False,
) -> tuple[dict, dict]:
    """One protocol's block: per feature set macro AUROC (95% CI), ROC and per-label results.

    Also the Youden thresholds (decision values) per feature set. The
    intervals bootstrap episodes over the out-of-fold scores (the models are
    not refitted); the same resamples serve every feature set, so the
    effects-minus-actions difference gets its own paired interval.
    """
    from joblib import Parallel, delayed

    tasks = [(name, label) for name in FEATURE_SETS for label in labels]
    done = []
    for result in Parallel(n_jobs=params.n_jobs, return_as="generator")(
        delayed(_one_label)(
            data, name, label, params, protocol, permute, folds[label, protocol.grouped]
        )
        for name, label in tasks
    ):
        done.append(result)
        bar.advance()
    block: dict = {"protocol": protocol.to_json(params.svm, params.n_splits)}
    thresholds, resampled = {}, {}
    for name in FEATURE_SETS:
        results = {lb: r for n, lb, r, _ in done if n == name}
        resampled[name] = np.nanmean(
            [bootstrap.auroc(data.y(lb), r.scores) for lb, r in results.items()], axis=0
        )
        block[name] = {
            **macro_roc(results, DIGITS),
            "macro_auroc_ci95": interval95(resampled[name], DIGITS),
            "per_label": {lb: e for n, lb, _, e in done if n == name},
        }
        thresholds[name] = {label: r.threshold for label, r in results.items()}
    block["effects_minus_actions"] = {
        "macro_auroc_difference": round(
            block["effects"]["macro_auroc"] - block["actions"]["macro_auroc"], DIGITS
        ),
        "ci95": interval95(resampled["effects"] - resampled["actions"], DIGITS),
    }
    block["bootstrap"] = {"unit": "episode", "resamples": params.bootstrap}
    if permute:
        block["permutation"] = {"unit": "episode", "permutations": params.n_permutations}
    return block, thresholds


def _canonical_metrics(
    data: TrainingData,
    canonical: list[str],
    params: TrainParams,
    protocol: Protocol,
    folds: dict | None = None,
) -> dict:
    """Table III under ``protocol``; ``folds`` (grouped -> splits) keeps the folds made, for
    the next block of the same fold kind (they depend on the rows, the kind and the seed only)."""
    rows = np.isin(data.canonical, canonical)
    y = data.canonical[rows].astype(str)
    folds = {} if folds is None else folds
    if protocol.grouped not in folds:
        folds[protocol.grouped] = make_splits(
            y, data.episode_ids[rows], params.n_splits, params.seed, protocol.grouped
        )
    splits = folds[protocol.grouped]
    out: dict = {"protocol": protocol.to_json(params.svm, params.n_splits)}
    svm = replace(params.svm, gamma=float(protocol.gamma))
    collapse = collapses(params, protocol)
    n_fit = svm_rows(data.episode_ids[rows], collapse, len(canonical))
    for name in FEATURE_SETS:
        X = data.X(name)[rows]
        scores = {
            model: round(
                canonical_accuracy(
                    canonical_model(model, svm, params.seed, n_fit, protocol.scaling),
                    X,
                    y,
                    splits,
                    collapse,
                ),
                DIGITS,
            )
            for model in CANONICAL_MODELS
        }
        scores["chance"] = round(1.0 / len(canonical), DIGITS)
        # Table III's baseline as the paper defines it: the share of "nothing" among the
        # canonical labels evaluated (beside the most frequent class, most_common)
        scores["nothing_share"] = round(float(np.mean(y == "nothing")), DIGITS)
        out[name] = scores
    return out


def evaluation_steps(labels: list[str], params: TrainParams) -> int:
    """How many steps :func:`evaluate` reports: each label's fits per block, each Table III block."""
    variants = list(VARIANTS.values()) if params.variants else []
    per_block = len(FEATURE_SETS) * len(labels)
    canonical_blocks = 2 + sum(protocol.gamma != "tuned" for protocol in variants)
    return per_block * (2 + len(variants)) + canonical_blocks


def label_folds(
    data: TrainingData, labels: list[str], params: TrainParams, kinds=(True, False)
) -> dict:
    """(label, grouped) -> that label's folds: the same for every feature set and protocol
    of one fold kind, so made once (``StratifiedGroupKFold`` costs a tenth of a second a
    call at 500 episodes)."""
    return {
        (label, grouped): make_splits(
            data.y(label), data.episode_ids, params.n_splits, params.seed, grouped
        )
        for label in labels
        for grouped in kinds
    }


def evaluate(
    data: TrainingData,
    labels: list[str],
    canonical: list[str],
    params: TrainParams,
    bar: Bar | None = None,
    folds: dict | None = None,
):
    """metrics.json's content, and the per-label decision thresholds (the primary protocol).

    ``valid_labels``/``canonical``: the paper's protocol with folds grouped by
    episode (permutation p-values here); ``paper_protocol``: Sec. V-C exactly
    (ungrouped folds); ``variants``: raw units, and gamma tuned by inner CV.
    ``bar`` advances :func:`evaluation_steps` times. ``folds``: :func:`label_folds`'s, when
    the caller has them (``train`` makes them once for this and :func:`fit_final`).
    """
    bar = bar or Bar(None, None)
    bootstrap = EpisodeBootstrap.draw(data.episode_ids, params.bootstrap, params.seed)
    folds = label_folds(data, labels, params) if folds is None else folds
    canonical_folds: dict = {}  # Table III's, per fold kind: made once for its blocks

    def canonical_block(protocol: Protocol) -> dict:
        block = _canonical_metrics(data, canonical, params, protocol, canonical_folds)
        bar.advance()
        return block

    valid, thresholds = _valid_label_metrics(
        data, labels, params, PRIMARY_PROTOCOL, bootstrap, folds, bar, permute=True
    )
    paper_valid, _ = _valid_label_metrics(
        data, labels, params, PAPER_PROTOCOL, bootstrap, folds, bar
    )
    metrics = {
        "valid_labels": valid,
        "canonical": canonical_block(PRIMARY_PROTOCOL),
        "paper_protocol": {
            "valid_labels": paper_valid,
            "canonical": canonical_block(PAPER_PROTOCOL),
        },
    }
    if params.variants:
        metrics["variants"] = {}
        for name, protocol in VARIANTS.items():
            valid_block, _ = _valid_label_metrics(
                data, labels, params, protocol, bootstrap, folds, bar
            )
            entry = {"valid_labels": valid_block}
            if protocol.gamma != "tuned":  # Table III's models have no gamma search
                entry["canonical"] = canonical_block(protocol)
            metrics["variants"][name] = entry
    return metrics, thresholds


def fit_final(
    data: TrainingData,
    labels: list[str],
    canonical: list[str],
    params: TrainParams,
    folds: dict | None = None,
):
    """The models on all rows, under the primary protocol: calibrated per-label SVMs, Table III's.

    ``folds``: :func:`label_folds`'s (the calibration's are the primary protocol's folds).
    """
    valid, canon = {}, {}
    collapse = collapses(params, PRIMARY_PROTOCOL)
    n_fit = svm_rows(data.episode_ids, collapse)
    rows = np.isin(data.canonical, canonical)
    n_fit_canonical = svm_rows(data.episode_ids[rows], collapse, len(canonical))
    if folds is None:
        folds = label_folds(data, labels, params, kinds=(PRIMARY_PROTOCOL.grouped,))
    for name in FEATURE_SETS:
        X = data.X(name)
        valid[name] = {}
        for label in labels:
            splits = folds[label, PRIMARY_PROTOCOL.grouped]
            base = protocol_svm(PRIMARY_PROTOCOL, params.svm, n_fit, params.seed)
            valid[name][label] = fit_calibrated(base, X, data.y(label), splits, collapse)
        X_canonical, y = X[rows], data.canonical[rows].astype(str)
        canon[name] = {}
        for model in CANONICAL_MODELS:
            estimator = canonical_model(
                model, params.svm, params.seed, n_fit_canonical, PRIMARY_PROTOCOL.scaling
            )
            distinct = distinct_rows(estimator, X_canonical, collapse)
            canon[name][model] = fit_rows(estimator, X_canonical, y, np.arange(len(y)), distinct)
    return valid, canon


def probability_threshold(model, decision_threshold: float) -> float:
    """The calibrated probability at a decision value (the sigmoid is monotone)."""
    calibrator = model.calibrated_classifiers_[0].calibrators[0]
    return float(calibrator.predict(np.array([decision_threshold]))[0])


def library_versions() -> dict:
    import duckdb
    import scipy
    import sklearn
    import skops

    return {
        "affordlake": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "scikit-learn": sklearn.__version__,
        "skops": skops.__version__,
        "duckdb": duckdb.__version__,
    }


@dataclass
class TrainResult:
    out: Path
    metrics: dict
    info: dict

    def summary(self) -> str:
        """What `train` prints: macro AUROC with its interval, per protocol, beside the paper."""

        lines = [
            f"trained {len(self.info['labels'])} labels on {self.info['lake']['training_rows']}"
            f" responses of {self.info['action_type']} episodes ({self.info['action_frame']}"
            f" action frame, quality policy {self.info['quality_policy']}) -> {self.out}",
            "macro AUROC [95% CI, episodes bootstrapped]; per-fold macro mean ± sd;"
            " paper: effects 0.87, actions 0.65",
        ]
        for title, block in protocol_blocks(self.metrics):
            lines.append(f"  {title}:")
            for name in FEATURE_SETS:
                lo, hi = block[name]["macro_auroc_ci95"]
                folds = block[name]["fold_macro"]
                lines.append(
                    f"    {name:8s} {block[name]['macro_auroc']:.3f} [{lo:.3f}, {hi:.3f}]"
                    f"  folds {folds['auroc']:.3f} ± {folds['auroc_sd']:.3f}"
                )
            d = block["effects_minus_actions"]
            lo, hi = d["ci95"]
            lines.append(
                f"    effects - actions {d['macro_auroc_difference']:+.3f} [{lo:+.3f}, {hi:+.3f}]"
            )
        other = self.metrics.get("other_quality_policy")
        if other:
            lines.append(f"quality policy {other['quality_policy']}: {other_line(other)}")
        return "\n".join(lines)


def other_line(other: dict) -> str:
    """The other quality policy's headline in one line (train's summary)."""
    if "error" in other:
        return f"{other['training_rows']} responses; not evaluated ({other['error']})"
    macro = {
        s: other["paper_protocol"]["valid_labels"][s]["macro_auroc"] for s in ("actions", "effects")
    }
    svm = other["canonical"]["effects"]["svm"]
    return (
        f"{other['training_rows']} responses"
        + (" (the same rows)" if other["same_rows"] else "")
        + f"; paper's protocol macro AUROC effects {macro['effects']:.3f},"
        f" actions {macro['actions']:.3f}; Table III SVM (effects) {svm:.3f}"
    )


def train(
    lake_root: Path | str | Lake,
    out: Path | str,
    params: TrainParams | None = None,
    progress: bool = False,
) -> TrainResult:
    """Train on the lake's training_set and write the model folder (replaced whole).

    ``progress``: a bar over the evaluation's fits (minutes on a large lake).
    """

    params = params or TrainParams()
    lake = Lake.of(lake_root)
    state = lake_state(lake)
    data = load_training(lake, params.source, params.action_type, params.quality_policy)
    check_size(data, params.n_splits)
    labels = top_labels(data, params.labels, params.n_splits)
    canonical = top_canonical(data, params.labels, params.n_splits)
    other = other_policy(lake, data, params)
    steps = evaluation_steps(labels, params) + 1
    if other.get("params"):
        steps += evaluation_steps(labels, other["params"])
    folds = label_folds(data, labels, params)  # made once: the evaluation's and the final fits'
    with progress_bar("training", steps, progress) as bar:
        metrics, thresholds = evaluate(data, labels, canonical, params, bar, folds)
        metrics = {"quality_policy": params.quality_policy, **metrics}
        metrics["other_quality_policy"] = other_policy_metrics(
            other, metrics, labels, canonical, bar
        )
        valid, canon = fit_final(data, labels, canonical, params, folds)
        bar.advance()
    info = {
        "format": MODEL_FORMAT,
        "vocabulary": data.vocabulary,
        "labels": labels,
        "canonical_labels": canonical,
        "features": {name: list(data.feature_names(name)) for name in FEATURE_SETS},
        "action_frame": data.action_frame,
        "tool_orientation": data.tool_orientation,
        "action_type": data.action_type,
        "protocol": PRIMARY_PROTOCOL.to_json(params.svm, params.n_splits),
        "units": UNITS,
        "lake": {
            "path": str(lake.root.resolve()),
            **state.to_json(),
            "training_rows": data.n_rows,
            "training_episodes": len(set(data.episode_ids)),
            "training_rows_sha256": data.rows_sha256(),
            "query": "training_set",
            "query_params": {
                "source": params.source,
                "action_type": data.action_type,
                "quality_policy": params.quality_policy,
            },
        },
        "quality_policy": params.quality_policy,
        "label_sources": sorted(set(_sources(lake))),
        "answer_selection": _answer_selection(lake, data),
        "params": params.to_json(),
        "estimator": _estimator_name(data, params),
        "seed": params.seed,
        "libraries": library_versions(),
        "thresholds": {
            name: {
                label: round(probability_threshold(valid[name][label], t), DIGITS)
                for label, t in per.items()
            }
            for name, per in thresholds.items()
        },
        "files": {
            **{f"valid_{n}": f"valid_{n}.skops" for n in FEATURE_SETS},
            **{f"canonical_{n}": f"canonical_{n}.skops" for n in FEATURE_SETS},
        },
    }
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent))
    try:
        for name in FEATURE_SETS:
            save(valid[name], staging / f"valid_{name}.skops")
            save(canon[name], staging / f"canonical_{name}.skops")
        _write_json(staging / "model.json", info)
        _write_json(staging / "metrics.json", metrics)
        (staging / "README.md").write_text(model_card(info, metrics))
        staging.chmod(0o755)  # mkdtemp makes 0700
        _replace_dir(staging, out)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return TrainResult(out=out, metrics=metrics, info=info)


def other_policy(lake: Lake, data: TrainingData, params: TrainParams) -> dict:
    """The training rows under the quality policy ``params`` does not use, to report the
    headline numbers under both (``params``: the light run for them; None when the rows
    are the same and the main run's numbers hold)."""
    name = next(p for p in QUALITY_POLICIES if p != params.quality_policy)
    rows = load_training(lake, params.source, data.action_type, name)
    entry = {
        "quality_policy": name,
        "data": rows,
        "same_rows": rows.rows_sha256() == data.rows_sha256(),
        "params": None,
    }
    if not entry["same_rows"]:
        # the headline only: no permutation p-values, no variant protocols
        entry["params"] = replace(params, quality_policy=name, n_permutations=0, variants=False)
    return entry


def other_policy_metrics(
    other: dict, metrics: dict, labels: list[str], canonical: list[str], bar: Bar
) -> dict:
    """metrics.json's ``other_quality_policy``: Fig. 9 and Table III under the other policy,
    on the same modelled and canonical labels (both protocols; intervals, no p-values)."""
    data: TrainingData = other["data"]
    out = {
        "quality_policy": other["quality_policy"],
        "training_rows": data.n_rows,
        "training_episodes": len(set(data.episode_ids)),
        "same_rows": other["same_rows"],
    }
    if other["same_rows"]:
        blocks = metrics
    else:
        try:
            check_size(data, other["params"].n_splits)
            blocks, _ = evaluate(data, labels, canonical, other["params"], bar)
        except (AffordlakeError, ValueError) as exc:
            return {**out, "error": str(exc)}
    return {
        **out,
        "valid_labels": blocks["valid_labels"],
        "canonical": blocks["canonical"],
        "paper_protocol": blocks["paper_protocol"],
    }


def _estimator_name(data: TrainingData, params: TrainParams) -> str:
    """What the final per-label models are (the primary protocol's rows decide)."""
    rows = svm_rows(data.episode_ids, collapses(params, PRIMARY_PROTOCOL))
    return "nystroem" if rows > params.svm.nystroem_above else "exact_svc"


def _answer_selection(lake: Lake, data: TrainingData) -> dict[str, int]:
    """{strategy: training answers} (``none``: not chosen by `survey next`); see the card."""

    return selection_counts(lake, data.response_ids)


def _sources(lake: Lake) -> list[str]:

    return [str(s) for s in read_table(lake, "responses", ["source"]).column("source").to_pylist()]


def _write_json(path: Path, obj: dict) -> None:
    path.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")


def _replace_dir(staging: Path, out: Path) -> None:
    """Put the finished folder in place: a reader sees the old model or the new one."""
    if out.exists() and not (out / "model.json").is_file() and any(out.iterdir()):
        raise AffordlakeError(f"--out {out}: exists and is not a model folder; not replacing it")
    publish_dir(staging, out, replace_existing=True)
