"""``affordlake survey simulate``: a simulated crowd labels the lake's episodes.

A stand-in for people so the pipeline runs without any: every row it writes
has ``source = simulated``. Participants (``crowd_model``) watch episodes
(``perception``: trajectory and contacts from the MCAP), are assigned like the
web survey assigns people (fewest answers first, <= 10 each), and their
answers go through the responses ingest as an interchange CSV. Same seed,
same answers, bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime, timedelta
from pathlib import Path

import numpy as np

from affordlake import atomic
from affordlake.errors import AffordlakeError
from affordlake.ingest.episodes import ingest_episodes
from affordlake.ingest.responses import ingest_responses
from affordlake.lake import Lake
from affordlake.schemas.interchange import CROWD_VERSIONS, DEFAULT_CROWD_VERSION, FIELDS
from affordlake.schemas.vocabulary import GRASP_LABELS
from affordlake.sim_logger.reader import read_episode
from affordlake.survey.assign import next_episode
from affordlake.survey.crowd_model import (
    answers_per_person,
    canonical,
    draw_people,
    freeform,
    is_round,
    perceive_as,
    tick,
    version_traits,
)
from affordlake.survey.crowd_stats import CrowdStats, crowd_stats
from affordlake.survey.perception import EpisodeCues, crowd_cues
from affordlake.survey.selection_file import Selection, read_selection
from affordlake.survey.selection_record import record_selection
from affordlake.survey.shown_vocabulary import load_labels
from affordlake.tables import read_table

MAX_PER_PARTICIPANT = 10
IMAGE, LOGGED = CROWD_VERSIONS  # the crowd versions (docs/simulated-crowd.md)
START = datetime(2025, 10, 9, 7, 30, tzinfo=UTC)  # a fixed clock: deterministic output


@dataclass(frozen=True)
class CrowdSummary:
    responses: int
    participants: int
    accepted: int  # rows the ingest added now (0 when the same crowd was already ingested)
    batch_id: str | None
    path: Path
    stats: CrowdStats


def _episode_files(lake: Lake) -> dict[str, Path]:
    return {path.stem: path for path in lake.episode_files()}


def _known_episodes(lake: Lake) -> set[str] | None:

    table = read_table(lake, "episodes", columns=["episode_id"])
    return set(table.column("episode_id").to_pylist()) if table.num_rows else None


def object_dims(lake: Lake) -> dict[str, tuple[float, float, float]]:

    table = read_table(lake, "objects", columns=["object_id", "dim_x_m", "dim_y_m", "dim_z_m"])
    return {r["object_id"]: (r["dim_x_m"], r["dim_y_m"], r["dim_z_m"]) for r in table.to_pylist()}


def check_crowd_version(version: str) -> str:
    if version not in CROWD_VERSIONS:
        raise AffordlakeError(f"--crowd-version {version!r}: expected {' | '.join(CROWD_VERSIONS)}")
    return version


def _cues(path: Path, version: str) -> EpisodeCues:
    """An episode's cues as crowd ``version`` perceives it (``perception.crowd_cues``)."""
    return crowd_cues(read_episode(path), version)


def load_cues(lake: Lake, version: str = DEFAULT_CROWD_VERSION) -> list[EpisodeCues]:
    """Cues of every episode the lake's tables know (all MCAPs when the table is empty)."""
    files = _episode_files(lake)
    known = _known_episodes(lake)
    ids = sorted(files if known is None else set(files) & known)
    if not ids:
        raise AffordlakeError(
            f"{lake.episodes_dir}: no episodes to label (run `affordlake simulate` and"
            " `affordlake ingest episodes` first)"
        )
    return [_cues(files[eid], check_crowd_version(version)) for eid in ids]


def crowd_rows(
    cues: list[EpisodeCues],
    labels: list[str],
    responses: int,
    seed: int,
    dims: dict[str, tuple[float, float, float]] | None = None,
    tag: str = "",
    version: str = DEFAULT_CROWD_VERSION,
) -> list[dict]:
    """The crowd's answers as interchange rows (pure: same inputs, same rows).

    ``tag`` (a selection's id) goes into every response and participant id, so
    the answers of one ``survey next`` round never collide with another's.
    ``version``: which crowd perceives (``image`` needs cues with ``image`` set).
    """
    check_crowd_version(version)
    if version == IMAGE and any(c.image is None for c in cues):
        raise AffordlakeError("crowd version image: cues without image cues (load_cues)")
    # crowd version logged keeps the ids it always wrote; image's never collide with them
    prefix = f"sim-{seed}" if version == LOGGED else f"sim-{version}-{seed}"
    prefix = f"{prefix}-{tag}" if tag else prefix
    rng = np.random.default_rng([seed, 0xC0FFEE])
    unknown = {label for label, _ in GRASP_LABELS} - set(labels)
    by_id = {c.episode_id: c for c in cues}
    episodes = sorted(by_id)
    cap = min(MAX_PER_PARTICIPANT, len(episodes))
    # Enough people for the answers; demographics are quota-drawn over all of them.
    sizes: list[int] = []
    while sum(sizes) < responses:
        sizes.append(answers_per_person(rng, cap))
    sizes[-1] -= sum(sizes) - responses
    people = version_traits(draw_people(rng, len(sizes)), version, seed)
    counts: dict[str, int] = {}
    clock = START
    rows = []
    for person, size in zip(people, sizes, strict=True):
        pid = f"{prefix}-{person.index:04d}"
        answered: list[str] = []
        for _ in range(size):
            eid = next_episode(pid, episodes, answered, counts)
            if eid is None:
                break
            answered.append(eid)
            counts[eid] = counts.get(eid, 0) + 1
            cue = by_id[eid]
            round_object = is_round((dims or {}).get(cue.object_id))
            seen = perceive_as(version, cue, person, rng, round_object)
            seen -= unknown  # a grasp's labels where the lake's vocabulary lacks them
            chosen = canonical(seen, person, rng)
            ticked = tick(seen, chosen, person, rng, labels)
            work = float(np.round(rng.lognormal(np.log(25 if len(ticked) <= 1 else 40), 0.4), 1))
            clock += timedelta(seconds=work + float(rng.exponential(20)))
            rows.append(
                {
                    "response_id": f"{prefix}-{len(rows):05d}",
                    "episode_id": eid,
                    "participant_id": pid,
                    "valid_labels": ticked,
                    "canonical_label": chosen,
                    "freeform": freeform(chosen, rng),
                    "robot_familiarity": person.robot_familiarity,
                    "sex": person.sex,
                    "english_first": person.english_first,
                    "submitted_at": clock.isoformat().replace("+00:00", "Z"),
                    "source": "simulated",
                    "work_time_s": work,
                    "passed_quality_checks": True,
                    "quality_reason": "",
                    "crowd_version": version,
                }
            )
    return rows


