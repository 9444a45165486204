"""The model card (``README.md`` of a model folder): what it is, what it saw, how well it does."""

from __future__ import annotations

PAPER_MACRO_AUROC = {"actions": 0.65, "effects": 0.87, "combined": None}
PAPER_CANONICAL = {  # Table III
    "chance": {"actions": 0.14, "effects": 0.14, "combined": 0.14},
    # The paper's "Most common (none)": "the frequency of the *none* label in the
    # canonical label dataset", which was also its most frequent class.
    "nothing_share": {"actions": 0.33, "effects": 0.33, "combined": 0.33},
    "most_common": {"actions": 0.33, "effects": 0.33, "combined": 0.33},
    "svm": {"actions": 0.37, "effects": 0.47, "combined": 0.30},
    "nearest_neighbor": {"actions": 0.34, "effects": 0.44, "combined": 0.39},
    "random_forest": {"actions": 0.34, "effects": 0.49, "combined": 0.40},
}
CANONICAL_NAMES = {
    "chance": "Random chance",
    "nothing_share": "Share of nothing (the paper's baseline)",
    "most_common": "Most frequent class",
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
            f"{_fmt(metrics['canonical'][s].get(key))} ({_fmt(PAPER_CANONICAL[key][s])})"
            for s in SETS
        ]
        rows.append([name, *cells])
    return header, rows


def valid_rows(metrics: dict) -> tuple[list[str], list[list[str]]]:
    """Per-label AUROC ± fold sd (p) of the primary protocol, [the paper's protocol] beside it.

    An AUROC below 0.5 (worse than chance) is flagged with "below chance".
    """
    valid, paper = metrics["valid_labels"], metrics["paper_protocol"]["valid_labels"]
    header = ["label", "n+", *(f"{s} AUROC ± sd (p) [paper's protocol]" for s in SETS)]
    rows = []
    for label in valid["effects"]["per_label"]:
        cells = []
        for s in SETS:
            e = valid[s]["per_label"][label]
            p = "-" if e["p_value"] is None else f"{e['p_value']:.3f}"
            ungrouped = paper[s]["per_label"][label]["auroc"]
            cells.append(
                f"{e['auroc']:.2f} ± {e['fold_auroc_sd']:.2f} ({p}) [{ungrouped:.2f}]"
                + _below_chance(e["auroc"], ungrouped)
            )
        rows.append([label, str(valid["effects"]["per_label"][label]["n_positive"]), *cells])
    return header, rows


def _below_chance(*aurocs: float) -> str:
    return " below chance" if min(aurocs) < 0.5 else ""


def protocol_blocks(metrics: dict) -> list[tuple[str, dict]]:
    """(name, valid_labels block) of every protocol metrics.json holds, the paper's first."""
    blocks = [
        ("paper's protocol", metrics["paper_protocol"]["valid_labels"]),
        ("primary (grouped folds)", metrics["valid_labels"]),
    ]
    blocks += [(name, v["valid_labels"]) for name, v in metrics.get("variants", {}).items()]
    return blocks


def describe_protocol(protocol: dict) -> str:
    """One line: 'standardised inputs, gamma 2, C 1, 4 ungrouped folds'."""
    inputs = "standardised inputs" if protocol["scaling"] == "standard" else "raw units"
    gamma = protocol["gamma"]
    gamma = "gamma tuned (inner CV)" if gamma == "tuned" else f"gamma {gamma:g}"
    return (
        f"{inputs}, {gamma}, C {protocol['C']:g}, {protocol['n_splits']} {protocol['folds']} folds"
    )


def _fold_macro(entry: dict) -> str:
    """The per-fold macro-average AUROC, mean ± sd over folds ("-" for older metrics)."""
    folds = entry.get("fold_macro")
    if not folds or folds.get("auroc") is None:
        return "-"
    return f"{folds['auroc']:.2f} ± {folds['auroc_sd']:.2f}"


def _sets(values) -> str:
    return " / ".join(values)


