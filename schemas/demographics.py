"""The demographic questions (paper Table II): their values, asked and stored the same everywhere.

The survey page, the HIT template, the API models, the ingest validator, the
simulated crowd and ``queries/participant_stats.sql`` all take the values
from here; the forms render their radio buttons from ``QUESTIONS``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Question:
    name: str  # the interchange field and participants column
    prompt: str
    choices: tuple[tuple[str, str], ...]  # (value, text shown), in display order

    @property
    def values(self) -> tuple[str, ...]:
        return tuple(value for value, _ in self.choices)


ROBOT_FAMILIARITY_QUESTION = Question(
    "robot_familiarity",
    "How many times have you interacted with a robot arm before?",
    (("never", "Never"), ("lt10", "Less than 10 times"), ("gt10", "More than 10 times")),
)
SEX_QUESTION = Question(
    "sex",
    "Sex",
    (("female", "Female"), ("male", "Male"), ("undisclosed", "Prefer not to answer")),
)
# A boolean: the words are how forms and reports spell it (the survey page
# posts JSON true/false; the HIT and participant_stats say yes/no).
ENGLISH_FIRST_QUESTION = Question(
    "english_first", "Is English your first language?", (("yes", "Yes"), ("no", "No"))
)
QUESTIONS = (ROBOT_FAMILIARITY_QUESTION, SEX_QUESTION, ENGLISH_FIRST_QUESTION)

ROBOT_FAMILIARITY = ROBOT_FAMILIARITY_QUESTION.values
SEX = SEX_QUESTION.values
YES_NO: dict[str, bool] = {"yes": True, "no": False}
