"""The real page in Debian's chromium: a video plays to its end, the form is sent, the lake has it.

A real uvicorn server on a free loopback port serves a copy of the ``sim_lake``
fixture (real simulated episodes and their H.264 videos); Playwright drives
headless chromium through it; ``survey export`` then ingests the answer.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from survey_helpers import free_port, start_server

from affordlake.ingest.episodes import ingest_episodes
from affordlake.ingest.pseudonym import pseudonymise
from affordlake.queries.connection import connect
from affordlake.survey.export import export_answers

CHROMIUM = shutil.which("chromium")
# Flags from ../shared/notes/browser-tests.md: quiet and offline.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed"),
]


@pytest.fixture()
def survey_lake(sim_lake, tmp_path) -> Path:
    lake = tmp_path / "lake"
    shutil.copytree(sim_lake, lake)
    ingest_episodes(lake)
    return lake


def test_participant_watches_answers_and_the_answer_reaches_the_lake(survey_lake):
    from playwright.sync_api import sync_playwright

    port = free_port()
    server = start_server(survey_lake, port, "--max-responses", "1")
    console: list[str] = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
            )
            try:
                page = browser.new_page()
                page.on("console", lambda m: console.append(m.text))
                page.goto(f"http://127.0.0.1:{port}/?workerId=A1BROWSER&assignmentId=x")
                page.wait_for_selector("body[data-state=watching]", timeout=20_000)
                episode = page.evaluate("new URL(document.getElementById('video').src).pathname")
                assert page.is_disabled("#submit"), "submit must wait for the video's end"
                # The episode video is 5 s long; it has to play through to `ended`.
                page.wait_for_selector("body[data-state=ready]", timeout=30_000)
                played = page.evaluate("document.getElementById('video').currentTime")
                duration = page.evaluate("document.getElementById('video').duration")
                assert played == pytest.approx(duration, abs=0.2) and duration > 3
                page.fill("#freeform", "nudged")
                page.check('#valid input[value="touch"]')
                page.check('#valid input[value="push"]')
                # Quality check in the page: a canonical label that was not ticked is refused.
                page.check('#canonical input[value="tip"]')
                page.check("input[name=robot_familiarity][value=lt10]")
                page.check("input[name=sex][value=female]")
                page.check("input[name=english_first][value=true]")
                page.click("#submit")
                assert "must be one of the statements you ticked" in page.inner_text("#message")
                page.check('#canonical input[value="push"]')
                page.click("#submit")
                page.wait_for_selector("body[data-state=done]", timeout=10_000)
            finally:
                browser.close()
    finally:
        server.kill()
        server.wait()

    result = export_answers(survey_lake)
    assert result.exported == 1, console
    episode_id = Path(episode).stem
    pid = pseudonymise(survey_lake, "A1BROWSER", source="web")
    con = connect(survey_lake)
    rows = con.execute(
        "SELECT r.episode_id, r.source, r.canonical_label, r.freeform, r.passed_quality_checks,"
        " p.robot_familiarity, p.sex, p.english_first,"
        " (SELECT list(label ORDER BY label) FROM response_labels l"
        "  WHERE l.response_id = r.response_id)"
        " FROM responses r JOIN participants p USING (participant_id)"
        " WHERE r.participant_id = ?",
        [pid],
    ).fetchall()
    assert rows == [
        (episode_id, "web", "push", "nudged", True, "lt10", "female", True, ["push", "touch"])
    ]
    # A second export finds nothing new and adds nothing.
    assert export_answers(survey_lake).exported == 0
    assert connect(survey_lake).execute("SELECT count(*) FROM responses").fetchone() == (1,)
