"""Load on the real server: 50 clients, 2,000 answers, a SIGKILL in the middle.

Bounded: every client retries a refused request at most ``MAX_TRIES`` times
(connection refused while the server is down), so the test cannot hang.
An answer acknowledged with 201 must survive the kill; a retry of an answer
whose 201 was lost in the kill gets 409 (stored once, never twice).
"""

from __future__ import annotations

import itertools
import queue
import signal
import sqlite3
import threading
import time

import httpx
import pytest
from survey_helpers import answer, free_port, start_server, video_lake

from affordlake.lake import Lake
from affordlake.survey.app import answers_path

CLIENTS = 50
ANSWERS = 2000
EPISODES = 12
MAX_TRIES = 400  # x 50 ms: 20 s of "server down" at most per answer
KILL_AFTER = 700  # acknowledged answers before the SIGKILL


@pytest.mark.slow
def test_50_clients_2000_answers_survive_a_kill(tmp_path):
    episodes = video_lake(tmp_path, episodes=EPISODES)
    # 200 participants x 10 episodes each = 2,000 distinct (participant, episode) pairs.
    plan = [
        (f"load{p:03d}", episodes[(p + k) % EPISODES])
        for p in range(ANSWERS // 10)
        for k in range(10)
    ]
    todo: queue.Queue = queue.Queue()
    # Interleave participants so one participant's answers come from several clients at once.
    for item in sorted(plan, key=lambda pe: (pe[1], pe[0])):
        todo.put(item)
    port = free_port()
    url = f"http://127.0.0.1:{port}/api/responses"
    acked: dict[tuple[str, str], str] = {}
    conflicts: list[tuple[str, str]] = []
    unexpected: list[tuple[tuple[str, str], object]] = []
    lock = threading.Lock()
    acked_count = itertools.count(1)
    killed = threading.Event()
    server = {"proc": start_server(tmp_path, port)}

    def client() -> None:
        with httpx.Client(timeout=10) as http:
            while True:
                try:
                    item = todo.get_nowait()
                except queue.Empty:
                    return
                for _ in range(MAX_TRIES):
                    try:
                        res = http.post(url, json=answer(item[1], item[0]))
                    except httpx.HTTPError:
                        time.sleep(0.05)
                        continue
                    with lock:
                        if res.status_code == 201:
                            acked[item] = res.json()["response_id"]
                            if next(acked_count) == KILL_AFTER:
                                killed.set()
                        elif res.status_code == 409:
                            conflicts.append(item)
                        else:
                            unexpected.append((item, res.status_code))
                    break
                else:
                    with lock:
                        unexpected.append((item, "gave up"))

    threads = [threading.Thread(target=client) for _ in range(CLIENTS)]
    for t in threads:
        t.start()
    try:
        assert killed.wait(120), "load never reached the kill point"
        server["proc"].send_signal(signal.SIGKILL)
        server["proc"].wait()
        acked_before_kill = dict(acked)
        server["proc"] = start_server(tmp_path, port)
        for t in threads:
            t.join(180)
        assert not any(t.is_alive() for t in threads)
    finally:
        server["proc"].kill()
        server["proc"].wait()

    assert unexpected == []
    with sqlite3.connect(answers_path(Lake(tmp_path))) as con:
        rows = con.execute("SELECT participant_id, episode_id, response_id FROM answers").fetchall()
    stored = {(p, e): rid for p, e, rid in rows}
    assert len(rows) == ANSWERS, "lost or extra answers"
    assert len(stored) == len(rows), "a participant+episode stored twice"
    assert set(stored) == set(plan)
    for item, rid in acked_before_kill.items():
        assert stored.get(item) == rid, f"acknowledged answer {item} lost in the kill"
    for item, rid in acked.items():
        assert stored[item] == rid
    # Every 409 is a retry whose first attempt committed but whose reply died with the server.
    assert len(acked) + len(conflicts) == ANSWERS
    print(
        f"\nload: {len(acked)} acknowledged, {len(conflicts)} committed-but-unacknowledged"
        f" (409 on retry), {len(acked_before_kill)} acknowledged before the SIGKILL"
    )
