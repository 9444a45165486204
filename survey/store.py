"""The web survey's answer store: one SQLite file in WAL mode, one transaction per answer.

Why SQLite: a survey takes a few answers a second at most, must not lose one
that it acknowledged (the server may be killed at any time), and must enforce
"at most 10 per participant" and "one per participant+episode" even when one
participant submits from several tabs at once. ``BEGIN IMMEDIATE`` takes the
write lock before the count is read, so check and insert are one atomic step;
``synchronous=FULL`` makes every acknowledged commit durable.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import sqlite3
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, Literal

SCHEMA = """
CREATE TABLE IF NOT EXISTS answers (
  seq INTEGER PRIMARY KEY AUTOINCREMENT,
  response_id TEXT NOT NULL UNIQUE,
  episode_id TEXT NOT NULL,
  participant_id TEXT NOT NULL,
  valid_labels TEXT NOT NULL,
  canonical_label TEXT NOT NULL,
  freeform TEXT NOT NULL,
  robot_familiarity TEXT NOT NULL,
  sex TEXT NOT NULL,
  english_first INTEGER NOT NULL,
  submitted_at TEXT NOT NULL,
  work_time_s REAL,
  video_ended INTEGER NOT NULL,
  attention_check INTEGER NOT NULL DEFAULT 0,
  passed_quality_checks INTEGER NOT NULL,
  quality_reason TEXT,
  exported_batch TEXT,
  UNIQUE (participant_id, episode_id)
);
CREATE INDEX IF NOT EXISTS answers_by_episode ON answers (episode_id);
CREATE TABLE IF NOT EXISTS flagged_participants (
  participant_id TEXT PRIMARY KEY,
  reason TEXT NOT NULL,
  flagged_at TEXT NOT NULL
);
"""

Outcome = Literal["created", "duplicate", "cap"]


@dataclass(frozen=True)
class InsertResult:
    outcome: Outcome
    response_id: str | None
    passed_quality_checks: bool = True


def response_id_for(participant_id: str, episode_id: str) -> str:
    """Stable id: the same participant+episode always gets the same response id."""
    digest = hashlib.sha256(f"web\0{participant_id}\0{episode_id}".encode()).hexdigest()
    return f"web-{digest[:24]}"


def utc_now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


class AnswerStore:
    """All access to ``answers.sqlite``; a fresh connection per call, so any thread may use it."""

    def __init__(self, path: Path, busy_timeout_s: float = 30.0) -> None:
        self.path = Path(path)
        self.busy_timeout_s = busy_timeout_s
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with contextlib.closing(self._open()) as con:
            con.execute("PRAGMA journal_mode=WAL")
            con.executescript(SCHEMA)

    def _open(self) -> sqlite3.Connection:
        con = sqlite3.connect(self.path, timeout=self.busy_timeout_s, isolation_level=None)
        con.execute("PRAGMA synchronous=FULL")
        con.execute(f"PRAGMA busy_timeout={int(self.busy_timeout_s * 1000)}")
        con.row_factory = sqlite3.Row
        return con

    @contextlib.contextmanager
    def _write(self) -> Iterator[sqlite3.Connection]:
        """One write transaction, holding SQLite's write lock from its first statement."""
        with contextlib.closing(self._open()) as con:
            con.execute("BEGIN IMMEDIATE")
            try:
                yield con
            except BaseException:
                con.execute("ROLLBACK")
                raise
            con.execute("COMMIT")

    def insert(
        self,
        answer: Mapping[str, Any],
        *,
        cap: int,
        attention: Mapping[str, frozenset[str]] | None = None,
    ) -> InsertResult:
        """Store one answer unless it is a duplicate or the participant reached ``cap``.

        ``attention`` maps attention-check episode ids to the canonical labels
        that pass; a wrong answer there flags the participant, and all their
        answers (before and after) carry ``passed_quality_checks = false``.
        """
        attention = attention or {}
        pid, eid = answer["participant_id"], answer["episode_id"]
        rid = response_id_for(pid, eid)
        with self._write() as con:
            if con.execute(
                "SELECT 1 FROM answers WHERE participant_id = ? AND episode_id = ?", (pid, eid)
            ).fetchone():
                return InsertResult("duplicate", rid)
            (count,) = con.execute(
                "SELECT count(*) FROM answers WHERE participant_id = ?", (pid,)
            ).fetchone()
            if count >= cap:
                return InsertResult("cap", None)
            reasons: list[str] = []
            if not answer.get("video_ended", True):
                reasons.append("video not watched to the end")
            is_check = eid in attention
            if is_check and answer["canonical_label"] not in attention[eid]:
                reason = f"failed attention check on episode {eid}"
                con.execute(
                    "INSERT OR IGNORE INTO flagged_participants VALUES (?, ?, ?)",
                    (pid, reason, utc_now()),
                )
                con.execute(
                    "UPDATE answers SET passed_quality_checks = 0,"
                    " quality_reason = coalesce(quality_reason || '; ', '') || ?"
                    " WHERE participant_id = ?",
                    (reason, pid),
                )
            flag = con.execute(
                "SELECT reason FROM flagged_participants WHERE participant_id = ?", (pid,)
            ).fetchone()
            if flag:
                reasons.append(flag["reason"])
            con.execute(
                "INSERT INTO answers (response_id, episode_id, participant_id, valid_labels,"
                " canonical_label, freeform, robot_familiarity, sex, english_first, submitted_at,"
                " work_time_s, video_ended, attention_check, passed_quality_checks, quality_reason)"
                " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                (
                    rid,
                    eid,
                    pid,
                    json.dumps(list(answer["valid_labels"])),
                    answer["canonical_label"],
                    answer["freeform"],
                    answer["robot_familiarity"],
                    answer["sex"],
                    int(bool(answer["english_first"])),
                    answer.get("submitted_at") or utc_now(),
                    answer.get("work_time_s"),
                    int(bool(answer.get("video_ended", True))),
                    int(is_check),
                    int(not reasons),
                    "; ".join(reasons) or None,
                ),
            )
            return InsertResult("created", rid, not reasons)

    def _read(self, sql: str, params: tuple = ()) -> list[sqlite3.Row]:
        with contextlib.closing(self._open()) as con:
            return con.execute(sql, params).fetchall()

    def answered_by(self, participant_id: str) -> list[str]:
        rows = self._read(
            "SELECT episode_id FROM answers WHERE participant_id = ? ORDER BY seq",
            (participant_id,),
        )
        return [r["episode_id"] for r in rows]

    def last_answer(self, participant_id: str) -> dict[str, Any] | None:
        rows = self._read(
            "SELECT robot_familiarity, sex, english_first FROM answers"
            " WHERE participant_id = ? ORDER BY seq DESC LIMIT 1",
            (participant_id,),
        )
        if not rows:
            return None
        row = dict(rows[0])
        row["english_first"] = bool(row["english_first"])
        return row

    def counts_by_episode(self) -> dict[str, int]:
        rows = self._read("SELECT episode_id, count(*) AS n FROM answers GROUP BY episode_id")
        return {r["episode_id"]: r["n"] for r in rows}

    def rows(self, *, unexported_only: bool = False) -> list[dict[str, Any]]:
        where = "WHERE exported_batch IS NULL" if unexported_only else ""
        out = []
        for r in self._read(f"SELECT * FROM answers {where} ORDER BY seq"):
            row = dict(r)
            row["valid_labels"] = json.loads(row["valid_labels"])
            for key in ("english_first", "video_ended", "attention_check", "passed_quality_checks"):
                row[key] = bool(row[key])
            out.append(row)
        return out

    def mark_exported(self, response_ids: list[str], batch_id: str) -> None:
        with self._write() as con:
            con.executemany(
                "UPDATE answers SET exported_batch = ? WHERE response_id = ?",
                [(batch_id, rid) for rid in response_ids],
            )
