"""``report``: the results on one page, HTML (self-contained) and Markdown.

The dataset summary, Table II, Figs. 5-8 (the label queries' figures,
``queries.plots``), Fig. 9 and Tables III from the model's metrics, each
beside the paper's published value where there is one. The HTML carries its
figures inline as data URIs and loads nothing from the network; the Markdown
links the same figures as files in ``figures/``. When the labels come from
the simulated crowd, both open with a banner saying so.
"""

from __future__ import annotations

import base64
import html
import json
import tempfile
from pathlib import Path

from affordlake.atomic import atomic_path, write_text
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.models.card import (
    SIMULATED_BANNER,
    canonical_rows,
    md_table,
    policy_rows,
    protocol_rows,
    selection_line,
    valid_rows,
)
from affordlake.models.figures import roc_figure
from affordlake.models.predict import check_vocabulary, load_model
from affordlake.queries.plots import write_plots
from affordlake.queries.runner import run_query, run_sql
from affordlake.schemas.quality_policy import STRICT, check_quality_policy
from affordlake.sim_logger.reader import read_episode
from affordlake.survey.image_cues import image_cues
from affordlake.tables import lake_state, read_table

# Table II of the paper (percentages of responses).
PAPER_TABLE_II = {
    ("total", "all"): "448 responses, 319 participants",
    ("sex", "female"): "51.3%",
    ("sex", "male"): "47.8%",
    ("robot_familiarity", "never"): "80.3% (360)",
    ("robot_familiarity", "lt10"): "12.3% (55)",
    ("robot_familiarity", "gt10"): "7.3% (33)",
    ("english_first", "yes"): "95.1% (426)",
    ("english_first", "no"): "4.9% (22)",
}
FIGURES = (
    ("label_frequencies", "Fig. 5: label frequencies (freeform, canonical, valid)"),
    ("cooccurrence", "Fig. 6: co-occurrence of valid labels"),
    ("cp_matrix", "Fig. 7: conditional-probability matrix"),
    ("hierarchy", "Fig. 8: label hierarchies at two CP thresholds"),
    ("fig9_roc_paper_protocol", "Fig. 9, the paper's protocol (standardised, ungrouped folds)"),
    ("fig9_roc", "Fig. 9, primary protocol (standardised, folds grouped by episode)"),
)
FIG9_CURVES = (
    "Black: the macro average of the labels' pooled out-of-fold curves; purple dash-dot:"
    " the per-fold macro average (the paper's 'k-fold macro-average curves': per fold the"
    " labels' curves averaged on one FPR grid, then the folds), ± 1 sd over folds shaded."
)
PAPER_NOTES = {
    "label_frequencies": "Paper: 57% of responses gave at most one valid label.",
    "cp_matrix": "Paper (Fig. 7): 93% of the responses that list knock also list touch,"
    " P(touch | knock) = 0.93; in this project's notation CP(a, b) = P(a | b) that is"
    " CP(touch, knock), the cell a = touch, b = knock.",
    "fig9_roc_paper_protocol": "Paper: macro AUROC effects 0.87, actions 0.65. " + FIG9_CURVES,
    "fig9_roc": FIG9_CURVES,
}
# The paper's figures for the dataset fidelity table (Table III's "most common").
PAPER_OUTCOMES = {"nothing_share": "0.33"}
# What the simulated crowd perceives (survey/perception.py, survey/crowd_model.py).
SIMULATED_LIMITS = (
    "With source = simulated, the labels are what affordlake's simulated crowd perceives"
    " (responses.crowd_version): version image sees the object change only where its"
    " pixels moved in the video and the arm did not hide them (survey/image_cues.py), then"
    " reads the kind of change from the logged motion; version logged perceived the logged"
    " cues alone (survey/perception.py: contact, travel, tilt, turn, speed, how long the"
    " hand followed the object, the gripper's gap). Both use thresholds drawn per"
    " simulated person (survey/crowd_model.py). So the comparison of effects and"
    " actions measures how well each feature set predicts those cues, which are mostly"
    " functions of the effect: it says the pipeline can recover a labeling function that"
    " is there, not that people perceive affordances through effects. What would change"
    " with people: labels from what a video shows (occlusion, camera angle, frame rate) and"
    ' not from exact poses; words a rule does not produce ("failed to pick up"); per-'
    "person vocabulary and attention, which the crowd draws from a few fixed distributions;"
    " disagreement that follows the episode rather than independent noise; and base rates"
    " of nothing and miss that the crowd's constants set."
)


