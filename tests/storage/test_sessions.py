"""Session records: what the loop did is in SQLite, an episode at a time, and reads back."""

from __future__ import annotations

import json
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from teachrl.cli import app
from teachrl.core.relational import Atom
from teachrl.core.rq import RQConfig, RQLearner
from teachrl.errors import UserError
from teachrl.session.loop import StepReport, TeachingSession
from teachrl.storage.sessions import (
    SessionRecorder,
    default_store,
    list_sessions,
    load_session,
)
from teachrl.storage.vocabulary import load_vocabulary
from teachrl.tasks import get_task, make_env
from teachrl.teachers.protocol import BaseFeedbackSource, FeedbackEvent, StepView

VOCAB = load_vocabulary()
TASK = get_task("pickplace")


class Scripted(BaseFeedbackSource):
    name = "scripted"

    def __init__(self, script: dict[int, list[str]]) -> None:
        self.script = script

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        return [
            FeedbackEvent(view.time, p, VOCAB.lookup(p), self.name, 0.9, 1.0, {"n": view.step})
            for p in self.script.get(view.step, [])
        ]

    def ask(self, view: StepView, options: list[Atom]) -> Atom | None:
        return Atom("move", ("down",))


def record(path: Path, script: dict[int, list[str]], episodes: int = 2) -> list[StepReport]:
    reports: list[StepReport] = []
    with SessionRecorder(
        path,
        {
            "command": "test",
            "condition": "hd-rl-fb",
            "env": "kinematic",
            "seed": 4,
            "task": "pickplace",
            "extra": [1, 2],
        },
    ) as recorder:

        def on_step(r: StepReport) -> None:
            reports.append(r)
            recorder.on_step(r)

        s = TeachingSession(
            TASK,
            make_env(TASK, "kinematic", max_episode_steps=40),
            RQLearner(RQConfig()),
            np.random.default_rng(0),
            Scripted(script),
            on_step=on_step,
        )
        for _ in range(episodes):
            recorder.on_episode(s.run_episode(seed=11))
    return reports


def test_records_sessions_episodes_events_and_credits(tmp_path: Path) -> None:
    db = tmp_path / "s.sqlite"
    reports = record(
        db, {10: ["good", "blorp"], 20: ["terrible", "undo"], 25: ["up"], 30: ["grab"]}
    )
    (summary,) = list_sessions(db)
    assert summary["command"] == "test" and summary["seed"] == 4 and summary["episodes"] == 2
    assert summary["task"] == "pickplace"
    session = load_session(summary["id"], db)
    assert session["meta"]["extra"] == [1, 2] and session["ended"] is not None
    assert [e["episode"] for e in session["episodes"]] == [0, 1]
    first = session["episodes"][0]
    assert first["interventions"]["qualifier"] == 2 and first["interventions"]["unknown"] == 1
    events = [v for v in session["events"] if v["episode"] == 0]
    assert [v["text"] for v in events] == ["good", "blorp", "terrible", "undo", "up", "grab"]
    good, blorp, terrible, undo, up, grab = events
    # A grasp away from the block cannot apply: recorded with its meaning, marked refused.
    assert grab["meaning"] == "command grasp" and grab["extra"] == {"n": 30, "refused": True}
    assert good["kind"] == "qualifier" and good["reward"] == 10.0 and good["confidence"] == 0.9
    assert blorp["kind"] is None and blorp["meaning"] is None
    assert up["kind"] == "command" and up["meaning"] == "command move(up)"
    assert good["extra"] == {"n": 10}
    # The credits are the loop's: same steps, weights summing to one, Q changes as applied.
    (credit,) = reports[10].credits
    assert [c["step_time"] for c in good["credits"]] == pytest.approx(credit.times)
    assert sum(c["weight"] for c in good["credits"]) == pytest.approx(1.0)
    assert [c["delta"] for c in good["credits"]] == pytest.approx(
        [d for _, _, d, _ in credit.changes]
    )
    steps = {r.time: r.step for r in reports[:10]}
    assert [c["step"] for c in good["credits"]] == [steps[t] for t in credit.times]
    # Undo points at what it cancelled, with the opposite changes.
    assert undo["credits"] and all(c["undoes"] == terrible["id"] for c in undo["credits"])
    assert [c["delta"] for c in undo["credits"]] == pytest.approx(
        [-c["delta"] for c in terrible["credits"]]
    )
    # An undo gives no reward of its own; what it cancelled keeps its record
    assert terrible["reward"] == -50.0 and undo["reward"] == 0.0


