"""Croissant's RAI fields (Croissant RAI 1.0), computed from the release's own tables.

Nothing here is a number written by hand: agreement, counts, the collection
timeframe and the missing values are taken from the tables the release ships,
so the same lake and arguments give the same fields, and a ``--where`` subset
describes itself rather than the whole lake.
"""

from __future__ import annotations

import statistics
from collections import Counter
from dataclasses import dataclass

import duckdb
import pyarrow as pa
import pyarrow.compute as pc

from affordlake.queries.connection import add_quality
from affordlake.survey.agreement import (
    MIN_FOR_ALPHA,
    MIN_FOR_DAWID_SKENE,
    AgreementReport,
    agreement,
    passing_answers,
)

# Croissant RAI 1.0 (mlcommons/croissant docs/croissant-rai-spec.md), the recommended
# values of rai:dataCollectionType; only these are used.
COLLECTION_TYPES = (
    "Surveys",
    "Secondary Data analysis",
    "Physical data collection",
    "Direct measurement",
    "Document analysis",
    "Manual Human Curator",
    "Software Collection",
    "Experiments",
    "Web Scraping",
    "Web API",
    "Focus groups",
    "Self-reporting",
    "Customer feedback data",
    "User-generated content data",
    "Passive Data Collection",
    "Others",
)
# The episodes: randomised trials of an action (Experiments), logged by the simulator.
EPISODE_COLLECTION_TYPES = ("Experiments", "Software Collection")
# What each responses.source adds: people answer a questionnaire; the simulated crowd is a
# program, so its labels are collected by software, not asked of anyone.
SOURCE_COLLECTION_TYPES = {
    "simulated": "Software Collection",
    "web": "Surveys",
    "mturk": "Surveys",
    "in_the_wild": "Surveys",
}
# What each responses.source means for the RAI fields: the platform and how its labels came.
PLATFORMS = {
    "simulated": "affordlake survey simulate (a simulated crowd: a program, not people)",
    "web": "affordlake web survey",
    "mturk": "Amazon Mechanical Turk",
    "in_the_wild": "in person, next to the robot (in the wild)",
}
PEOPLE_PROTOCOL = (
    'People watch an episode video and tick every sentence that is true ("The robot pushed the'
    ' object"), choose the most specific one, and may complete "The robot ___ the object"'
    " freely; attention and consistency checks mark passed_quality_checks."
)
SIMULATED_PROTOCOL = (
    "A simulated crowd (affordlake survey simulate) answers the survey's questions from a"
    " model of perception of each episode's effect: no person labelled these responses"
    " (source = simulated)."
)
DEMOGRAPHICS = ("robot_familiarity", "sex", "english_first")


@dataclass(frozen=True)
class RaiInputs:
    """What the RAI fields are computed from: the release's tables and the build's arguments."""

    tables: dict[str, pa.Table]
    version: str
    maintainers: tuple[str, ...] = ()
    crowd_versions: tuple[str, ...] = ()  # affordlake versions that made the simulated answers


