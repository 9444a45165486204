"""Models on real simulated episodes: select-action with --verify in PyBullet, and the report.

A copy of the session's ``sim_lake`` (9 objects x 2 episodes, real MCAPs) is
ingested, labelled by the simulated crowd and trained on once per module.
The report is opened in Debian's headless chromium (Playwright), served by a
loopback HTTP server the test starts: every figure must have decoded, the
banner must show, and the page must ask for nothing else.
"""

from __future__ import annotations

import functools
import http.server
import json
import shutil
import threading
from pathlib import Path

import pytest

from affordlake.cli import main
from affordlake.schemas.tool_orientation import DEFAULT_TOOL_ORIENTATION, MIN_TOOL_HEIGHTS_M

CHROMIUM = shutil.which("chromium")
# the table clearance of the lake's tool (the default's: the fixture simulates with defaults)
FLOOR = MIN_TOOL_HEIGHTS_M[DEFAULT_TOOL_ORIENTATION]
CHROMIUM_ARGS = [  # ../shared/notes/browser-tests.md: quiet and offline
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


@pytest.fixture(scope="module")
def labelled(sim_lake, tmp_path_factory) -> tuple[Path, Path]:
    from affordlake.ingest.episodes import ingest_episodes
    from affordlake.survey.crowd import simulate_crowd

    root = tmp_path_factory.mktemp("models_sim")
    lake = root / "lake"
    shutil.copytree(sim_lake, lake)
    ingest_episodes(lake)
    simulate_crowd(lake, responses=90, seed=0)
    model = root / "model"
    assert main(["train", "--lake", str(lake), "--out", str(model), "--labels", "2",
                 "--permutations", "0"]) == 0  # fmt: skip
    return lake, model


def test_select_action_verifies_in_pybullet_against_the_base_rate(labelled, capsys):
    lake, model = labelled
    label = json.loads((model / "model.json").read_text())["labels"][0]
    capsys.readouterr()
    argv = ["select-action", "--model", str(model), "--lake", str(lake), "--object", "025_mug",
            "--label", label, "--n", "2", "--verify", "--trials", "2", "--format", "json",
            "--search", "model"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    fwd = result["forward_model"]
    assert fwd["chosen"] in fwd["held_out_rmse"] and fwd["episodes"] == 18
    assert fwd["held_out_rmse"][fwd["chosen"]] == min(fwd["held_out_rmse"].values())
    assert len(result["actions"]) == 2
    for a in result["actions"]:
        assert len(a["action"]) == 6 and len(a["predicted_effect"]) == 7
        assert 0 <= a["probability"] <= 1
        assert -0.15 - 1e-9 <= a["action"][0] <= 0.05 + 1e-9  # inside the start cube
        assert min(a["action"][2], a["action"][5]) >= FLOOR - 1e-9  # above the table clearance
    assert result["action_frame"] == "support"
    v = result["verify"]
    assert v["episodes"] + v["could_not_start"] == 4 and v["episodes"] >= 1
    assert 0 <= v["success_crowd"] <= 1 and 0 <= v["success_effect_classifier"] <= 1
    # the base rate: 20 fresh random episodes, none of the lake's
    assert v["base_rate"]["episodes"] == 20 and v["base_rate"]["fresh_episodes"] == 20
    assert v["base_rate"]["crowd"] is not None
    assert main(argv) == 0  # the same seed, the same choice
    assert json.loads(capsys.readouterr().out) == result


def test_select_action_by_simulation_verifies_on_seeds_of_its_own(labelled, capsys):
    """auto on 18 episodes simulates; verify's seeds are none of the lake's or the search's."""
    from affordlake.models.select import format_selection
    from affordlake.queries.runner import run_sql

    lake, model = labelled
    label = json.loads((model / "model.json").read_text())["labels"][0]
    capsys.readouterr()
    argv = ["select-action", "--model", str(model), "--lake", str(lake), "--object", "025_mug",
            "--label", label, "--n", "2", "--verify", "--trials", "1", "--format", "json",
            "--rollouts", "6", "--workers", "1"]  # fmt: skip
    assert main(argv) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["search"] == {
        "chosen": "sim",
        "asked": "auto",
        "why": "auto: 18 episodes < 1000, too few to learn effects from",
    }
    assert result["feature_set"] == "effects"  # sim scores its rollouts by P(label | e)
    r = result["rollouts"]
    assert r["episodes"] == 6 and r["candidates"] == 2 and not r["written_to_lake"]
    for a in result["actions"]:
        # 3 yaws; 2 for a lake episode's action (its recorded effect is not scored)
        assert len(a["rollout_scores"]) in (2, 3) and 0 <= a["probability"] <= 1
        assert min(a["action"][2], a["action"][5]) >= FLOOR - 1e-9  # above the table clearance
    v = result["verify"]
    lake_seeds = set(run_sql(lake, "SELECT DISTINCT seed FROM episodes").column("seed").to_pylist())
    used = {v["seeds"]["verify"], v["seeds"]["base_rate"]}
    assert len(used) == 2 and not used & (lake_seeds | {r["seed"]})
    assert v["episode_seed"] == v["seeds"]["verify"]
    assert v["crowd_version"] == v["base_rate"]["crowd_version"] == "image"  # the lake's
    assert v["base_rate"]["episode_seed"] == v["seeds"]["base_rate"]
    assert set(v["seeds"]["disjoint_from"]) == lake_seeds | {r["seed"]}
    text = format_selection(result)
    assert "disjoint from the lake's and the search's" in text and "search: sim (auto" in text
    assert "simulated crowd (image, the lake's)" in text
    assert len(list(lake.glob("episodes/**/*.mcap"))) == 18  # no rollout was written


@pytest.fixture(scope="module")
def readme_model(labelled, tmp_path_factory) -> Path:
    """The README's model on the small lake: every label the lake's answers support, tip too."""
    lake, _ = labelled
    model = tmp_path_factory.mktemp("readme") / "model"
    assert main(["train", "--lake", str(lake), "--out", str(model), "--labels", "7",
                 "--permutations", "0"]) == 0  # fmt: skip
    return model


@pytest.mark.slow
def test_the_readmes_example_beats_random_actions_under_the_crowd(labelled, readme_model, capsys):
    """The README's command (smaller budgets, the seed fixed): tip on the mug, >= 1.2x the base.

    A change to the search, the labeling functions or the simulation that makes the
    example choose no better than random fails here (issue 31: it once read 1.0x).
    """
    lake, _ = labelled
    assert "tip" in json.loads((readme_model / "model.json").read_text())["labels"]
    readme = (Path(__file__).parents[1] / "README.md").read_text()
    assert (
        "select-action --model demo-lake/model --lake demo-lake --object 025_mug --label tip --verify"
        in readme
    )
    capsys.readouterr()
    argv = ["select-action", "--model", str(readme_model), "--lake", str(lake), "--object",
            "025_mug", "--label", "tip", "--verify", "--seed", "0", "--rollouts", "48",
            "--n", "3", "--trials", "2", "--format", "json"]  # fmt: skip
    assert main(argv) == 0
    v = json.loads(capsys.readouterr().out)["verify"]
    assert v["episodes"] >= 3 and v["base_rate"]["crowd"] > 0
    assert v["lift_crowd"] >= 1.2, v


@pytest.mark.slow
def test_start_clearance_is_learned_from_pybullet_tries(tmp_path):
    """Starts inside the mug never run, starts high above it always do; the same seed, the same tries."""
    import numpy as np

    from affordlake.lake import Lake
    from affordlake.models.clearance import ClearanceParams, fit_clearance
    from affordlake.schemas.tool_orientation import DOWN, FORWARD
    from affordlake.sim_logger.episode import SimParams

    low, high = np.array([-0.15, -0.1, 0.0]), np.array([0.05, 0.1, 0.2])
    params = ClearanceParams(samples=300)
    down = json.dumps(SimParams(video=False).for_tool(DOWN).to_json())
    clearance = fit_clearance(Lake(tmp_path), "025_mug", low, high, 0, "support", params,
                              sim_params=down)  # fmt: skip
    assert 0.2 < clearance.share < 0.98  # the start box reaches into the mug, not everywhere
    inside, above, far = clearance.probability(
        [[0.0, 0.0, 0.04], [0.0, 0.0, 0.19], [-0.15, 0.0, 0.19]]
    )
    assert inside == 0.0 and above == 1.0 and far == 1.0
    low_tries = clearance.starts[:, 2] < 0.02  # below the table clearance: never starts
    assert low_tries.sum() > 10 and not clearance.clear[low_tries].any()
    again = fit_clearance(Lake(tmp_path), "025_mug", low, high, 0, "support", params,
                          sim_params=down)  # fmt: skip
    assert np.array_equal(again.clear, clearance.clear)
    # the same numbers from the centroid (4 cm higher): the bottom of the box clears
    centroid = fit_clearance(Lake(tmp_path), "025_mug", low, high, 0, "centroid", params,
                             sim_params=down)  # fmt: skip
    far_low = (centroid.starts[:, 2] < 0.02) & (centroid.starts[:, 0] < -0.1)
    assert far_low.sum() > 3 and centroid.clear[far_low].all()
    # the lake's sim_params pose the hand: pointing forward it reaches 3.6 cm below the tool
    # point, so the table clearance is 4.5 cm and the starts between 2 and 4.5 cm never run
    forward_params = json.dumps(SimParams(video=False).for_tool(FORWARD).to_json())
    forward = fit_clearance(Lake(tmp_path), "025_mug", low, high, 0, "support", params,
                            sim_params=forward_params)  # fmt: skip
    between = (forward.starts[:, 2] > 0.02) & (forward.starts[:, 2] < 0.045)
    far = forward.starts[:, 0] < -0.1
    assert (between & far).sum() > 3 and not forward.clear[between].any()
    assert clearance.clear[between & far].all()  # the same tries pointing down start


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


@pytest.mark.slow
@pytest.mark.skipif(CHROMIUM is None, reason="Debian's chromium is not installed")
def test_report_opens_in_chromium_with_every_figure_rendered(labelled, tmp_path, capsys):
    from playwright.sync_api import sync_playwright

    from affordlake.models.report import FIGURES

    lake, model = labelled
    out = tmp_path / "report"
    assert main(["report", "--lake", str(lake), "--model", str(model), "--out", str(out)]) == 0
    assert str(out / "report.html") in capsys.readouterr().out
    md = (out / "report.md").read_text()
    assert "simulated crowd" in md and "Table III" in md and "(paper)" in md
    assert "## Dataset fidelity" in md and "canonical nothing (paper)" in md
    assert "## What simulated labels can and cannot show" in md
    for protocol in ("paper's protocol", "primary (grouped folds)", "raw_units", "tuned_gamma"):
        assert f"| {protocol} |" in md
    assert "standardised inputs, gamma 2, C 1, 4 ungrouped folds" in md
    for stem, _ in FIGURES:
        assert f"figures/{stem}.png" in md and (out / "figures" / f"{stem}.png").stat().st_size
    page_html = (out / "report.html").read_text()
    assert "http://" not in page_html and "https://" not in page_html

    handler = functools.partial(_Quiet, directory=str(out))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    requests: list[str] = []
    try:
        with sync_playwright() as pw:
            browser = pw.chromium.launch(
                executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS
            )
            try:
                page = browser.new_page(viewport={"width": 1280, "height": 900})
                page.on("request", lambda r: requests.append(r.url))
                page.goto(f"http://127.0.0.1:{server.server_port}/report.html")
                page.wait_for_load_state("load")
                figures = page.evaluate(
                    """[...document.querySelectorAll('figure')].map(f => {
                        const img = f.querySelector('img');
                        return {name: f.dataset.figure, ok: img.complete,
                                w: img.naturalWidth, h: img.naturalHeight};
                    })"""
                )
                assert [f["name"] for f in figures] == [stem for stem, _ in FIGURES]
                for f in figures:
                    assert f["ok"] and f["w"] > 300 and f["h"] > 200, f
                assert page.is_visible("#simulated-banner")
                shot = tmp_path / "report.png"
                page.screenshot(path=str(shot), full_page=True)
            finally:
                browser.close()
    finally:
        server.shutdown()
    from PIL import Image

    image = Image.open(shot).convert("L")
    assert image.height > 3000  # tables and six figures, one under another
    assert sum(1 for n in image.histogram() if n) > 20  # drawn, not blank
    # the page itself and inline data: nothing else was requested
    assert [u for u in requests if not u.startswith("data:")] == [
        f"http://127.0.0.1:{server.server_port}/report.html"
    ]
