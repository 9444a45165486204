"""The lake's tables: the public data contract.

Each table has a name, a ``schema_version`` (bumped on any incompatible
change), the column that identifies a row, and an Arrow schema whose fields
carry their own docs. Frames: ``world`` is PyBullet's world frame (z up, the
plane at z=0); ``action`` is the episode's action frame, the world frame
translated to the object's start position (not rotated with it), as in the
paper's actions: with z = 0 on the table (``support``, the default) or at the
centroid (``centroid``), as ``sim_params`` records (``schemas/action_frame.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import pyarrow as pa

from affordlake.schemas.demographics import ROBOT_FAMILIARITY, SEX
from affordlake.schemas.fields import field
from affordlake.schemas.interchange import INPUT_FORMATS, SOURCES

TIMESTAMP = pa.timestamp("us", tz="UTC")


@dataclass(frozen=True)
class TableSchema:
    name: str
    version: int
    description: str
    key: tuple[str, ...]
    schema: pa.Schema

    def empty(self) -> pa.Table:
        # Not ``schema.empty_table()``: that imports pandas (about a second).
        return pa.Table.from_batches([], schema=self.schema)

    @property
    def columns(self) -> list[str]:
        return self.schema.names


def _action_fields() -> list[pa.Field]:
    out = []
    for end, word in (("0", "start"), ("f", "end")):
        for axis in "xyz":
            out.append(
                field(
                    f"a_{axis}{end}",
                    pa.float64(),
                    f"{axis} of the tool point's {word} point of the straight-line motion"
                    " (a line's; other action types: the tool's start and key point,"
                    " docs/episode-format.md)",
                    unit="m",
                    frame="action",
                )
            )
    return out


def _effect_fields() -> list[pa.Field]:
    out = [
        field(
            f"e_d{axis}",
            pa.float64(),
            f"change of the object centroid's {axis}",
            unit="m",
            frame="world",
        )
        for axis in "xyz"
    ]
    out += [
        field(
            f"e_q{c}",
            pa.float64(),
            f"{c} of the rotation quaternion from the start to the end orientation"
            " (q_end = q_effect * q_start), canonicalised to e_qw >= 0",
            frame="world",
        )
        for c in "xyzw"
    ]
    return out


OBJECTS = TableSchema(
    name="objects",
    version=1,
    description="The objects episodes were run on: one row per object id.",
    key=("object_id",),
    schema=pa.schema(
        [
            field("object_id", pa.string(), "YCB id, e.g. 025_mug"),
            field("name", pa.string(), "human-readable name, e.g. mug"),
            field(
                "mass_kg", pa.float64(), "mass used in simulation (YCB published mass)", unit="kg"
            ),
            field(
                "dim_x_m",
                pa.float64(),
                "extent along the object's x axis",
                unit="m",
                frame="object",
            ),
            field(
                "dim_y_m",
                pa.float64(),
                "extent along the object's y axis",
                unit="m",
                frame="object",
            ),
            field(
                "dim_z_m",
                pa.float64(),
                "extent along the object's z axis (height)",
                unit="m",
                frame="object",
            ),
            field(
                "mesh_source",
                pa.string(),
                "procedural (built from YCB dimensions) or ycb (a real scan)",
            ),
            field("mesh_sha256", pa.string(), "sha256 of the visual mesh file used"),
            field("friction_lateral", pa.float64(), "PyBullet lateral friction coefficient"),
            field("friction_spinning", pa.float64(), "PyBullet spinning friction coefficient"),
        ]
    ),
)

EPISODES = TableSchema(
    name="episodes",
    # 2: action_type, action_params and the distractor columns (lake migrate upgrades a 1)
    # 3: any_contact means a touch: a normal force above schemas/contact.py's threshold
    version=3,
    description="One row per simulated episode (one MCAP log): action, effect and what happened.",
    key=("episode_id",),
    schema=pa.schema(
        [
            field(
                "episode_id",
                pa.string(),
                "episode id, derived from (seed, object_id, episode_index)",
            ),
            field("object_id", pa.string(), "YCB id of the object (objects.object_id)"),
            field("seed", pa.int64(), "batch seed the episode was drawn from"),
            field("episode_index", pa.int32(), "index of the episode within (seed, object)"),
            field(
                "yaw0",
                pa.float64(),
                "random yaw applied to the object before the episode",
                unit="rad",
                frame="world",
            ),
            *_action_fields(),
            field(
                "action_type",
                pa.string(),
                "the action primitive: line | poke | sweep | grasp (schemas/action_types.py)",
            ),
            field(
                "action_params",
                pa.list_(pa.float64()),
                "the action type's parameter vector in schemas/action_types.py's order"
                " (positions in the action frame, m; angles rad; durations s); SQL indexes"
                " from 1: action_params[7] is a line's duration_s",
                frame="action",
            ),
            *_effect_fields(),
            field(
                "translation_m", pa.float64(), "norm of (e_dx, e_dy, e_dz)", unit="m", frame="world"
            ),
            field("rotation_deg", pa.float64(), "angle of the effect rotation", unit="deg"),
            field(
                "final_tilt_deg",
                pa.float64(),
                "angle between the object's up axis at the end and world +z",
                unit="deg",
            ),
            field(
                "yaw_change_deg",
                pa.float64(),
                "signed change of the object's heading about world z, in (-180, 180]",
                unit="deg",
            ),
            field(
                "any_contact",
                pa.bool_(),
                "whether the robot touched the object at any step: a contact point with a normal"
                " force above 0.01 N (schemas/contact.py; zero-force manifold points do not count)",
            ),
            field(
                "first_contact_s",
                pa.float64(),
                "time of the first logged robot-object contact point (any force, as logged)",
                unit="s",
                nullable=True,
            ),
            field(
                "max_normal_force_n",
                pa.float64(),
                "largest robot-object contact normal force",
                unit="N",
            ),
            field(
                "contact_steps",
                pa.int32(),
                "number of physics steps with a logged robot-object contact point (any force,"
                " zero-force manifold points included, as logged; any_contact counts force)",
            ),
            field(
                "distractor_count",
                pa.int32(),
                "other objects on the table besides the target (simulate --distractors; 0: the"
                " paper's scene of one object)",
            ),
            field(
                "distractor_ids",
                pa.list_(pa.string()),
                "YCB ids of those objects, in placement order (objects.object_id); empty for none",
            ),
            field(
                "distractor_translation_m",
                pa.list_(pa.float64()),
                "how far each distractor's centroid moved, start to end, in distractor_ids' order",
                unit="m",
                frame="world",
            ),
            field("mcap_path", pa.string(), "episode MCAP log, relative to the lake root"),
            field(
                "video_path",
                pa.string(),
                "episode MP4 video, relative to the lake root",
                nullable=True,
            ),
            field(
                "mcap_sha256",
                pa.string(),
                "sha256 of the MCAP file (changes when the episode is re-simulated)",
            ),
            field("mcap_bytes", pa.int64(), "size of the MCAP file", unit="byte"),
            field("sim_params", pa.string(), "JSON of the physics and rendering parameters"),
            field("created_at", TIMESTAMP, "when the episode row was ingested", unit="UTC"),
            field("software_version", pa.string(), "affordlake version that simulated the episode"),
        ]
    ),
)

LABELS = TableSchema(
    name="labels",
    version=1,
    description="The label vocabulary L' shown to people: data, not code.",
    key=("label_id",),
    schema=pa.schema(
        [
            field("label_id", pa.string(), "short label id, e.g. push"),
            field(
                "sentence",
                pa.string(),
                'the sentence shown to people, e.g. "The robot pushed the object"',
            ),
            field("label_order", pa.int32(), "display order in the survey (0 first)"),
        ]
    ),
)

PARTICIPANTS = TableSchema(
    name="participants",
    version=1,
    description="People (or simulated stand-ins) who answered; one row per pseudonymous id.",
    key=("participant_id",),
    schema=pa.schema(
        [
            field(
                "participant_id",
                pa.string(),
                "pseudonymous id (keyed hash of a platform worker id)",
            ),
            field(
                "robot_familiarity",
                pa.string(),
                f"robot-arm interactions before: {' | '.join(ROBOT_FAMILIARITY)}",
                nullable=True,
            ),
            field("sex", pa.string(), " | ".join(SEX), nullable=True),
            field(
                "english_first",
                pa.bool_(),
                "English is the participant's first language",
                nullable=True,
            ),
        ]
    ),
)

RESPONSES = TableSchema(
    name="responses",
    version=3,  # 2: valid_labels; 3: crowd_version
    description="One survey answer about one episode.",
    key=("response_id",),
    schema=pa.schema(
        [
            field(
                "response_id",
                pa.string(),
                "response id: as given, else derived (see docs/responses-format.md)",
            ),
            field(
                "episode_id",
                pa.string(),
                "the episode watched (episodes.episode_id)",
                nullable=True,
            ),
            field("participant_id", pa.string(), "who answered (participants.participant_id)"),
            field("source", pa.string(), " | ".join(SOURCES)),
            field(
                "freeform",
                pa.string(),
                'freeform completion of "The robot ___ the object"',
                nullable=True,
            ),
            field(
                "canonical_label",
                pa.string(),
                "the single most specific label (labels.label_id)",
                nullable=True,
            ),
            field(
                "valid_labels",
                pa.list_(pa.string()),
                "the valid labels ticked, sorted (empty when none): the same set as the"
                " response's response_labels rows, kept here so label sets group in one pass",
            ),
            field("submitted_at", TIMESTAMP, "when the answer was submitted", unit="UTC"),
            field("work_time_s", pa.float64(), "time spent on the answer", unit="s", nullable=True),
            field(
                "passed_quality_checks",
                pa.bool_(),
                "false when an attention check or a consistency rule failed",
            ),
            field(
                "quality_reason",
                pa.string(),
                "why the quality checks failed (null when passed)",
                nullable=True,
            ),
            field(
                "crowd_version",
                pa.string(),
                "which simulated crowd gave the answer: image (it perceives what the video"
                " shows) | logged (the logged physics; every simulated answer before"
                " responses schema_version 3); null for people (docs/simulated-crowd.md)",
                nullable=True,
            ),
            field("batch_id", pa.string(), "the ingest batch that added the row"),
        ]
    ),
)

RESPONSE_LABELS = TableSchema(
    name="response_labels",
    version=1,
    description="One row per valid label ticked in a response, so co-occurrence is a plain self-join.",
    key=("response_id", "label"),
    schema=pa.schema(
        [
            field("response_id", pa.string(), "responses.response_id"),
            field("label", pa.string(), "labels.label_id ticked as a true description"),
        ]
    ),
)

REJECTED_RESPONSES = TableSchema(
    name="rejected_responses",
    version=1,
    description="Input rows that ingest refused, with the reason: accepted + rejected = input rows.",
    key=("batch_id", "source_file", "line"),
    schema=pa.schema(
        [
            field("batch_id", pa.string(), "the ingest batch"),
            field("source_file", pa.string(), "the input file's name"),
            field("line", pa.int64(), "line number in the input file (1 = header)"),
            field("field", pa.string(), "the field at fault", nullable=True),
            field("reason", pa.string(), "why the row was refused"),
            field("raw", pa.string(), "the row as JSON, exactly as read"),
            field("rejected_at", TIMESTAMP, "when it was refused", unit="UTC"),
        ]
    ),
)

INGEST_ERRORS = TableSchema(
    name="ingest_errors",
    version=1,
    description="Episode files that could not be ingested (truncated, corrupt, missing metadata).",
    key=("path",),
    schema=pa.schema(
        [
            field("path", pa.string(), "the file, relative to the lake root"),
            field("reason", pa.string(), "what was wrong"),
            field("file_bytes", pa.int64(), "size of the file when seen", unit="byte"),
            field("seen_at", TIMESTAMP, "when ingest saw it", unit="UTC"),
        ]
    ),
)

INGEST_BATCHES = TableSchema(
    name="ingest_batches",
    version=1,
    description="One row per responses file ingested (or refused): what made a rerun a no-op.",
    key=("batch_id",),
    schema=pa.schema(
        [
            field(
                "batch_id",
                pa.string(),
                "sha256 of (file content, format, default source), first 16 hex digits",
            ),
            field("source_file", pa.string(), "the input file's name"),
            field("format", pa.string(), " | ".join(INPUT_FORMATS)),
            field("file_sha256", pa.string(), "sha256 of the input file"),
            field(
                "status",
                pa.string(),
                "committed (rows are in the tables) | refused (rejects without --allow-rejects:"
                " only rejected_responses got rows)",
            ),
            field("input_rows", pa.int64(), "data rows read from the file"),
            field("accepted", pa.int64(), "rows added to responses"),
            field("rejected", pa.int64(), "rows added to rejected_responses"),
            field("skipped", pa.int64(), "rows skipped on purpose (mturk: Rejected assignments)"),
            field("ingested_at", TIMESTAMP, "when the batch was read", unit="UTC"),
            field("software_version", pa.string(), "affordlake version that ingested it"),
        ]
    ),
)

RESPONSE_SELECTIONS = TableSchema(
    name="response_selections",
    version=1,
    description="Which strategy chose the episode an answer is about (`survey next`): answers"
    " chosen by a strategy other than random are not a random sample of episodes. Answers without a row were not"
    " chosen by `survey next`.",
    key=("response_id",),
    schema=pa.schema(
        [
            field("response_id", pa.string(), "responses.response_id"),
            field(
                "selection_id",
                pa.string(),
                "the selection file's id (sha256 of its content, first 16 hex digits)",
            ),
            field("strategy", pa.string(), "random | margin | lmu | balanced"),
            field("score", pa.float64(), "the episode's score under the strategy"),
            field("answer", pa.string(), "first | another: the episode's first answer or not"),
        ]
    ),
)

TABLES: dict[str, TableSchema] = {
    t.name: t
    for t in (
        OBJECTS,
        EPISODES,
        LABELS,
        PARTICIPANTS,
        RESPONSES,
        RESPONSE_LABELS,
        REJECTED_RESPONSES,
        INGEST_ERRORS,
        INGEST_BATCHES,
        RESPONSE_SELECTIONS,
    )
}


def table_schema(name: str) -> TableSchema:
    try:
        return TABLES[name]
    except KeyError:
        raise KeyError(f"unknown table {name!r}; tables: {', '.join(TABLES)}") from None