def rai_fields(inputs: RaiInputs) -> dict[str, object]:
    """Every RAI 1.0 field the release can state truthfully, keyed as croissant.json has them."""
    tables = inputs.tables
    responses = tables["responses"]
    sources = dict(sorted(Counter(responses["source"].to_pylist()).items()))
    simulated = sources.get("simulated", 0)
    people = responses.num_rows - simulated
    protocol = ([PEOPLE_PROTOCOL] if people else []) + ([SIMULATED_PROTOCOL] if simulated else [])
    counts = ", ".join(f"{n} {s}" for s, n in sources.items()) or "no responses"
    timeframe = collection_timeframe(tables)
    return {
        "rai:dataCollection": _collection(tables["episodes"].num_rows, sources),
        "rai:dataCollectionType": collection_types(sources),
        "rai:dataCollectionRawData": "The raw data are the episodes' MCAP logs (data/episodes:"
        " poses, contacts, joint states, video), released whole; the Parquet tables are derived"
        " from them and from the answers. Raw survey input (answer files, the survey database,"
        " rejected_responses) is not released: it can hold raw worker ids.",
        # The spec's name, and mlcroissant 1.1's spelling of it (it reads only ...TimeFrame).
        "rai:dataCollectionTimeframe": timeframe,
        "rai:dataCollectionTimeFrame": timeframe,
        "rai:dataCollectionMissingData": missing_data(tables),
        "rai:dataImputationProtocol": "None: no value is imputed, a missing value stays null"
        " (see rai:dataCollectionMissingData). Two documented defaults at ingest:"
        " passed_quality_checks is true where an input file leaves it out, and valid_labels is"
        " empty where none was ticked (an answer the seed paper counts).",
        "rai:dataPreprocessingProtocol": _preprocessing(),
        "rai:dataManipulationProtocol": manipulation(tables),
        "rai:dataAnnotationProtocol": " ".join(protocol or ["No labels: no responses."])
        + f" Responses by source: {counts}.",
        "rai:dataAnnotationPlatform": [PLATFORMS.get(s, s) for s in sources],
        "rai:dataAnnotationAnalysis": annotation_analysis(tables),
        "rai:annotationsPerItem": annotations_per_item(tables),
        "rai:annotatorDemographics": annotator_demographics(tables),
        "rai:machineAnnotationTools": _machine_tools(simulated, inputs.crowd_versions),
        "rai:dataReleaseMaintenancePlan": maintenance_plan(inputs.version, inputs.maintainers),
        "rai:dataLimitations": "Simulated physics and a stand-in robot (Panda, not the paper's"
        " Jaco); procedural objects approximate the YCB shapes"
        + ("; simulated-crowd labels are not human judgements." if simulated else "."),
        "rai:dataBiases": "Actions are drawn from one action space per the seed paper; label"
        " frequencies follow that distribution, not everyday manipulation.",
        "rai:personalSensitiveInformation": "None: participant ids are pseudonyms; no raw worker"
        " id, pseudonym key or survey database is released.",
        "rai:dataUseCases": "Learning labelled affordance models P(label | action, effect);"
        " label co-occurrence and hierarchy studies; testing robotics data pipelines.",
    }


def collection_types(sources: dict[str, int]) -> list[str]:
    """The spec's values that apply, in the spec's order: the episodes', then each source's."""
    used = set(EPISODE_COLLECTION_TYPES) | {SOURCE_COLLECTION_TYPES[s] for s in sources}
    return [t for t in COLLECTION_TYPES if t in used]


def _collection(episodes: int, sources: dict[str, int]) -> str:
    text = (
        f"{episodes} episodes simulated in PyBullet (Experiments, Software Collection): a"
        " Franka Panda arm makes a random straight-line motion at a YCB object; poses, contacts"
        " and video are logged per episode (MCAP)."
    )
    people = sum(n for s, n in sources.items() if s != "simulated")
    if people:
        via = ", ".join(PLATFORMS.get(s, s) for s in sources if s != "simulated")
        text += f" {people} answers from people ({via}): Surveys."
    if sources.get("simulated"):
        text += (
            f" {sources['simulated']} answers from a simulated crowd, a program standing in for"
            " people: Software Collection, not a survey of anyone. Their submitted_at is the"
            " simulated crowd's fixed clock (survey/crowd.py), not when they were made, and it"
            " counts in rai:dataCollectionTimeframe like any other."
        )
    return text


def _iso(value) -> str:
    return value.isoformat().replace("+00:00", "Z")


def collection_timeframe(tables: dict[str, pa.Table]) -> list[str]:
    """[start, end] (ISO 8601, UTC) over episodes.created_at (when each episode row was
    ingested) and responses.submitted_at (when each answer was submitted); [] when empty."""
    times = []
    for table, column in (("episodes", "created_at"), ("responses", "submitted_at")):
        col = tables[table][column]
        if len(col) - col.null_count:
            bounds = pc.min_max(col)
            times += [bounds["min"].as_py(), bounds["max"].as_py()]
    return [_iso(min(times)), _iso(max(times))] if times else []