def _dataset_rows(lake: Lake, info: dict, policy: str) -> tuple[list[str], list[list[str]]]:

    per_object = run_sql(
        lake.root,
        "SELECT e.object_id, count(DISTINCT e.episode_id) AS episodes, count(r.response_id)"
        " AS responses FROM episodes e LEFT JOIN judged_responses($policy) r"
        " ON r.episode_id = e.episode_id AND r.passes GROUP BY e.object_id ORDER BY e.object_id",
        {"policy": policy},
    ).to_pylist()
    rows = [[r["object_id"], str(r["episodes"]), str(r["responses"])] for r in per_object]
    rows.append(
        [
            "all (trained on)",
            str(info["lake"]["training_episodes"]),
            str(info["lake"]["training_rows"]),
        ]
    )
    return ["object", "episodes", f"responses (passed, policy {policy})"], rows


def _quality_rows(lake: Lake) -> tuple[list[str], list[list[str]]]:
    """The quality_checks query: what each policy keeps and which rule drops the rest."""
    rows = [
        [
            r["policy"],
            r["rule"],
            str(r["answers"]),
            "-" if r["share"] is None else f"{r['share']:.3f}",
        ]
        for r in run_query(lake, "quality_checks").to_pylist()
    ]
    return ["quality policy", "kept, or dropped by", "answers", "share"], rows


def _table_ii_rows(lake: Lake, policy: str) -> tuple[list[str], list[list[str]]]:

    rows = []
    for r in run_query(lake, "participant_stats", {"quality_policy": policy}).to_pylist():
        key = (r["metric"], r["value"])
        if key == ("total", "all"):
            ours = f"{r['responses']} responses, {r['participants']} participants"
        else:
            ours = f"{r['responses_pct']}% ({r['responses']})"
        rows.append([r["metric"], r["value"], ours, PAPER_TABLE_II.get(key, "-")])
    return ["metric", "value", "this lake", "paper"], rows


def _fidelity_rows(lake: Lake, policy: str) -> tuple[list[str], list[list[str]]]:
    """The episode_outcomes query, per object and overall, beside the paper where it has a figure."""

    def share(v) -> str:
        return "-" if v is None else f"{v:.2f}"

    header = ["action frame", "action type", "object", "episodes", "contact", "moved > 1 cm",
              "tipped > 45°", "visible ≥ 2 px (bound)", "visible ≥ 5 px",
              "answers", "canonical nothing (paper)", "canonical miss"]  # fmt: skip
    visible = _visible_shares(lake)
    rows = []
    for r in run_query(lake, "episode_outcomes", {"quality_policy": policy}).to_pylist():
        paper = PAPER_OUTCOMES["nothing_share"] if r["object_id"] == "all" else "-"
        two, five = visible.get((r["action_frame"], r["action_type"], r["object_id"]), (None,) * 2)
        bound = f" ({VISIBLE_BOUND})" if r["object_id"] == "all" else ""
        rows.append(
            [
                r["action_frame"],
                r["action_type"],
                r["object_id"],
                str(r["episodes"]),
                share(r["contact_share"]),
                share(r["moved_share"]),
                share(r["tipped_share"]),
                share(two) + bound,
                share(five),
                str(r["answers"]),
                f"{share(r['nothing_share'])} ({paper})",
                share(r["miss_share"]),
            ]
        )
    return header, rows


# Table III's "nothing" at 0.33 bounds the share of episodes with a visible effect:
# an answer on an episode whose object visibly moved is not "nothing", so
# share(nothing) <= 1 - share(visible), i.e. visible <= 1 - 0.33 = 0.67 (equality
# when every answer on an episode with no visible change is "nothing", none "miss").
VISIBLE_BOUND = "≤ 0.67"