def protocol_rows(metrics: dict) -> tuple[list[str], list[list[str]]]:
    """Fig. 9's macro AUROC [95% CI] under each named protocol, effects minus actions, and
    the per-fold macro-average AUROC (mean ± sd over the folds)."""
    header = ["protocol", "as run", *(f"{s} [95% CI]" for s in SETS), "effects - actions [95% CI]",
              "per-fold macro: " + _sets(SETS)]  # fmt: skip
    rows = []
    for name, block in protocol_blocks(metrics):
        cells = []
        for s in SETS:
            lo, hi = block[s]["macro_auroc_ci95"]
            cells.append(f"{block[s]['macro_auroc']:.2f} [{lo:.2f}, {hi:.2f}]")
        d = block["effects_minus_actions"]
        lo, hi = d["ci95"]
        diff = f"{d['macro_auroc_difference']:+.2f} [{lo:+.2f}, {hi:+.2f}]"
        folds = _sets(_fold_macro(block[s]) for s in SETS)
        rows.append([name, describe_protocol(block["protocol"]), *cells, diff, folds])
    paper = [f"{_fmt(PAPER_MACRO_AUROC[s])}" for s in SETS]
    rows.append(["paper (Fig. 9)", "standardised inputs, gamma 2, C 1, 4 folds", *paper, "+0.22",
                 "-"])  # fmt: skip
    return header, rows


def policy_rows(info: dict, metrics: dict) -> tuple[list[str], list[list[str]]]:
    """The headline numbers under each quality policy: Fig. 9's macro AUROC (pooled and per
    fold, both protocols) and Table III (SVM, the share of nothing, the most frequent class).

    The model's own policy first; the other from metrics.json's other_quality_policy.
    Models trained before the policies were named used today's ``strict``.
    """
    header = ["quality policy", "responses", "Fig. 9 macro AUROC, paper's protocol: " + _sets(SETS),
              "per-fold macro, paper's protocol", "primary protocol (grouped folds)",
              "per-fold macro, primary", "Table III SVM accuracy (primary)",
              "Table III share of nothing", "Table III most frequent class"]  # fmt: skip
    policy = info.get("quality_policy", "strict")
    blocks = [(f"{policy} (this model)", info["lake"]["training_rows"], metrics)]
    other = metrics.get("other_quality_policy")
    if other:
        blocks.append((other["quality_policy"], other["training_rows"], other))
    rows = []
    for name, n, block in blocks:
        if "error" in block:
            rows.append([name, str(n), f"not evaluated: {block['error']}", *["-"] * 6])
            continue
        paper, primary = block["paper_protocol"]["valid_labels"], block["valid_labels"]
        canonical = block["canonical"]
        rows.append([
            name,
            str(n) + (" (the same rows)" if block.get("same_rows") else ""),
            _sets(f"{paper[s]['macro_auroc']:.2f}" for s in SETS),
            _sets(_fold_macro(paper[s]) for s in SETS),
            _sets(f"{primary[s]['macro_auroc']:.2f}" for s in SETS),
            _sets(_fold_macro(primary[s]) for s in SETS),
            _sets(f"{canonical[s]['svm']:.2f}" for s in SETS),
            f"{canonical['effects']['nothing_share']:.2f}",
            f"{canonical['effects']['most_common']:.2f}",
        ])  # fmt: skip
    rows.append(["published (the paper's Fig. 9, Table III)", "448",
                 _sets(_fmt(PAPER_MACRO_AUROC[s]) for s in SETS), "-", "-", "-",
                 _sets(_fmt(PAPER_CANONICAL["svm"][s]) for s in SETS), "0.33", "0.33"])  # fmt: skip
    return header, rows


def policy_table(info: dict, metrics: dict) -> str:
    return md_table(*policy_rows(info, metrics))


def canonical_table(metrics: dict) -> str:
    return md_table(*canonical_rows(metrics))


def valid_table(metrics: dict) -> str:
    return md_table(*valid_rows(metrics))


def protocol_table(metrics: dict) -> str:
    return md_table(*protocol_rows(metrics))


SIMULATED_BANNER = (
    "Labels from the simulated crowd. These labels come from affordlake's simulated crowd"
    " (source = simulated), so every number here measures a property of the crowd model,"
    " not of people."
)


ACTIVE_BIAS = (
    "Answers chosen by a strategy other than random are not a random sample of episodes: the cross-validated"
    " scores here are computed on them and are biased, by an amount and in a direction"
    " they cannot show (sampling bias; Dasgupta & Hsu, ICML 2008). Judge this model on a held-out set of episodes"
    " no strategy could pick (`survey next --held-out`), as `benchmarks/bench_active.py` does."
)


def selection_line(info: dict) -> str:
    """Which strategy chose the training answers' episodes, and the bias warning where it applies.

    Models trained before ``answer_selection`` was recorded say nothing.
    """
    counts = info.get("answer_selection")
    if not counts:
        return ""
    parts = [
        f"{n} by `{s}`" if s != "none" else f"{n} not chosen by `survey next`"
        for s, n in counts.items()
    ]
    line = "Episodes of the training answers chosen: " + ", ".join(parts) + "."
    active = sum(n for s, n in counts.items() if s not in ("none", "random"))
    return f"{line} {ACTIVE_BIAS}" if active else line