def write_csv(rows: list[dict], path: Path) -> None:
    """Rows in the interchange CSV (valid labels ``;``-separated, booleans true/false)."""
    atomic.write_csv(path, FIELDS, (_csv_row(row) for row in rows))


def _csv_row(row: dict) -> dict:
    out = dict(row)
    out["valid_labels"] = ";".join(row["valid_labels"])
    for key in ("english_first", "passed_quality_checks"):
        out[key] = "true" if row[key] else "false"
    return out


def _existing_response_ids(lake: Lake) -> set[str]:

    table = read_table(lake, "responses", columns=["response_id"])
    return set(table.column("response_id").to_pylist())


def selected_cues(
    lake: Lake, selection: Selection, where: str, version: str = DEFAULT_CROWD_VERSION
) -> list[EpisodeCues]:
    """Cues of a selection's episodes, in its order (each must be a lake episode with an MCAP)."""
    files = _episode_files(lake)
    known = _known_episodes(lake) or set()
    for eid in selection.episode_ids:
        if eid not in files or eid not in known:
            raise AffordlakeError(f"{where}: episode {eid!r} is not an episode of {lake.root}")
    return [_cues(files[eid], version) for eid in selection.episode_ids]


def simulate_crowd(
    lake_root: Path | str,
    responses: int = 448,
    seed: int = 0,
    episodes_from: Path | str | None = None,
    crowd_version: str = DEFAULT_CROWD_VERSION,
) -> CrowdSummary:
    """Label the lake's episodes with ``responses`` simulated answers and ingest them.

    With ``episodes_from`` (a ``survey next`` selection file), one answer per
    listed episode instead, and which strategy chose each episode lands in
    ``response_selections`` with the answer. Re-running with the same seed
    adds nothing: rows already in the lake are skipped. ``crowd_version``
    picks who perceives (``image``: what the video shows; ``logged``: the
    logged physics, as before it) and lands in each response. A lake whose
    ``episodes`` table is still empty gets its episodes ingested first.
    """

    check_crowd_version(crowd_version)
    if responses < 1:
        raise AffordlakeError(f"--responses must be >= 1, not {responses}")
    lake = Lake.of(lake_root)
    if _known_episodes(lake) is None and _episode_files(lake):
        ingest_episodes(lake)  # ingest checks answers against the episodes table
    labels = [lb.label_id for lb in load_labels(lake)]
    selection = None
    if episodes_from is None:
        cues = load_cues(lake, crowd_version)
        rows = crowd_rows(cues, labels, responses, seed, object_dims(lake), version=crowd_version)
        path = lake.survey_dir / "simulated" / f"crowd-{crowd_version}-seed{seed}-n{responses}.csv"
    else:
        selection = read_selection(episodes_from)
        if not selection.episodes:
            raise AffordlakeError(f"--episodes-from {episodes_from}: lists no episodes")
        tag = selection.selection_id
        where = f"--episodes-from {episodes_from}"
        cues = selected_cues(lake, selection, where, crowd_version)
        rows = crowd_rows(
            cues, labels, len(cues), seed, object_dims(lake), tag=tag, version=crowd_version
        )
        name = f"crowd-{crowd_version}-seed{seed}-selection-{tag}.csv"
        path = lake.survey_dir / "simulated" / name
    existing = _existing_response_ids(lake)  # read once, not once per row
    new = [r for r in rows if r["response_id"] not in existing]
    accepted, batch_id = 0, None
    if new:
        write_csv(new, path)
        report = ingest_responses(lake, path, fmt="csv")
        if not report.committed and not report.already_ingested:
            first = f" ({report.messages[0]})" if report.messages else ""
            raise AffordlakeError(f"simulated crowd not ingested: {report.summary()}{first}")
        accepted, batch_id = int(report.accepted), report.batch_id
    if selection is not None:
        record_selection(lake, selection, {r["response_id"]: r["episode_id"] for r in rows})
    return CrowdSummary(
        responses=len(rows),
        participants=len({r["participant_id"] for r in rows}),
        accepted=accepted,
        batch_id=batch_id,
        path=path,
        stats=crowd_stats(rows, labels),
    )
