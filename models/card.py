"""The model card (``README.md`` of a model folder): what it is, what it saw, how well it does."""

from __future__ import annotations

PAPER_MACRO_AUROC = {"actions": 0.65, "effects": 0.87, "combined": None}
PAPER_CANONICAL = {  # Table III
    "chance": {"actions": 0.14, "effects": 0.14, "combined": 0.14},
    "most_common": {"actions": 0.33, "effects": 0.33, "combined": 0.33},
    "svm": {"actions": 0.37, "effects": 0.47, "combined": 0.30},
    "nearest_neighbor": {"actions": 0.34, "effects": 0.44, "combined": 0.39},
    "random_forest": {"actions": 0.34, "effects": 0.49, "combined": 0.40},
}
CANONICAL_NAMES = {
    "chance": "Random chance",
    "most_common": "Most common",
    "svm": "Multiclass RBF SVM",
    "nearest_neighbor": "Nearest neighbour",
    "random_forest": "Random forest",
}
SETS = ("actions", "effects", "combined")


def _fmt(x) -> str:
    return "-" if x is None else f"{x:.2f}"


def md_table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def canonical_rows(metrics: dict) -> tuple[list[str], list[list[str]]]:
    """Table III's shape: one row per predictor, ours (paper's) per feature set."""
    header = ["predictor", *(f"{s} (paper)" for s in SETS)]
    rows = []
    for key, name in CANONICAL_NAMES.items():
        cells = [
            f"{_fmt(metrics['canonical'][s][key])} ({_fmt(PAPER_CANONICAL[key][s])})" for s in SETS
        ]
        rows.append([name, *cells])
    return header, rows


def valid_rows(metrics: dict) -> tuple[list[str], list[list[str]]]:
    """Per-label AUROC ± fold sd (p-value) on grouped folds, [ungrouped AUROC] beside it."""
    valid, paper = metrics["valid_labels"], metrics["paper_protocol"]["valid_labels"]
    header = ["label", "n+", *(f"{s} AUROC ± sd (p) [ungrouped]" for s in SETS)]
    rows = []
    for label in valid["effects"]["per_label"]:
        cells = []
        for s in SETS:
            e = valid[s]["per_label"][label]
            p = "-" if e["p_value"] is None else f"{e['p_value']:.3f}"
            cells.append(
                f"{e['auroc']:.2f} ± {e['fold_auroc_sd']:.2f} ({p})"
                f" [{paper[s]['per_label'][label]['auroc']:.2f}]"
            )
        rows.append([label, str(valid["effects"]["per_label"][label]["n_positive"]), *cells])
    macro = [
        f"{valid[s]['macro_auroc']:.2f} [{paper[s]['macro_auroc']:.2f}]"
        f" (paper {_fmt(PAPER_MACRO_AUROC[s])})"
        for s in SETS
    ]
    rows.append(["macro", "", *macro])
    if "standardized" in metrics:
        std = metrics["standardized"]["valid_labels"]
        rows.append(
            ["macro, standardised option", "", *(f"{std[s]['macro_auroc']:.2f}" for s in SETS)]
        )
    return header, rows


def canonical_table(metrics: dict) -> str:
    return md_table(*canonical_rows(metrics))


def valid_table(metrics: dict) -> str:
    return md_table(*valid_rows(metrics))


SIMULATED_BANNER = (
    "Labels from the simulated crowd. These labels come from affordlake's simulated crowd"
    " (source = simulated), so every number here measures a property of the crowd model,"
    " not of people."
)


def model_card(info: dict, metrics: dict) -> str:
    lake = info["lake"]
    params = info["params"]
    simulated = "simulated" in info.get("label_sources", [])
    banner = f"> **{SIMULATED_BANNER}**\n\n" if simulated else ""
    svm = params["svm"]
    return f"""# Labeled affordance model

{banner}Labeling functions P(label | action, effect) trained by `affordlake train`
after Sections III-D, V-C and V-D of the paper.

## What it is
- One binary C-SVM per valid label (RBF kernel, gamma = {svm["gamma"]}, C = {svm["C"]},
  features in their own units: metres and quaternion components, not scaled), for each
  feature set: actions (6), effects (7), combined (13); calibrated to probabilities
  (sigmoid on out-of-fold decision values, `CalibratedClassifierCV(ensemble=False)`).
  Estimator: `{info["estimator"]}` (exact SVC up to {svm["nystroem_above"]} rows, then
  Nystroem with {svm["nystroem_components"]} components + ridge classifier).
- Canonical-label predictors over the top {len(info["canonical_labels"])} canonical labels:
  multiclass RBF SVM, 1-nearest neighbour, random forest (10 trees, depth 5).
- Modelled labels: {", ".join(info["labels"])}.
- Canonical labels: {", ".join(info["canonical_labels"])}.
- Files: `valid_*.skops`, `canonical_*.skops` (skops, loaded with an explicit list of
  trusted types), `model.json`, `metrics.json`.

## Training data
- Lake `{lake["path"]}`, snapshot {lake["snapshot_id"]}; query `training_set`
  ({lake["query_params"]}): {lake["training_rows"]} responses on
  {lake["training_episodes"]} episodes; rows sha256 `{lake["training_rows_sha256"]}`.
- Seed {info["seed"]}; {params["n_splits"]}-fold CV; {params["n_permutations"]} label
  permutations per p-value (smallest p = {1 / (params["n_permutations"] + 1):.3f}).

## Valid-label prediction (Fig. 9)
AUROC from pooled out-of-fold decision values, folds grouped by episode
(± sd of the per-fold AUROCs; permutation p-value), with the ungrouped (paper's
protocol) AUROC in brackets. Paper: effects 0.87, actions 0.65 (macro).

{valid_table(metrics)}

## Canonical-label prediction (Table III)
Out-of-fold accuracy, grouped folds; the paper's value in brackets.

{canonical_table(metrics)}

## Limits
- The model knows only the objects, actions and effects of this lake; an action far
  outside the sampled boxes is an extrapolation.
- Grouped and ungrouped folds differ because one episode has several answers with the
  same features: ungrouped folds let a model recall a test episode's training copies.
"""