def test_commits_each_episode_so_a_killed_process_keeps_them(tmp_path: Path) -> None:
    db = tmp_path / "killed.sqlite"
    script = f"""
import os, numpy as np
from teachrl.core.rq import RQLearner
from teachrl.session.loop import TeachingSession
from teachrl.storage.sessions import SessionRecorder
from teachrl.tasks import get_task, make_env
task = get_task("pickplace")
rec = SessionRecorder({str(db)!r}, {{"command": "killed"}})
s = TeachingSession(task, make_env(task, "kinematic", max_episode_steps=20), RQLearner(),
                    np.random.default_rng(0), None, on_step=rec.on_step)
for _ in range(2):
    rec.on_episode(s.run_episode(seed=1))
s.begin(seed=2); s.step()
os._exit(9)  # no close, no commit of the episode in progress
"""
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120)
    assert proc.returncode == 9, proc.stderr.decode()
    (summary,) = list_sessions(db)
    assert summary["episodes"] == 2 and summary["ended"] is None
    conn = sqlite3.connect(db)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    conn.close()


def test_default_store_is_in_the_user_data_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path))
    assert default_store() == tmp_path / "teachrl" / "sessions.sqlite"
    with SessionRecorder(None, {"command": "x"}) as r:
        assert r.path == default_store()
    assert default_store().exists()


def test_bad_stores_are_one_line_errors(tmp_path: Path) -> None:
    with pytest.raises(UserError, match="no session records there"):
        list_sessions(tmp_path / "none.sqlite")
    junk = tmp_path / "junk.sqlite"
    junk.write_text("this is not a database\n" * 100)
    with pytest.raises(UserError, match="not a teachrl session database"):
        list_sessions(junk)
    with pytest.raises(UserError, match="not a teachrl session database"):
        SessionRecorder(junk)
    db = tmp_path / "s.sqlite"
    SessionRecorder(db).close()
    with pytest.raises(UserError, match="no session 42"):
        load_session(42, db)