def _visible_shares(lake: Lake) -> dict[tuple[str, str, str], tuple[float, float]]:
    """{(frame, type, object or 'all'): shares of episodes whose object moved >= 2 / 5 px
    visibly in the video (survey/image_cues.py, from each MCAP)."""

    episodes = run_sql(
        lake.root,
        "SELECT object_id, action_frame(sim_params) AS frame, action_type, mcap_path"
        " FROM episodes ORDER BY episode_id",
    ).to_pylist()
    groups: dict[tuple[str, str, str], list[float]] = {}
    for e in episodes:
        path = lake.root / e["mcap_path"]
        if not path.is_file():
            continue
        px = image_cues(read_episode(path)).visible_px
        for obj in (e["object_id"], "all"):
            groups.setdefault((e["frame"], e["action_type"], obj), []).append(px)
    return {
        k: (sum(v >= 2 for v in px) / len(px), sum(v >= 5 for v in px) / len(px))
        for k, px in groups.items()
    }


def _figures(lake: Lake, metrics: dict, folder: Path, policy: str) -> dict[str, Path]:
    """Every figure as PNG in ``folder``: Figs. 5-8 from the queries, Fig. 9 from the metrics."""
    import matplotlib.pyplot as plt

    written = write_plots(lake, "all", folder, {"quality_policy": policy})
    paths = {p.stem: p for p in written if p.suffix == ".png"}
    for stem, valid, title in (
        (
            "fig9_roc",
            metrics["valid_labels"],
            "Valid-label SVMs, standardised, folds grouped by episode",
        ),
        (
            "fig9_roc_paper_protocol",
            metrics["paper_protocol"]["valid_labels"],
            "Valid-label SVMs, the paper's protocol (standardised, ungrouped folds)",
        ),
    ):
        fig = roc_figure(valid, title)
        target = folder / f"{stem}.png"
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        plt.close(fig)
        paths[stem] = target
    return paths


def _html_table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


STYLE = """
body { font-family: sans-serif; max-width: 1200px; margin: 2em auto; color: #222; }
.banner { background: #fff3cd; border: 2px solid #e0a800; padding: 1em; font-weight: bold; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.3em 0.6em; text-align: left; }
th { background: #eee; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
.note { color: #555; font-style: italic; }
"""


