"""``affordlake query`` / ``sql``: listing, parameters, formats, --wide, errors in one line."""

from __future__ import annotations

import csv
import io
import json

import pyarrow.parquet as pq
import pytest
from toy_lake import make_lake

from affordlake.cli import main
from affordlake.queries.named_queries import list_queries, parse


@pytest.fixture(scope="module")
def lake(tmp_path_factory):
    rows = [
        dict(response_id="r1", episode_id="e1", labels=["touch", "push"], canonical_label="push"),
        dict(response_id="r2", episode_id="e1", labels=["touch", "move"], canonical_label="move"),
        dict(response_id="r3", episode_id="e2", labels=["touch"], canonical_label="touch"),
    ]
    episodes = [
        dict(episode_id="e1", object_id="025_mug"),
        dict(episode_id="e2", object_id="077_rubiks_cube"),
    ]
    return make_lake(
        tmp_path_factory.mktemp("cli_lake"),
        rows,
        labels=["touch", "push", "move"],
        episodes=episodes,
    ).root


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_shows_every_query_with_defaults(capsys):
    code, out, _ = run(capsys, "query", "--list")
    assert code == 0
    for q in list_queries():
        assert q.name in out
    assert "--param min_labels=2" in out and "--param t=0.5" in out and "source=any" in out


def test_every_sql_file_documents_itself():
    names = {q.name for q in list_queries()}
    assert names == {
        "label_frequencies", "participant_stats", "cooccurrence", "cp_matrix", "hierarchy",
        "training_set", "episode_labels", "episode_outcomes", "distractor_moves",
        "quality_checks",
    }  # fmt: skip
    for q in list_queries():
        assert q.summary and len(q.doc) > 100, q.name
        for p in q.params:
            assert p.description, (q.name, p.name)
    assert (
        "P(a | b)"
        in parse("cp_matrix", next(q.sql for q in list_queries() if q.name == "cp_matrix")).doc
    )


def test_header_must_declare_exactly_the_parameters_used():
    with pytest.raises(ValueError, match="differ from declared"):
        parse("x", "-- x: test\n-- @param a INTEGER = 1 : a\nSELECT $a + $b\n")
    with pytest.raises(ValueError, match="differ from declared"):
        parse("x", "-- x: test\n-- @param a INTEGER = 1 : a\nSELECT 1 -- $a only in a comment\n")
    with pytest.raises(ValueError, match="first line"):
        parse("x", "SELECT 1\n")
    q = parse("x", "-- x: test\n-- @param s VARCHAR = 'it''s' : s\n-- @matrix v\nSELECT $s\n")
    assert q.params[0].default == "it's" and q.matrix_value == "v"


def test_csv_and_params(lake, capsys):
    code, out, err = run(capsys, "query", "cooccurrence", "--lake", str(lake), "--format", "csv",
                       "--param", "min_labels=1")  # fmt: skip
    assert code == 0, err
    rows = list(csv.DictReader(io.StringIO(out)))
    assert len(rows) == 9
    got = {(r["a"], r["b"]): int(r["value"]) for r in rows}
    assert (
        got[("touch", "touch")] == 3 and got[("touch", "push")] == 1 and got[("push", "move")] == 0
    )


def test_wide_pivot(lake, capsys):
    code, out, _ = run(
        capsys, "query", "cp_matrix", "--lake", str(lake), "--wide", "--format", "json"
    )
    assert code == 0
    rows = json.loads(out)
    assert [r["a"] for r in rows] == ["touch", "push", "move"]
    assert list(rows[0]) == ["a", "touch", "push", "move"]
    assert rows[0]["push"] == 1.0 and rows[1]["touch"] == 0.5 and rows[1]["move"] == 0.0


def test_table_format_and_lists(lake, capsys):
    code, out, _ = run(capsys, "query", "episode_labels", "--lake", str(lake))
    assert code == 0
    lines = out.splitlines()
    assert lines[0].split() == [
        "episode_id",
        "object_id",
        "responses",
        "labels",
        "canonical_label",
        "canonical_votes",
    ]
    assert "[touch]" in lines[2] and lines[-1] == "(2 rows)"
    code, out, _ = run(capsys, "query", "episode_labels", "--lake", str(lake), "--format", "csv",
                       "--param", "majority=0.4")  # fmt: skip
    assert "touch;push;move" in out


def test_parquet_out_is_written(lake, tmp_path, capsys):
    target = tmp_path / "out" / "ts.parquet"
    code, _, _ = run(capsys, "query", "training_set", "--lake", str(lake), "--format", "parquet",
                     "--out", str(target))  # fmt: skip
    assert code == 0
    table = pq.read_table(target)
    assert table.column("response_id").to_pylist() == ["r1", "r2", "r3"]
    assert table.column("label_move").to_pylist() == [0, 1, 0]
    assert not [p for p in target.parent.iterdir() if p.name.startswith(".")]


def test_sql_counts_and_joins(lake, capsys):
    code, out, _ = run(capsys, "sql", "--lake", str(lake), "SELECT count(*) AS n FROM episodes",
                       "--format", "json")  # fmt: skip
    assert code == 0 and json.loads(out) == [{"n": 2}]
    join = (
        "SELECT e.object_id, count(*) AS responses FROM responses r "
        "JOIN episodes e USING (episode_id) GROUP BY ALL ORDER BY ALL"
    )
    code, out, _ = run(capsys, "sql", "--lake", str(lake), join, "--format", "csv")
    assert out.splitlines() == ['"object_id","responses"', '"025_mug",2', '"077_rubiks_cube",1']


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["query", "nosuch"], "unknown query 'nosuch'"),
        (["query", "cooccurrence", "--param", "bogus=1"], "has no parameter 'bogus'"),
        (["query", "cooccurrence", "--param", "min_labels=x"], "min_labels='x' is not integer"),
        (["query", "episode_labels", "--wide"], "not a matrix"),
        (["sql", "SELEC 1"], "sql: Parser Error"),
        (["sql", "SELECT * FROM nosuch"], "sql: Catalog Error"),
    ],
)
def test_errors_are_one_line_and_non_zero(lake, capsys, argv, message):
    code, out, err = run(capsys, *argv, "--lake", str(lake))
    assert code != 0 and out == ""
    assert err.startswith("affordlake: error: ") and message in err
    assert err.count("\n") == 1


def test_missing_lake_folder(tmp_path, capsys):
    code, _, err = run(capsys, "query", "cooccurrence", "--lake", str(tmp_path / "nope"))
    assert code != 0 and "no such folder" in err


@pytest.mark.slow
def test_report_writes_every_query_as_csv(lake, tmp_path):
    from affordlake.queries.all_outputs import write_report

    lines = write_report(lake, tmp_path, plots=False)
    names = {q.name for q in list_queries()}
    for name in names:
        assert (tmp_path / f"{name}.csv").exists()
    assert (tmp_path / "cp_matrix_wide.csv").read_text().splitlines()[
        0
    ] == '"a","touch","push","move"'
    assert len(lines) == len(names) + 2
