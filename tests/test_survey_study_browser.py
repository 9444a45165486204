"""Platform studies in Debian's chromium against the real server on loopback.

Prolific: consent, 10 videos with the attention check among them, the
redirect to Prolific's completion URL with the code; the page rides out a
network failure and a non-JSON 502 on the way. MTurk: the preview, then an
accepted HIT ending in the externalSubmit form. Invite: a signed link works,
a tampered one is refused. The flows live in survey_flows.py, taking a base
URL, so the same ones run through the TLS proxy.
"""

from __future__ import annotations

import os
import sqlite3
import subprocess
import sys

import pytest
from survey_flows import (
    CHROMIUM,
    invite_flow,
    invite_of,
    launch,
    mturk_flow,
    mturk_preview,
    prolific_flow,
    refused_link,
)
from survey_helpers import (
    consent_file,
    free_port,
    mturk_ids,
    prolific_ids,
    start_server,
    video_lake,
)

from affordlake.lake import Lake
from affordlake.survey.app import answers_path

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed"),
]
ATTENTION = "ep0013=nothing,miss"
SECRET = "browser-test-secret-0123456789"


@pytest.fixture()
def lake(tmp_path):
    video_lake(tmp_path, episodes=14, seconds=0.6)
    return tmp_path


def _serve(lake, platform: str, *extra: str):
    port = free_port()
    args = ["--platform", platform, "--consent", str(consent_file(lake))]
    args += ["--attention-check", ATTENTION, *extra]
    return port, start_server(lake, port, *args)


def _answers(lake, participant: str) -> list[tuple]:
    with sqlite3.connect(answers_path(Lake(lake))) as con:
        return con.execute(
            "SELECT episode_id, passed_quality_checks, work_time_s FROM answers"
            " WHERE participant_id = ? ORDER BY seq",
            (participant,),
        ).fetchall()


def test_prolific_participant_consents_answers_ten_and_lands_on_the_completion_url(lake):
    from playwright.sync_api import expect, sync_playwright

    port, server = _serve(lake, "prolific", "--completion-code", "C0DE1234")
    faults = {"aborted": 0, "html_502": 0}

    def flaky(route) -> None:
        """The first POST never arrives; the second gets a proxy's HTML 502; then all pass."""
        if route.request.method == "POST" and faults["aborted"] == 0:
            faults["aborted"] += 1
            route.abort()
        elif route.request.method == "POST" and faults["html_502"] == 0:
            faults["html_502"] += 1
            route.fulfill(status=502, body="<html>Bad Gateway</html>", content_type="text/html")
        else:
            route.continue_()

    def retried(page, index: int) -> None:
        if index == 0:  # a locator polls without eval, which the page's CSP forbids
            expect(page.locator("#message")).to_contain_text("Connection problem", timeout=30_000)

    ids = prolific_ids(5)
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            try:
                result = prolific_flow(
                    browser,
                    f"http://127.0.0.1:{port}",
                    ids,
                    before=lambda page: page.route("**/api/responses", flaky),
                    after_submit=retried,
                )
            finally:
                browser.close()
    finally:
        server.kill()
        server.wait()
    assert result.final_url == "https://app.prolific.com/submissions/complete?cc=C0DE1234"
    assert faults == {"aborted": 1, "html_502": 1}
    assert len(result.episodes) == 10 and len(set(result.episodes)) == 10
    assert "ep0013" in result.episodes, "the server placed the attention check"
    rows = _answers(lake, ids["PROLIFIC_PID"])
    assert [r[0] for r in rows] == result.episodes, "every answer stored once, in order"
    assert all(r[1] == 1 for r in rows), "'nothing' passes the attention check"
    assert all(r[2] >= 0.5 for r in rows), "server-measured: at least the clip's length"
    assert not [m for m in result.console if "Content Security Policy" in m], result.console


def test_mturk_preview_then_accept_posts_the_external_submit_form(lake):
    from playwright.sync_api import sync_playwright

    port, server = _serve(lake, "mturk", "--max-responses", "3")
    ids = mturk_ids(7)
    base = f"http://127.0.0.1:{port}"
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            try:
                assert "Consent" in mturk_preview(browser, base, ids)
                result = mturk_flow(browser, base, ids, videos=3)
            finally:
                browser.close()
    finally:
        server.kill()
        server.wait()
    assert result.final_url == f"{ids['turkSubmitTo']}/mturk/externalSubmit"
    assert result.submitted_form == {"assignmentId": [ids["assignmentId"]], "completed": ["1"]}
    assert [r[0] for r in _answers(lake, ids["workerId"])] == result.episodes


def test_an_invite_link_works_and_a_tampered_one_is_refused(lake):
    from playwright.sync_api import sync_playwright

    env = {**os.environ, "AFFORDLAKE_SURVEY_SECRET": SECRET}
    port = free_port()
    base = f"http://127.0.0.1:{port}/"
    links = subprocess.run(
        [sys.executable, "-m", "affordlake.cli", "survey", "invite", "--lake", str(lake)]
        + ["--n", "2", "--base-url", base],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    assert len(links) == 2 and all(link.startswith(f"{base}?invite=") for link in links)
    token = invite_of(links[1])
    tampered = links[1].replace(token, token[:-1] + ("0" if token[-1] != "0" else "1"))
    secret_file = lake / "cache" / "secret"
    secret_file.write_text(SECRET + "\n")
    server = start_server(
        lake,
        port,
        *["--platform", "invite", "--consent", str(consent_file(lake))],
        *["--secret-file", str(secret_file), "--max-responses", "2"],
    )
    try:
        with sync_playwright() as pw:
            browser = launch(pw)
            try:
                result = invite_flow(browser, links[0], videos=2)
                message = refused_link(browser, tampered)
            finally:
                browser.close()
    finally:
        server.kill()
        server.wait()
    assert "not valid" in message
    invite_id = invite_of(links[0]).split(".")[0]
    assert [r[0] for r in _answers(lake, f"inv-{invite_id}")] == result.episodes
    with sqlite3.connect(answers_path(Lake(lake))) as con:
        assert con.execute("SELECT participant_id FROM sessions").fetchall() == [
            (f"inv-{invite_id}",)
        ], "the tampered link opened no session"