SECTION_NOTES = {
    "Quality checks": "Which answers count (schemas/quality_policy.py). The paper (Sec. V-A)"
    " discards 'responses that failed the quality checks described in Section IV-C': US"
    " workers with an 85%+ MTurk approval rating (the platform's qualifications, applied"
    " before a worker sees a task; here the source's own flags stand for them) and 'a"
    " maximum of 10 surveys' per participant (ingest flags the answers after the 10th)."
    " Policy paper applies exactly those; strict also drops an answer whose canonical"
    " label is not among its ticked labels, a rule of this project, not of the paper.",
    "Headline numbers under each quality policy": "Fig. 9 macro AUROC (feature sets"
    " actions / effects / combined; pooled, and per fold mean ± sd) and Table III (out-of-fold"
    " accuracy of the multiclass SVM, primary protocol; baselines from the evaluated answers)"
    " for the answers each policy keeps, on the same modelled and canonical labels. The"
    " other policy's row is computed at train time without p-values. Every other number"
    " in this report uses the policy named in the provenance line.",
    "Dataset fidelity": "What the episodes did to the objects (query episode_outcomes),"
    " per object and overall. The paper gives no contact shares; Sec. IV-A chose the"
    " volumes so the robot 'will often touch the object by the end of the action'. Its"
    " Table III puts the canonical 'nothing' share at 0.33. Contact: a normal force over"
    " 0.01 N (schemas/contact.py). Visible: the object's hull vertices projected through"
    " the logged camera moved at least 2 / 5 px in the 320x240 video and were not hidden by"
    " the arm (survey/image_cues.py). The bound: an answer on an episode whose object"
    " visibly moved is not 'nothing', so share(nothing) <= 1 - share(visible), and the"
    " paper's 0.33 allows at most 0.67 of episodes a visible effect (exactly 0.67 only if"
    " every answer on the others is 'nothing' and none 'miss').",
    "Valid-label prediction (Fig. 9) under each protocol": "Macro AUROC (mean over the"
    " modelled labels of the pooled out-of-fold AUROC) with a 95% interval from 1,000"
    " bootstrap resamples of episodes; then effects minus actions with its paired"
    " interval; the last column is the paper's 'k-fold macro-average': per fold, the"
    " mean over labels of the fold's AUROC (its curve: the labels' fold ROC curves"
    " averaged on a common FPR grid), mean ± sd over the 4 folds. The paper's protocol is Sec. V-C as written: inputs scaled to mean"
    " 0 and variance 1 (fitted on the training folds), RBF gamma = 2, C = 1, 4 stratified"
    " folds over answers. The primary protocol groups the folds by episode: an episode's"
    " several answers share one feature vector, so ungrouped folds put a test answer's"
    " copies in the training folds. raw_units: no scaling (metres, quaternion"
    " components); tuned_gamma: gamma chosen by an inner CV.",
    "Valid-label prediction per label (primary protocol)": "Pooled out-of-fold AUROC ±"
    " sd of the per-fold AUROCs, permutation p-value; [the paper's protocol]. 'below"
    " chance' flags an AUROC under 0.5.",
    "Canonical-label prediction (Table III, accuracy)": "Out-of-fold accuracy over the"
    " responses whose canonical label is one of the top canonical labels, primary"
    " protocol (standardised inputs, folds grouped by episode); the paper's value in"
    " brackets.",
}


class _Page:
    """The report written twice at once, as Markdown and as one self-contained HTML page."""

    def __init__(self, title: str) -> None:
        self.md = [f"# {title}", ""]
        self.html = [
            f"<!doctype html><html><head><meta charset='utf-8'><title>{title}</title>",
            f"<style>{STYLE}</style></head><body><h1>{title}</h1>",
        ]

    def banner(self, text: str, id_: str | None = None, bold: bool = False) -> None:
        self.md += [f"> **{text}**" if bold else f"> {text}", ""]
        ident = f" id='{id_}'" if id_ else ""
        self.html.append(f"<p class='banner'{ident}>{html.escape(text)}</p>")

    def paragraph(self, text: str, css: str | None = None) -> None:
        self.md += [text, ""]
        self.html.append(f"<p class='{css}'>" if css else "<p>")
        self.html[-1] += f"{html.escape(text)}</p>"

    def heading(self, title: str, id_: str | None = None) -> None:
        self.md += [f"## {title}", ""]
        ident = f" id='{id_}'" if id_ else ""
        self.html.append(f"<h2{ident}>{html.escape(title)}</h2>")

    def table(self, header: list[str], rows: list[list[str]]) -> None:
        self.md += [md_table(header, rows), ""]
        self.html.append(_html_table(header, rows))

    def figure(self, stem: str, caption: str, note: str, png: bytes) -> None:
        self.md += [f"### {caption}", "", f"![{caption}](figures/{stem}.png)", ""]
        if note:
            self.md += [note, ""]
        uri = "data:image/png;base64," + base64.b64encode(png).decode()
        self.html.append(
            f"<figure data-figure='{stem}'><img alt='{html.escape(caption)}' src='{uri}'>"
            f"<figcaption>{html.escape(caption)}"
            + (f" <span class='note'>{html.escape(note)}</span>" if note else "")
            + "</figcaption></figure>"
        )

    def write(self, out: Path) -> tuple[Path, Path]:
        html_path, md_path = out / "report.html", out / "report.md"
        write_text(html_path, "\n".join([*self.html, "</body></html>"]) + "\n")
        write_text(md_path, "\n".join(self.md) + "\n")
        return html_path, md_path


