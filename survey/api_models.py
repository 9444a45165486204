"""The JSON bodies of the survey API, named like the lake's responses CSV interchange format."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from affordlake.schemas.demographics import ROBOT_FAMILIARITY, SEX


class ResponseIn(BaseModel):
    """One answer as the page (or any client) posts it to ``POST /api/responses``."""

    model_config = ConfigDict(extra="ignore", str_strip_whitespace=True)

    episode_id: str = Field(min_length=1, max_length=128)
    participant_id: str = Field(min_length=1, max_length=128, description="platform worker id")
    valid_labels: list[str] = Field(description="every label the participant ticked as true")
    canonical_label: str = Field(min_length=1, description="the single most specific label")
    freeform: str = Field(
        min_length=1, max_length=500, description='completion of "The robot ___ the object"'
    )
    robot_familiarity: Literal[ROBOT_FAMILIARITY]  # the values of schemas/demographics.py
    sex: Literal[SEX]
    english_first: bool
    work_time_s: float | None = Field(default=None, ge=0)
    video_ended: bool | None = Field(
        default=None, description="the page saw the video's ended event (false fails quality)"
    )


class ResponseCreated(BaseModel):
    response_id: str
    passed_quality_checks: bool
    answered: int
    remaining: int


class LabelOut(BaseModel):
    label_id: str
    sentence: str


class NextEpisode(BaseModel):
    participant_id: str
    done: bool
    reason: str | None = Field(default=None, description="cap | no_episodes when done")
    episode_id: str | None = None
    video_url: str | None = None
    answered: int
    remaining: int
    max_responses: int
    labels: list[LabelOut]
    demographics: dict | None = Field(
        default=None, description="the participant's last answers to the demographic questions"
    )


class Problem(BaseModel):
    detail: str
    field: str | None = None
