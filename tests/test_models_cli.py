"""`affordlake train` / `predict` on small lakes: the artifact, determinism, skops trust, bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from cli_helpers import one_error
from models_helpers import rule_lake
from toy_lake import make_lake

from affordlake.cli import main
from affordlake.errors import AffordlakeError
from affordlake.models import persist
from affordlake.models.predict import load_model, predict_labels

SETS = ("actions", "effects", "combined")
CANONICAL_KEYS = {"svm", "nearest_neighbor", "random_forest", "most_common", "chance"}
CANONICAL_KEYS |= {"nothing_share"}  # Table III's baseline as the paper defines it


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("models_cli")
    lake = rule_lake(root / "lake", episodes=60, responses_per_episode=2).root
    out = root / "model"
    assert main(["train", "--lake", str(lake), "--out", str(out), "--labels", "2",
                 "--permutations", "9"]) == 0  # fmt: skip
    return lake, out


@pytest.mark.slow
def test_train_writes_the_model_folder_in_the_documented_shape(trained):
    lake, out = trained
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["README.md", "model.json", "metrics.json"]
        + [f"{kind}_{s}.skops" for kind in ("valid", "canonical") for s in SETS]
    )
    info = json.loads((out / "model.json").read_text())
    assert info["vocabulary"] == ["nothing", "push", "tip"]
    assert sorted(info["labels"]) == ["nothing", "push"]  # the 2 most common
    assert info["features"]["combined"][:2] == ["a_x0", "a_y0"] and info["units"]["e_qw"]
    assert info["lake"]["snapshot_id"] == 1 and info["lake"]["tables"]["responses"] == 120
    assert info["lake"]["training_rows"] == 120 and len(info["lake"]["training_rows_sha256"]) == 64
    assert {"scikit-learn", "skops", "numpy"} <= set(info["libraries"])
    assert info["params"]["svm"] == {"gamma": 2.0, "C": 1.0, "nystroem_above": 5000,
                                     "nystroem_components": 200, "ridge_alpha": 1.0, "tol": 0.001}  # fmt: skip
    assert info["seed"] == 0 and info["estimator"] == "exact_svc"
    metrics = json.loads((out / "metrics.json").read_text())
    for block in (metrics, metrics["paper_protocol"]):
        for s in SETS:
            per = block["valid_labels"][s]["per_label"]
            assert set(per) == {"nothing", "push"}
            assert 0 <= block["valid_labels"][s]["macro_auroc"] <= 1
            assert set(block["canonical"][s]) == CANONICAL_KEYS
            assert block["canonical"][s]["chance"] == 0.5
            nothing = block["canonical"][s]["nothing_share"]
            assert 0.0 < nothing < 1.0 and nothing == block["canonical"]["effects"]["nothing_share"]
    push = metrics["valid_labels"]["effects"]["per_label"]["push"]
    # standardised, gamma = 2 (the paper's): a narrow kernel in 7 unit-variance
    # dimensions, so a one-feature threshold is learned less well than in raw units
    assert push["auroc"] > 0.7 and push["p_value"] == 0.1  # 9 permutations: p >= 1/10
    raw = metrics["variants"]["raw_units"]["valid_labels"]["effects"]["per_label"]["push"]
    assert raw["auroc"] > 0.95 and raw["p_value"] is None
    assert (
        metrics["paper_protocol"]["valid_labels"]["effects"]["per_label"]["push"]["p_value"] is None
    )
    assert metrics["valid_labels"]["actions"]["macro_auroc"] < 0.7
    assert metrics["canonical"]["effects"]["random_forest"] > 0.9
    # the rule lake's sim_params name no frame: episodes from before schema 3
    assert info["action_frame"] == "centroid" and info["protocol"]["scaling"] == "standard"
    card = (out / "README.md").read_text()
    assert "simulated crowd" in card and "Table III" in card


@pytest.mark.slow  # two more trainings (~50 s on 2 cores): `make test` runs it
def test_same_lake_and_seed_give_the_same_metrics_bytes(trained, tmp_path):
    lake, out = trained
    again = tmp_path / "again"
    args = ["train", "--lake", str(lake), "--labels", "2", "--permutations", "9"]
    assert main([*args, "--out", str(again)]) == 0
    assert (again / "metrics.json").read_bytes() == (out / "metrics.json").read_bytes()
    # another seed, onto the existing model folder: other metrics, the folder replaced whole
    (again / "stale.txt").write_text("left by hand")
    assert main([*args, "--out", str(again), "--seed", "1"]) == 0
    assert (again / "metrics.json").read_bytes() != (out / "metrics.json").read_bytes()
    assert json.loads((again / "model.json").read_text())["seed"] == 1
    assert not (again / "stale.txt").exists()
    assert not list(tmp_path.glob(".again*"))


@pytest.mark.slow
def test_predict_gives_calibrated_probabilities_and_l_best(trained, capsys):
    lake, out = trained
    capsys.readouterr()
    pushed = "0,0,0,0,0,0"
    assert main(["predict", "--model", str(out), "--action", pushed,
                 "--effect", "0.2,0,0,0,0,0,1", "--format", "json"]) == 0  # fmt: skip
    result = json.loads(capsys.readouterr().out)
    # standardised inputs with gamma = 2 (the paper's) make a local kernel: less
    # confident than raw units were (> 0.8), still on the right side
    assert result["best"] == "push"
    assert result["probabilities"]["push"] > 0.5 > result["probabilities"]["nothing"]
    # an episode it was trained on, pushed (dx > 0) or not: far from a made-up point,
    # where that local kernel knows nothing, the effect model must get these right
    from affordlake.models.predict import episode_features

    for episode_id in ("ep0000", "ep0001", "ep0002", "ep0003"):
        action, effect, _ = episode_features(lake, episode_id)
        got = predict_labels(out, action, effect, "effects")
        assert got["best"] == ("push" if effect[0] > 0 else "nothing"), (episode_id, got)
    assert set(got) >= {"probabilities", "best"}
    assert main(["predict", "--model", str(out), "--episode", "ep0000", "--lake", str(lake)]) == 0
    text = capsys.readouterr().out
    assert "<- l_best" in text and "push" in text and "nothing" in text


@pytest.mark.slow
def test_loading_refuses_an_untrusted_type(trained, tmp_path):
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import FunctionTransformer
    from sklearn.svm import SVC

    path = tmp_path / "evil.skops"
    persist.save(make_pipeline(FunctionTransformer(_not_a_model_type), SVC()), path)
    with pytest.raises(
        AffordlakeError, match="refusing to load untrusted types .*_not_a_model_type"
    ):
        persist.load(path)
    model_dir = tmp_path / "model"
    shutil.copytree(trained[1], model_dir)
    shutil.copy(path, model_dir / "valid_effects.skops")
    with pytest.raises(AffordlakeError, match="untrusted"):
        load_model(model_dir)
    assert sorted(load_model(trained[1]).labels) == ["nothing", "push"]


def _not_a_model_type(x):
    return x


@pytest.mark.slow
def test_bad_input_gives_one_clear_error_each(trained, tmp_path, capsys):
    lake, out = trained
    empty = make_lake(tmp_path / "empty", [], labels=["nothing", "push"]).root
    assert "training_set has no rows" in one_error(capsys, ["train", "--lake", str(empty),
                                                         "--out", str(tmp_path / "m0")])  # fmt: skip
    small = rule_lake(tmp_path / "small", episodes=5).root
    assert "lake too small" in one_error(capsys, ["train", "--lake", str(small), "--out",
                                               str(tmp_path / "m1")])  # fmt: skip
    line = one_error(capsys, ["train", "--lake", str(lake), "--out", str(tmp_path / "m2"),
                           "--labels", "3", "--permutations", "0"])  # fmt: skip
    assert "'tip' has no positive responses" in line
    assert not (tmp_path / "m2").exists() and not list(tmp_path.glob(".m2*"))
    other = rule_lake(
        tmp_path / "other", episodes=20, vocabulary=("nothing", "push", "tip", "hit")
    ).root
    line = one_error(
        capsys, ["predict", "--model", str(out), "--episode", "ep0000", "--lake", str(other)]
    )
    assert "vocabulary" in line and "retrain" in line
    assert "no such episode" in one_error(capsys, ["predict", "--model", str(out), "--episode", "nope",
                                                "--lake", str(lake)])  # fmt: skip
    assert "expected 7" in one_error(capsys, ["predict", "--model", str(out), "--action",
                                           "0,0,0,0,0,0", "--effect", "1,2"])  # fmt: skip
    line = one_error(capsys, ["select-action", "--model", str(out), "--lake", str(lake),
                           "--object", "025_mug", "--label", "catch"])  # fmt: skip
    assert "'catch': not modelled" in line
    line = one_error(capsys, ["select-action", "--model", str(out), "--lake", str(lake),
                           "--object", "999_nothing", "--label", "push"])  # fmt: skip
    assert "'999_nothing': no episodes of it" in line and "025_mug" in line


@pytest.mark.slow
def test_every_metrics_block_names_its_protocol(trained):
    _, out = trained
    metrics = json.loads((out / "metrics.json").read_text())
    paper = {"scaling": "standard", "gamma": 2.0, "C": 1.0, "folds": "ungrouped", "n_splits": 4}
    assert metrics["paper_protocol"]["valid_labels"]["protocol"] == paper
    assert metrics["paper_protocol"]["canonical"]["protocol"] == paper
    primary = {**paper, "folds": "grouped"}
    assert metrics["valid_labels"]["protocol"] == primary
    assert metrics["canonical"]["protocol"] == primary
    variants = metrics["variants"]
    assert variants["raw_units"]["valid_labels"]["protocol"] == {**primary, "scaling": "none"}
    assert variants["raw_units"]["canonical"]["protocol"]["scaling"] == "none"
    assert variants["tuned_gamma"]["valid_labels"]["protocol"] == {**primary, "gamma": "tuned"}
    tuned = variants["tuned_gamma"]["valid_labels"]["effects"]["per_label"]["push"]
    assert len(tuned["gamma_per_fold"]) == 4
    for block in (metrics["valid_labels"], metrics["paper_protocol"]["valid_labels"]):
        for s in SETS:
            lo, hi = block[s]["macro_auroc_ci95"]
            assert lo <= block[s]["macro_auroc"] <= hi
        d = block["effects_minus_actions"]
        assert d["ci95"][0] <= d["macro_auroc_difference"] <= d["ci95"][1]
        assert d["macro_auroc_difference"] == pytest.approx(
            block["effects"]["macro_auroc"] - block["actions"]["macro_auroc"], abs=1e-6
        )


@pytest.mark.slow
def test_a_lake_of_two_action_frames_is_refused_in_one_line(tmp_path, capsys):
    lake = rule_lake(tmp_path / "mixed", episodes=40, frames=("support", "centroid")).root
    err = one_error(capsys, ["train", "--lake", str(lake), "--out", str(tmp_path / "m"),
                          "--labels", "2", "--permutations", "0"])  # fmt: skip
    assert "two action frames (20 centroid, 20 support)" in err
    assert not (tmp_path / "m").exists()


@pytest.mark.slow
def test_a_lake_of_two_tool_orientations_is_refused_in_one_line(tmp_path, capsys):
    lake = rule_lake(tmp_path / "mixed", episodes=40, tools=("down", "forward", None)).root
    err = one_error(capsys, ["train", "--lake", str(lake), "--out", str(tmp_path / "m"),
                          "--labels", "2", "--permutations", "0"])  # fmt: skip
    assert "two tool orientations (27 down, 13 forward)" in err  # unrecorded: down
    assert not (tmp_path / "m").exists()


@pytest.mark.slow
def test_a_support_frame_lake_trains_and_records_its_frame(tmp_path, capsys):
    lake = rule_lake(tmp_path / "support", episodes=40, frames=("support",)).root
    out = tmp_path / "m"
    capsys.readouterr()
    assert main(["train", "--lake", str(lake), "--out", str(out), "--labels", "2",
                 "--permutations", "0", "--format", "json"]) == 0  # fmt: skip
    captured = capsys.readouterr()
    summary = json.loads(captured.out)  # the progress bar is on stderr, not in the JSON
    assert summary["action_frame"] == "support" and summary["training_rows"] == 40
    # 2 labels x 3 feature sets x 4 protocols, Table III's 3 blocks, the final fit
    assert "training" in captured.err and "28/28" in captured.err
    assert set(summary["macro_auroc"]) == {"paper's protocol", "primary (grouped folds)",
                                           "raw_units", "tuned_gamma"}  # fmt: skip
    info = json.loads((out / "model.json").read_text())
    assert info["action_frame"] == "support" and info["tool_orientation"] == "down"
    # an episode whose tool pointed forward is another robot's: the down model refuses it
    forward = rule_lake(tmp_path / "forward", episodes=4, frames=("support",), tools=("forward",))
    err = one_error(capsys, ["predict", "--model", str(out), "--lake", str(forward.root),
                             "--episode", "ep0000"])  # fmt: skip
    assert "its tool pointed forward, the model was trained on episodes with the tool" in err


@pytest.mark.slow
def test_train_records_its_quality_policy_and_the_other_s_headline(tmp_path, capsys):
    """Every 4th answer flagged for its canonical label: strict trains on 90 of 120 rows,
    paper on all; each metrics.json holds the other policy's Fig. 9 and Table III, and the
    report shows both rows."""
    lake = rule_lake(tmp_path / "lake", episodes=60, responses_per_episode=2, flag_every=4).root
    runs = {}
    for policy in ("paper", "strict"):
        out = tmp_path / f"model-{policy}"
        assert main(["train", "--lake", str(lake), "--out", str(out), "--labels", "2",
                     "--permutations", "0", "--quality-policy", policy, "-q"]) == 0  # fmt: skip
        runs[policy] = (
            json.loads((out / "model.json").read_text()),
            json.loads((out / "metrics.json").read_text()),
        )
    for policy, other, rows, other_rows in (("paper", "strict", 120, 90),
                                            ("strict", "paper", 90, 120)):  # fmt: skip
        info, metrics = runs[policy]
        assert info["quality_policy"] == metrics["quality_policy"] == policy
        assert info["lake"]["query_params"]["quality_policy"] == policy
        assert info["lake"]["training_rows"] == rows
        block = metrics["other_quality_policy"]
        assert (block["quality_policy"], block["training_rows"]) == (other, other_rows)
        assert block["same_rows"] is False
        # the other policy's headline is the other model's own number
        mine = runs[other][1]["paper_protocol"]["valid_labels"]["effects"]["macro_auroc"]
        assert block["paper_protocol"]["valid_labels"]["effects"]["macro_auroc"] == mine
        assert block["canonical"]["effects"]["svm"] == runs[other][1]["canonical"]["effects"]["svm"]
        for s in SETS:
            folds = metrics["valid_labels"][s]["fold_macro"]
            assert len(folds["fold_auroc"]) == 4 and len(folds["tpr"]) == 101
            assert folds["auroc"] == pytest.approx(sum(folds["fold_auroc"]) / 4, abs=1e-5)
    report = tmp_path / "report"
    assert main(["report", "--lake", str(lake), "--model", str(tmp_path / "model-paper"),
                 "--out", str(report)]) == 0  # fmt: skip
    md = (report / "report.md").read_text()
    assert "| paper (this model) | 120 |" in md and "| strict | 90 |" in md
    assert "| paper | kept | 120 |" in md and "| strict | canonical_outside_valid | 30 |" in md
    assert "use the model's, paper; the dataset, fidelity and participant tables" in md