def write_report(
    lake_root: Path | str,
    model_dir: Path | str,
    out: Path | str,
    quality_policy: str | None = None,
) -> tuple[Path, Path]:
    """Write ``out/report.html`` and ``out/report.md`` (with ``out/figures/``); return both paths.

    ``quality_policy``: the answers the lake's tables and Figs. 5-8 count (None: the
    model's; its Fig. 9 and Table III are always the model's, the other policy's
    headline beside them).
    """

    lake = Lake.of(lake_root)
    model = load_model(model_dir)
    check_vocabulary(model, lake.root)
    metrics = _read_metrics(Path(model_dir) / "metrics.json")
    trained_policy = model.info.get("quality_policy", STRICT)  # before issue 27: strict only
    policy = check_quality_policy(quality_policy or trained_policy)
    out = Path(out)
    state = lake_state(lake)
    sources = sorted(set(read_table(lake, "responses", ["source"]).column("source").to_pylist()))
    simulated = "simulated" in sources
    sections = [
        ("Dataset", _dataset_rows(lake, model.info, policy)),
        ("Quality checks", _quality_rows(lake)),
        ("Dataset fidelity", _fidelity_rows(lake, policy)),
        ("Participants (Table II)", _table_ii_rows(lake, policy)),
        ("Headline numbers under each quality policy", policy_rows(model.info, metrics)),
        ("Valid-label prediction (Fig. 9) under each protocol", protocol_rows(metrics)),
        ("Valid-label prediction per label (primary protocol)", valid_rows(metrics)),
        ("Canonical-label prediction (Table III, accuracy)", canonical_rows(metrics)),
    ]
    pngs = _write_figures(lake, metrics, out / "figures", policy)
    page = _Page("affordlake results report")
    if simulated:
        page.banner(SIMULATED_BANNER, "simulated-banner", bold=True)
    if state.snapshot_id != model.lake_state.snapshot_id:
        page.banner(
            "The lake has changed since the model was trained: retrain for current numbers."
        )
    page.paragraph(_provenance(lake, state, model, sources, policy))
    for title, (header, rows) in sections:
        page.heading(title)
        if title in SECTION_NOTES:
            page.paragraph(SECTION_NOTES[title], css="note")
        page.table(header, rows)
    if simulated:
        page.heading("What simulated labels can and cannot show", "simulated-limits")
        page.paragraph(SIMULATED_LIMITS)
    page.heading("Figures")
    for stem, caption in FIGURES:
        page.figure(stem, caption, PAPER_NOTES.get(stem, ""), pngs[stem])
    return page.write(out)


def _read_metrics(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise AffordlakeError(f"{path}: cannot read ({exc})") from None


def _provenance(lake: Lake, state, model, sources: list[str], policy: str) -> str:
    """Which lake state, which model and which quality policy the numbers come from."""
    info = model.info
    trained = info.get("quality_policy", STRICT)
    text = (
        f"Lake {lake.root} at {state.describe()};"
        f" model trained at snapshot {model.lake_state.snapshot_id} on {info['lake']['training_rows']}"
        f" responses to {info.get('action_type', 'line')} episodes (rows sha256 {info['lake']['training_rows_sha256'][:16]}...), seed {info['seed']}."
        f" Label sources: {', '.join(sources) or 'none'}."
        f" Quality policy: Fig. 9, Table III and the per-label tables use the model's, {trained};"
        f" the dataset, fidelity and participant tables and Figs. 5-8 use {policy};"
        " the headline table shows both."
    )
    chosen = selection_line(info)
    return f"{text} {chosen}" if chosen else text


def _write_figures(lake: Lake, metrics: dict, folder: Path, policy: str) -> dict[str, bytes]:
    """The report's figures as PNG files in ``folder``; their bytes, for the HTML page."""
    pngs = {}
    with tempfile.TemporaryDirectory() as tmp:
        figs = _figures(lake, metrics, Path(tmp), policy)
        folder.mkdir(parents=True, exist_ok=True)
        for stem, path in figs.items():
            pngs[stem] = path.read_bytes()
            with atomic_path(folder / f"{stem}.png") as t:
                t.write_bytes(pngs[stem])
    return pngs