# The model card's license: the data's (release build's default), which the model derives from.
MODEL_LICENSE = "cc-by-4.0"


def hub_metadata(info: dict, metrics: dict) -> str:
    """The Hugging Face Hub's YAML front matter (huggingface_hub's ModelCardData, as skops
    writes it): sklearn/skops tags and a model-index of the macro AUROCs per protocol."""
    from huggingface_hub import EvalResult, ModelCardData

    lake = info["lake"]
    results = [
        EvalResult(
            task_type="tabular-classification",
            dataset_type="affordlake-lake",
            dataset_name=f"{lake['path']} (snapshot {lake['snapshot_id']})",
            metric_type="roc_auc",
            metric_name=f"macro AUROC, {name} features, {title}",
            metric_value=block[name]["macro_auroc"],
        )
        for title, block in protocol_blocks(metrics)
        for name in SETS
    ]
    data = ModelCardData(
        model_name=f"affordlake labeling functions ({info.get('action_type', 'line')} actions)",
        library_name="sklearn",
        license=MODEL_LICENSE,
        language=["en"],
        pipeline_tag="tabular-classification",
        tags=["sklearn", "skops", "tabular-classification", "robotics", "affordance"],
        metrics=["roc_auc"],
        eval_results=results,
    )
    return f"---\n{data.to_yaml()}\n---\n"


def model_card(info: dict, metrics: dict) -> str:
    lake = info["lake"]
    params = info["params"]
    simulated = "simulated" in info.get("label_sources", [])
    banner = f"> **{SIMULATED_BANNER}**\n\n" if simulated else ""
    svm = params["svm"]
    return f"""{hub_metadata(info, metrics)}# Labeled affordance model

{banner}Labeling functions P(label | action, effect) trained by `affordlake train`
after Sections III-D, V-C and V-D of the paper.

## What it is
- One binary C-SVM per valid label (RBF kernel, gamma = {svm["gamma"]}, C = {svm["C"]},
  inputs standardised to mean 0 and variance 1 as in the paper's Sec. V-C: a
  StandardScaler in the model's Pipeline), for each feature set: actions (the
  `{info.get("action_type", "line")}` primitive's {len(info["features"]["actions"])}:
  {", ".join(info["features"]["actions"])}; in the
  `{info.get("action_frame", "centroid")}` action frame), effects (7), combined
  ({len(info["features"]["combined"])});
  calibrated to probabilities
  (sigmoid on out-of-fold decision values, `CalibratedClassifierCV(ensemble=False)`).
  Estimator: `{info["estimator"]}` (exact SVC up to {svm["nystroem_above"]} rows to fit,
  counted after an episode's answers are collapsed to one weighted row per label value,
  then Nystroem with {svm["nystroem_components"]} components + ridge classifier).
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
- {selection_line(info) or "Episodes chosen: not recorded (a model trained before issue 20)."}
- Seed {info["seed"]}; {params["n_splits"]}-fold CV; {params["n_permutations"]}
  permutations per p-value, each moving whole answer sets between episodes (smallest
  p = {1 / (params["n_permutations"] + 1):.3f}).

## Valid-label prediction (Fig. 9)
Macro AUROC under each protocol, with 95% intervals from a bootstrap over episodes;
the paper's protocol is Sec. V-C exactly (standardised inputs, gamma = 2, C = 1,
4 stratified folds over answers), the primary the same with folds grouped by episode.

{protocol_table(metrics)}

Per label, primary protocol: AUROC from pooled out-of-fold decision values (± sd of
the per-fold AUROCs; permutation p-value), the paper's protocol in brackets.

{valid_table(metrics)}

## Canonical-label prediction (Table III)
Out-of-fold accuracy, grouped folds; the paper's value in brackets.

{canonical_table(metrics)}

## Under each quality policy
Trained on the answers quality policy `{info.get("quality_policy", "strict")}` keeps
(`paper`: Sec. IV-C's checks, the source's flags and the 10-answer cap; `strict`: also
drops an answer whose canonical label is not among its ticked labels). The other
policy's numbers come from the same labels and folds, without p-values.

{policy_table(info, metrics)}

## Limits
- The model knows only the objects, actions and effects of this lake; an action far
  outside the sampled boxes is an extrapolation.
- Grouped and ungrouped folds differ because one episode has several answers with the
  same features: ungrouped folds let a model recall a test episode's training copies.
"""