def test_a_damaged_or_foreign_store_is_refused_before_it_is_written(tmp_path: Path) -> None:
    """Another program's database with a ``sessions`` table, and a store with a page zeroed,
    are refused in one line by reading and by recording (they ended in tracebacks), and the
    foreign file is left as it was."""
    foreign = tmp_path / "other.sqlite"
    with sqlite3.connect(foreign) as conn:
        conn.execute("CREATE TABLE sessions (x)")
    before = foreign.read_bytes()
    for open_it in (list_sessions, SessionRecorder):
        with pytest.raises(UserError, match="its table sessions lacks command"):
            open_it(foreign)
    assert foreign.read_bytes() == before

    other = tmp_path / "users.sqlite"  # another program's database, none of our tables
    with sqlite3.connect(other) as conn:
        conn.execute("CREATE TABLE users (name)")
    before = other.read_bytes()
    with pytest.raises(UserError, match="it holds users"):
        SessionRecorder(other)
    assert other.read_bytes() == before

    good = tmp_path / "good.sqlite"
    record(good, {}, episodes=3)
    with sqlite3.connect(good) as conn:  # everything in the file, no WAL beside it
        conn.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        page = conn.execute("PRAGMA page_size").fetchone()[0]
    pages = good.stat().st_size // page
    assert pages >= 4
    damaged, refused = tmp_path / "damaged.sqlite", 0
    for n in range(1, pages):  # each page but the header's zeroed in turn
        data = bytearray(good.read_bytes())
        data[n * page : (n + 1) * page] = bytes(page)
        damaged.write_bytes(bytes(data))
        for open_it in (list_sessions, SessionRecorder):
            try:
                opened = open_it(damaged)
                if isinstance(opened, SessionRecorder):  # a page the records did not use
                    opened.close()
            except UserError as error:
                assert "the session records are damaged" in str(error), (n, error)
                assert "\n" not in str(error) and ".recover" in str(error)
                refused += 1
    assert refused >= pages  # most pages hold records: their loss is seen

    cut = tmp_path / "cut.sqlite"  # cut off half way: it was "not a teachrl session database"
    cut.write_bytes(good.read_bytes()[: pages // 2 * page])
    for open_it in (list_sessions, SessionRecorder):
        with pytest.raises(UserError, match=r"the session records are damaged .*\.recover"):
            open_it(cut)


def test_sessions_cli_lists_and_shows(tmp_path: Path) -> None:
    db = tmp_path / "s.sqlite"
    record(db, {5: ["excellent"], 8: ["w"]}, episodes=1)
    runner = CliRunner()
    listed = runner.invoke(app, ["sessions", "list", "--store", str(db), "--json"])
    assert listed.exit_code == 0, listed.output
    (row,) = json.loads(listed.output)
    shown = runner.invoke(app, ["sessions", "show", str(row["id"]), "--store", str(db), "--json"])
    assert shown.exit_code == 0, shown.output
    doc = json.loads(shown.output)
    assert [v["text"] for v in doc["events"]] == ["excellent", "w"]
    assert doc["events"][1]["meaning"] is None  # "w" is a key binding, not a phrase
    table = runner.invoke(app, ["sessions", "show", str(row["id"]), "--store", str(db)])
    assert table.exit_code == 0 and "excellent" in table.output
    missing = runner.invoke(app, ["sessions", "show", "99", "--store", str(db)])
    assert missing.exit_code == 2 and "no session 99" in missing.output
    # A refused command is shown refused, not as one the robot carried out.
    from teachrl.cli.sessions import _meaning

    said = {"meaning": "command move(up)", "extra": {"refused": True}}
    assert _meaning(said) == "command move(up) (refused: cannot apply there)"
    assert _meaning({**said, "extra": {}}) == "command move(up)"


class Pausing(Scripted):
    """Says "good" at step 5 with a 1.5 s pause the robot stands still for."""

    def poll(self, view: StepView) -> list[FeedbackEvent]:
        if view.step != 5:
            return []
        return [FeedbackEvent(view.time, "good", VOCAB.lookup("good"), self.name, pause=1.5)]


def test_the_robot_time_spent_waiting_is_recorded_per_episode(tmp_path: Path) -> None:
    db = tmp_path / "w.sqlite"
    with SessionRecorder(db, {"command": "test"}) as recorder:
        s = TeachingSession(
            TASK,
            make_env(TASK, "kinematic", max_episode_steps=20),
            RQLearner(RQConfig()),
            np.random.default_rng(0),
            Pausing({}),
        )
        report = s.run_episode(seed=3)
        recorder.on_episode(report)
    (summary,) = list_sessions(db)
    (episode,) = load_session(summary["id"], db)["episodes"]
    # the pause, plus the wall time of any answer the robot waited for (milliseconds here)
    assert report.waiting_time == pytest.approx(1.5, abs=0.05)
    assert episode["waiting_time"] == pytest.approx(report.waiting_time)
    assert episode["robot_time"] == pytest.approx(report.robot_time)


def test_a_schema_1_database_is_upgraded_in_place_and_keeps_its_records(tmp_path: Path) -> None:
    db = tmp_path / "old.sqlite"
    record(db, {}, episodes=1)
    conn = sqlite3.connect(db)
    # Rebuild the episodes table as schema 1 had it: no waiting_time.
    conn.executescript(
        "CREATE TABLE e1 AS SELECT session_id, episode, steps, robot_time, wall_time, reward,"
        " task_reward, success, outcome, stopped, interventions, new_states FROM episodes;"
        "DROP TABLE episodes; ALTER TABLE e1 RENAME TO episodes; PRAGMA user_version=1;"
    )
    conn.close()
    record(db, {}, episodes=1)  # opening it upgrades it, and the new session is recorded
    first, second = sorted(list_sessions(db), key=lambda s: s["id"])
    old = load_session(first["id"], db)["episodes"][0]
    assert old["waiting_time"] == 0.0 and old["steps"] > 0
    assert old["speed"] is None  # not known for what was recorded before speeds were
    (new,) = load_session(second["id"], db)["episodes"]
    assert new["speed"] == 1.0  # record()'s loop runs at the simulator's own speed
    with sqlite3.connect(db) as conn:
        assert conn.execute("PRAGMA user_version").fetchone()[0] == 3


def test_each_episode_is_recorded_with_the_speed_it_ran_at(tmp_path: Path) -> None:
    """The console changes the robot clock's speed between episodes; the record kept only the
    session's first, so its episodes' robot times could not be told apart."""
    import dataclasses

    from teachrl.session.loop import LoopConfig

    db = tmp_path / "s.sqlite"
    task = get_task("pickplace")
    env = make_env(task, "kinematic", max_episode_steps=20)
    with SessionRecorder(db, {"command": "test"}) as recorder:
        s = TeachingSession(
            task, env, RQLearner(), np.random.default_rng(0), None, LoopConfig(speed=0.25)
        )
        recorder.on_episode(s.run_episode(seed=1))
        s.config = dataclasses.replace(s.config, speed=0.5)
        recorder.on_episode(s.run_episode(seed=2))
    (summary,) = list_sessions(db)
    assert [e["speed"] for e in load_session(summary["id"], db)["episodes"]] == [0.25, 0.5]


def test_a_session_an_error_ended_is_listed_failed_with_its_error(tmp_path: Path) -> None:
    """It was listed as interrupted, like a Ctrl-C."""
    db = tmp_path / "s.sqlite"
    with pytest.raises(ValueError), SessionRecorder(db, {"command": "learn"}):
        raise ValueError("a task's mistake")
    with pytest.raises(KeyboardInterrupt), SessionRecorder(db, {"command": "learn"}):
        raise KeyboardInterrupt
    with SessionRecorder(db, {"command": "learn"}):
        pass
    rows = sorted(list_sessions(db), key=lambda r: r["id"])
    assert [r["status"] for r in rows] == ["failed", "interrupted", "finished"]
    failed = load_session(rows[0]["id"], db)
    assert failed["meta"]["error"] == "ValueError: a task's mistake"
    assert "error" not in load_session(rows[2]["id"], db)["meta"]


def _episode(i: int, success: bool) -> object:
    from types import SimpleNamespace

    return SimpleNamespace(
        episode=i, steps=3, robot_time=1.0, wall_time=0.1, reward=0.0, task_reward=0.0,
        success=success, outcome="x", stopped=False, interventions={}, new_states=0,
        waiting_time=0.0, speed=1.0,
    )  # fmt: skip


def test_a_steps_feedback_is_on_disk_before_its_episode_ends(tmp_path: Path) -> None:
    from types import SimpleNamespace

    db = tmp_path / "s.sqlite"
    recorder = SessionRecorder(db, {"command": "test"})
    event = FeedbackEvent(0.5, "good", VOCAB.lookup("good"), "scripted")
    step = SimpleNamespace(episode=0, step=1, time=0.5, events=[event], credits=[], refused=[])
    recorder.on_step(step)
    other = sqlite3.connect(db)  # another process's view: only what was committed
    try:
        assert other.execute("SELECT COUNT(*) FROM events").fetchone()[0] == 1
    finally:
        other.close()
        recorder.close()


def test_a_schema_2_database_is_given_the_speed_column(tmp_path: Path) -> None:
    db = tmp_path / "old2.sqlite"
    record(db, {}, episodes=1)
    with sqlite3.connect(db) as conn:
        conn.executescript("ALTER TABLE episodes DROP COLUMN speed; PRAGMA user_version=2;")
    record(db, {}, episodes=1)
    first, second = sorted(list_sessions(db), key=lambda s: s["id"])
    assert load_session(first["id"], db)["episodes"][0]["speed"] is None
    assert load_session(second["id"], db)["episodes"][0]["speed"] == 1.0


def test_statuses_success_rate_and_a_newer_store(tmp_path: Path) -> None:
    db = tmp_path / "s.sqlite"
    SessionRecorder(db, {"command": "teach"}).close(interrupted=True)  # teach's quit early
    with SessionRecorder(db, {"command": "learn"}) as recorder:
        for i, ok in enumerate([True, False, False, True]):
            recorder.on_episode(_episode(i, ok))
        newest, oldest = list_sessions(db)
        assert (oldest["status"], newest["status"]) == ("interrupted", "running")
    assert list_sessions(db)[0]["success"] == 0.5
    with sqlite3.connect(db) as conn:
        conn.execute("PRAGMA user_version=4")
    with pytest.raises(UserError, match="newer teachrl"):
        list_sessions(db)