def _nulls(table: pa.Table, column: str) -> int:
    return table[column].null_count


def missing_data(tables: dict[str, pa.Table]) -> str:
    """What a null means in each table, with this release's counts."""
    ep, resp, people = tables["episodes"], tables["responses"], tables["participants"]
    answered = set(resp["episode_id"].to_pylist())
    unanswered = sum(e not in answered for e in ep["episode_id"].to_pylist())
    no_freeform = sum(not f for f in resp["freeform"].to_pylist())
    demographics = ", ".join(f"{c} {_nulls(people, c)}" for c in DEMOGRAPHICS)
    return (
        f"episodes ({ep.num_rows}): video_path is null for {_nulls(ep, 'video_path')} (no MP4 in"
        " this release: built with --no-video, or the lake had none); first_contact_s is null"
        f" for {_nulls(ep, 'first_contact_s')} (the robot never touched the object);"
        f" {unanswered} episodes have no answer. responses ({resp.num_rows}): freeform is null"
        f" or empty for {no_freeform} (the sentence is optional); canonical_label is null for"
        f" {_nulls(resp, 'canonical_label')} (allowed for in-the-wild answers only);"
        f" work_time_s is null for {_nulls(resp, 'work_time_s')} (not measured); quality_reason"
        " is null exactly when the answer passed the checks. Answers about no episode"
        " (in-the-wild) are in no release, which picks answers by episode. participants"
        f" ({people.num_rows}): demographics not given (null): {demographics}; sex ="
        " undisclosed is an answer (prefer not to say), not a missing value."
    )


def _preprocessing() -> list[str]:
    return [
        "Episodes: each MCAP log is read back at ingest; the effect (translation, rotation,"
        " tilt, yaw change) and the contact columns are computed from its logged poses and"
        " contacts, and mcap_sha256 ties each row to its file (release build re-checks it).",
        "Responses: every input row is validated at ingest (docs/responses-format.md: source,"
        " participant, episode, labels in the vocabulary, demographics, ISO 8601 time,"
        " duplicates); a row that breaks a rule goes to the lake's rejected_responses, which is"
        " not released. valid_labels is sorted; response_labels has one row per ticked label.",
        "Participant ids are pseudonymised at ingest (ingest/pseudonym.py): a person's platform"
        " id becomes p_ + the first 20 hex digits of HMAC-SHA256 under the lake's secret key"
        " (32 random bytes kept in the lake, never released); a simulated participant's id"
        " becomes s_ + the same under a fixed public key, so it cannot pass for a person's.",
        "Tables are sorted by their key and written as zstd Parquet; episodes.mcap_path and"
        " video_path are rewritten to point into the release.",
    ]


def manipulation(tables: dict[str, pa.Table]) -> str:
    """Quality checks and pseudonymisation, with this release's counts."""
    resp = tables["responses"]
    failed = resp.num_rows - int(pc.sum(resp["passed_quality_checks"]).as_py() or 0)
    reasons = Counter(
        reason.strip()
        for text, ok in zip(
            resp["quality_reason"].to_pylist(),
            resp["passed_quality_checks"].to_pylist(),
            strict=True,
        )
        if not ok
        for reason in (text or "no reason recorded").split(";")
        if reason.strip()
    )
    why = "; ".join(f"{r}: {n}" for r, n in sorted(reasons.items())) or "none"
    ids = Counter(p[:2] for p in tables["participants"]["participant_id"].to_pylist())
    other = sum(n for prefix, n in ids.items() if prefix not in ("p_", "s_"))
    return (
        "Quality checks: passed_quality_checks is false when the video was not watched to the"
        " end, an attention-check episode got a wrong canonical label (then all of that"
        " participant's answers), the participant gave more than 10 answers (the ones after"
        " the 10th), or the canonical label is not among the ticked valid labels (nothing"
        " excepted); the reason is in quality_reason. Failing answers are kept, not deleted;"
        " agreement, majority labels and models use the answers their quality policy keeps"
        " (paper, the default, keeps an answer failing only the last rule; strict drops it)."
        f" In this release {failed} of {resp.num_rows} answers failed ({why})."
        " Pseudonymisation: participant ids are keyed hashes of platform ids (see"
        f" rai:dataPreprocessingProtocol): {ids.get('p_', 0)} people (p_),"
        f" {ids.get('s_', 0)} simulated (s_)"
        + (f", {other} in neither form" if other else "")
        + ". Episodes are picked by release build --where (all when none); only their answers,"
        " the participants who gave them and the objects they use are released."
    )


