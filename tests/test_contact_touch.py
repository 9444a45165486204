"""Contact that means touch: zero-force manifold points are not contact (schemas/contact.py)."""

from __future__ import annotations

import json
from datetime import UTC, datetime

import numpy as np
import pytest

from affordlake import ducklake_catalog as catalog
from affordlake import tables
from affordlake.cli import main
from affordlake.errors import AffordlakeError
from affordlake.lake import Lake
from affordlake.schemas.contact import TOUCH_FORCE_N, is_touch
from affordlake.schemas.tool_orientation import DOWN

# Seed 0's mug episode 8: the fingers stay within the contact margin of the mug for
# hundreds of steps, every point at 0.0 N, and the mug does not move.
MANIFOLD_ONLY = ("025_mug", 8)
PUSHED = ("025_mug", 1)  # the same mug, pushed 4.6 cm


def _written(rec, tmp_path):
    from affordlake.sim_logger.mcap_writer import episode_metadata, write_episode_mcap
    from affordlake.sim_logger.objects import default_catalog

    spec = next(s for s in default_catalog() if s.object_id == rec.object_id)
    path = tmp_path / f"{rec.episode_id}.mcap"
    write_episode_mcap(path, rec, [], episode_metadata(rec, spec.metadata(), "", {}))
    return path


def _row(path):
    from affordlake.ingest.episode_rows import episode_row
    from affordlake.sim_logger.reader import read_metadata

    meta = read_metadata(path)
    row, _ = episode_row(meta, mcap_path="x", sha256="0" * 64, size=1, now=datetime.now(UTC))
    return meta, row


@pytest.mark.slow
def test_zero_force_manifold_points_do_not_count_as_contact(sim_episode, tmp_path):
    from affordlake.sim_logger.episode import SimParams
    from affordlake.sim_logger.reader import read_episode
    from affordlake.survey.perception import cues_from_log

    rec = sim_episode(*MANIFOLD_ONLY, params=SimParams(video=False).for_tool(DOWN))  # as recorded
    forces = np.concatenate([c.forces for c in rec.contacts])
    assert len(rec.contacts) > 100 and np.all(forces == 0.0)  # points, but no force
    assert np.linalg.norm(rec.effect[:3]) < 1e-4  # and the mug did not move
    meta, row = _row(_written(rec, tmp_path))
    assert json.loads(meta["contacts"])["any_contact"] is True  # the log keeps every point
    assert row["any_contact"] is False and row["contact_steps"] == len(rec.contacts)
    log = read_episode(_written(rec, tmp_path))
    touch = cues_from_log(log)
    assert not touch.any_contact and touch.contact_s == 0.0 and touch.max_force_n == 0.0
    assert cues_from_log(log, touch_only=False).any_contact  # crowd version logged's reading

    pushed = sim_episode(*PUSHED, params=SimParams(video=False).for_tool(DOWN))
    _, row = _row(_written(pushed, tmp_path))
    assert row["any_contact"] is True and row["max_normal_force_n"] > 1.0
    assert cues_from_log(read_episode(_written(pushed, tmp_path))).any_contact


def test_the_threshold_is_a_force_not_a_point():
    assert not is_touch(0.0) and not is_touch(TOUCH_FORCE_N)
    assert is_touch(2 * TOUCH_FORCE_N)


def _as_version(lake: Lake, table: str, version: int, drop: tuple[str, ...] = ()) -> None:
    db = catalog.attach(lake, create=False)
    with catalog.cursor() as con:
        con.execute("BEGIN")
        for column in drop:
            con.execute(f"ALTER TABLE {db}.main.{table} DROP COLUMN {column}")
        con.execute(f"COMMENT ON TABLE {db}.main.{table} IS 'schema_version={version}; {table}'")
        con.execute("COMMIT")


def test_migrate_upgrades_episodes_2_any_contact_to_touch(tmp_path, capsys):
    from toy_lake import episode_row, make_lake

    episodes = [
        {"episode_id": "manifold", "any_contact": True, "contact_steps": 239},  # 0.0 N
        {
            "episode_id": "pushed",
            "any_contact": True,
            "contact_steps": 80,
            "max_normal_force_n": 4.0,
        },
        {"episode_id": "apart"},
    ]
    lake = make_lake(tmp_path, [{"response_id": "r1", "episode_id": "pushed"}], episodes=episodes)
    _as_version(lake, "episodes", 2)
    _as_version(lake, "responses", 2, drop=("crowd_version",))
    with pytest.raises(AffordlakeError, match="schema_version 2.*affordlake lake migrate"):
        tables.read_table(lake, "episodes")
    assert main(["lake", "migrate", "--lake", str(tmp_path)]) == 0
    assert "upgraded episodes, responses" in capsys.readouterr().out
    got = {r["episode_id"]: r for r in tables.read_table(lake, "episodes").to_pylist()}
    assert {k: r["any_contact"] for k, r in got.items()} == {
        "manifold": False,
        "pushed": True,
        "apart": False,
    }
    for spec in episodes:  # every other column as it was
        want = episode_row(**spec)
        kept = set(want) - {"any_contact"}
        assert {k: got[spec["episode_id"]][k] for k in kept} == {k: want[k] for k in kept}
    (response,) = tables.read_table(lake, "responses").to_pylist()
    assert response["crowd_version"] == "logged"  # every simulated answer before it
