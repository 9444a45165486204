"""The HTML both survey forms share: the demographic questions, rendered from schemas/.

The web survey's page and the HIT template carry a ``<!--DEMOGRAPHICS-->``
line that is replaced by one radio group per question of
``schemas/demographics.QUESTIONS``, so neither form can offer a value the
lake does not know.
"""

from __future__ import annotations

import html
import importlib.resources

from affordlake.schemas.demographics import ENGLISH_FIRST_QUESTION, QUESTIONS, YES_NO

PLACEHOLDER = "<!--DEMOGRAPHICS-->"


def package_text(name: str) -> str:
    """A file shipped with the survey package (templates/, static/)."""
    return importlib.resources.files("affordlake.survey").joinpath(name).read_text("utf-8")


def _value(question: str, value: str, json_booleans: bool) -> str:
    if json_booleans and question == ENGLISH_FIRST_QUESTION.name:
        return "true" if YES_NO[value] else "false"
    return value


def demographics_html(indent: str, *, required: bool, json_booleans: bool) -> str:
    """A prompt and its radio buttons per question.

    ``required`` marks each group required (the HIT; the page checks in
    script); ``json_booleans`` gives yes/no answers the values true/false,
    as the page posts JSON booleans (the HIT keeps yes/no, see docs/survey.md).
    """
    lines = []
    for q in QUESTIONS:
        lines.append(f"{indent}<p>{html.escape(q.prompt)}</p>")
        for i, (value, text) in enumerate(q.choices):
            shown = html.escape(_value(q.name, value, json_booleans))
            attr = " required" if required and i == 0 else ""
            lines.append(
                f'{indent}<label><input type="radio" name="{q.name}" value="{shown}"{attr}>'
                f" {html.escape(text)}</label>"
            )
    return "\n".join(lines)


def with_demographics(page: str, *, required: bool, json_booleans: bool) -> str:
    """``page`` with its placeholder line replaced, at the placeholder's indent."""
    for line in page.splitlines():
        if line.strip() == PLACEHOLDER:
            indent = line[: len(line) - len(line.lstrip())]
            rendered = demographics_html(indent, required=required, json_booleans=json_booleans)
            return page.replace(line, rendered, 1)
    raise ValueError(f"template has no {PLACEHOLDER} line")