def _release_answers(tables: dict[str, pa.Table]) -> list[dict]:
    """The released passing answers, read by the same SQL as ``survey agreement``."""
    con = duckdb.connect(":memory:")
    con.register("responses", tables["responses"])
    con.register("response_labels", tables["response_labels"])
    add_quality(con)
    return passing_answers(con)


def _labels(tables: dict[str, pa.Table]) -> list[str]:
    """The vocabulary in survey order (ties in the majority vote go to the earlier label)."""
    rows = sorted(tables["labels"].to_pylist(), key=lambda r: r["label_order"])
    return [r["label_id"] for r in rows]


def _fmt(value: float | None) -> str:
    return "undefined (one value only)" if value is None else f"{value:.4f}"


def _canonical_alpha(report: AgreementReport) -> str:
    if not report.episodes:
        return f"not computed (no episode has >= {MIN_FOR_ALPHA} passing answers)"
    return _fmt(report.alpha_canonical)


def annotation_analysis(tables: dict[str, pa.Table]) -> list[str]:
    """Krippendorff's alpha and Dawid-Skene on the released passing answers (survey/agreement.py),
    and how the episode-level labels relate to the individual answers."""
    rows = _release_answers(tables)
    if not rows:
        return ["No agreement computed: the release has no passing answer with a canonical label."]
    labels = _labels(tables)
    report = agreement(rows, labels)
    out = [
        f"Krippendorff's alpha (nominal) on the canonical label = {_canonical_alpha(report)},"
        f" over the {report.episodes} episodes with >= {MIN_FOR_ALPHA} of the"
        f" {report.responses} passing answers (survey/agreement.py, the krippendorff package;"
        " `affordlake survey agreement` on the same answers gives the same number).",
        "Krippendorff's alpha (nominal) per valid label, ticked or not: "
        + ", ".join(f"{lb} {_fmt(a)}" for lb, a in report.alpha_valid.items())
        + ".",
    ]
    sources = sorted(report.sources)
    if len(sources) > 1:  # people and a simulated crowd do not agree alike: each on its own
        by_source = [
            f"{s} {_canonical_alpha(agreement([r for r in rows if r['source'] == s], labels))}"
            for s in sources
        ]
        out.append("Alpha on the canonical label per source: " + ", ".join(by_source) + ".")
    eps = report.per_episode
    with_ds = [e for e in eps if e.dawid_skene is not None]
    if with_ds:
        same = sum(e.dawid_skene == e.majority for e in with_ds)
        out.append(
            f"Dawid-Skene (1979, EM; survey/dawid_skene.py) over the {len(with_ds)} episodes with"
            f" >= {MIN_FOR_DAWID_SKENE} passing answers: its label equals the majority canonical"
            f" label on {same} of them; mean posterior of its label"
            f" {statistics.fmean(e.dawid_skene_p for e in with_ds):.4f}."
        )
    else:
        out.append(
            f"Dawid-Skene not computed: no episode has >= {MIN_FOR_DAWID_SKENE} passing answers."
        )
    ties = sum(e.tie for e in eps)
    out.append(
        "From answers to labels: an episode's label (queries/episode_labels.sql) is the canonical"
        " label most of its passing answers chose (ties: the earlier label in survey order), and"
        " its valid labels are those ticked by more than half of them; individual answers stay"
        f" unchanged in responses and response_labels. Over the {len(eps)} episodes with a"
        f" passing answer, the majority label has a mean share of"
        f" {statistics.fmean(e.majority_share for e in eps):.4f} of the answers; {ties} are ties."
    )
    return out


def annotations_per_item(tables: dict[str, pa.Table]) -> str:
    """Answers per episode (every released episode, 0 included): min, median, max."""
    resp = tables["responses"]
    episode_ids = tables["episodes"]["episode_id"].to_pylist()

    def spread(rows: list[str]) -> str:
        n = Counter(rows)
        per = [n.get(e, 0) for e in episode_ids] or [0]
        return f"min {min(per)}, median {statistics.median(per):g}, max {max(per)}"

    passing = [
        e
        for e, ok in zip(
            resp["episode_id"].to_pylist(), resp["passed_quality_checks"].to_pylist(), strict=True
        )
        if ok
    ]
    return (
        f"Answers per episode over {len(episode_ids)} episodes:"
        f" {spread(resp['episode_id'].to_pylist())}; passing the quality checks: {spread(passing)}."
    )


def annotator_demographics(tables: dict[str, pa.Table]) -> list[str]:
    """The participants' self-reported answers (paper Table II), counted per participant,
    people and the simulated crowd apart."""
    resp, people = tables["responses"], tables["participants"]
    simulated_ids = {
        p
        for p, s in zip(resp["participant_id"].to_pylist(), resp["source"].to_pylist(), strict=True)
        if s == "simulated"
    }
    human_ids = set(resp["participant_id"].to_pylist()) - simulated_ids
    rows = people.to_pylist()
    out = []
    for group, ids, note in (
        ("people", human_ids, "self-reported (nullable)"),
        ("simulated participants", simulated_ids, "drawn by the simulated crowd, not people"),
    ):
        members = [r for r in rows if r["participant_id"] in ids]
        if not members:
            continue
        parts = []
        for column in DEMOGRAPHICS:
            n = Counter(r[column] for r in members)
            parts.append(
                f"{column}: "
                + ", ".join(
                    f"{'not given' if v is None else v} {k}"
                    for v, k in sorted(n.items(), key=lambda item: str(item[0]))
                )
            )
        out.append(f"{len(members)} {group}, {note}; " + "; ".join(parts) + ".")
    if not human_ids:
        out.insert(0, "None: no person annotated this release.")
    return out


def _answer(value) -> str:
    """A demographic answer as the forms spell it (booleans yes/no; null: not given)."""
    if value is None:
        return "not given"
    if isinstance(value, bool):
        return "yes" if value else "no"
    return str(value)


def _machine_tools(simulated: int, versions: tuple[str, ...]) -> list[str]:
    if not simulated:
        return []
    made_by = (
        f"affordlake {', '.join(versions)} (ingest_batches.software_version of its answers'"
        " batches)"
        if versions
        else "version not recorded in the lake"
    )
    return [f"{PLATFORMS['simulated']}: {simulated} answers; {made_by}"]


def maintenance_plan(version: str, maintainers: tuple[str, ...]) -> str:
    """Who maintains the release (release build --maintainer), versioning and deprecation: one
    text (the spec allows several, mlcroissant 1.1 reads one)."""
    who = (
        "Maintainers: " + ", ".join(maintainers) + " (release build --maintainer)."
        if maintainers
        else "No maintainer was named (release build --maintainer was not given)."
    )
    return " ".join(
        [
            who,
            f"Versioning: this is release {version} (X.Y.Z). A release is a fixed snapshot, not a"
            " live dataset: release.json and bag-info.txt record the lake state it was built from,"
            " and its BagIt manifests make any later change detectable (affordlake release verify)."
            " There is no update schedule; corrections come as a new version, and affordlake"
            " release diff OLD NEW lists the episodes, responses, schema and vocabulary changes.",
            "Deprecation: each table's Parquet file carries its schema_version; affordlake's policy"
            " (README, 'Versions and the deprecation policy') keeps a renamed or removed option"
            " working with a warning for one minor release, and CHANGELOG.md names every breaking"
            " change.",
        ]
    )
