"""Session records: every teaching or learning session, its episodes and its feedback, in SQLite.

A record answers the questions the paper asks of its user (section 4): how many interventions,
of which kind, how they fade, what they were credited to. Recording is a side effect of stepping:
:class:`SessionRecorder` is handed to the loop as its ``on_step`` and ``on_episode`` observers.

The database (stdlib :mod:`sqlite3`, WAL mode, so a reader never blocks the writer) holds:

- ``sessions``: id, start and end time, the command, condition, environment, seed, meta (JSON);
- ``episodes``: every field of :class:`~teachrl.session.loop.EpisodeReport`;
- ``events``: each feedback event: robot time, raw text, source, its interpretation (kind,
  phrase, meaning), the user reward it gave, confidence, intensity, extra (JSON);
- ``credits``: the steps a qualifier was credited to, with their weights and Q changes (an undo
  event points at the event it cancelled).

Rows are committed after every step that brought feedback and after every episode, so a killed
process loses no event it had shown and no episode it had finished. A session that did not end
normally (Ctrl-C, SIGTERM, kill -9) is listed as interrupted, one an error ended as failed
(with the error in its meta). A database locked by another
program is waited for (see :data:`LOCK_PATIENCE`), not a reason to lose a learning run.
"""

from __future__ import annotations

import datetime as dt
import functools
import json
import os
import sqlite3
import time as wallclock
from collections.abc import Callable
from pathlib import Path
from types import TracebackType
from typing import Any, Protocol, TypeVar

from teachrl.core.shaping import Credit
from teachrl.core.vocabulary import Meaning, MeaningKind
from teachrl.errors import NotFound, UserError

SCHEMA_VERSION = 3
"""Stored in ``PRAGMA user_version``; a newer database is refused, an older one upgraded in place
(2: ``episodes.waiting_time``, the robot time spent standing still for the teacher; 3:
``episodes.speed``, the robot clock's speed in that episode, which the console changes between
episodes: NULL in the episodes recorded before)."""
LOCK_PATIENCE = 600.0
"""Seconds a write waits, in all, for a database another program holds locked."""

T = TypeVar("T")


def retry_locked(write: Callable[[], T], patience: float | None = None) -> T:
    """Run ``write`` (which ends in a commit) until the database is not locked by another
    program; SQLite's own busy timeout covers short locks, this the long ones.

    Raises:
        UserError: still locked after ``patience`` seconds (default :data:`LOCK_PATIENCE`).
    """
    limit = LOCK_PATIENCE if patience is None else patience
    start = wallclock.monotonic()
    delay = 0.05
    while True:
        try:
            return write()
        except sqlite3.OperationalError as exc:
            text = str(exc)
            if "locked" not in text and "busy" not in text:
                raise
            if wallclock.monotonic() - start > limit:
                raise UserError(
                    f"session records locked by another program for {limit:.0f} s; "
                    "close it and run again"
                ) from None
            wallclock.sleep(delay)
            delay = min(delay * 2, 1.0)


_SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    started TEXT NOT NULL,
    ended TEXT,
    command TEXT,
    condition TEXT,
    env TEXT,
    seed INTEGER,
    meta TEXT NOT NULL DEFAULT '{}'
);
CREATE TABLE IF NOT EXISTS episodes (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    episode INTEGER NOT NULL,
    steps INTEGER NOT NULL,
    robot_time REAL NOT NULL,
    wall_time REAL NOT NULL,
    reward REAL NOT NULL,
    task_reward REAL NOT NULL,
    success INTEGER NOT NULL,
    outcome TEXT NOT NULL,
    stopped INTEGER NOT NULL,
    interventions TEXT NOT NULL,
    new_states INTEGER NOT NULL,
    waiting_time REAL NOT NULL DEFAULT 0,
    speed REAL,
    PRIMARY KEY (session_id, episode)
);
CREATE TABLE IF NOT EXISTS events (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    episode INTEGER NOT NULL,
    step INTEGER NOT NULL,
    time REAL NOT NULL,
    text TEXT NOT NULL,
    source TEXT NOT NULL,
    kind TEXT,
    phrase TEXT,
    meaning TEXT,
    reward REAL NOT NULL DEFAULT 0,
    confidence REAL NOT NULL,
    intensity REAL NOT NULL,
    extra TEXT NOT NULL DEFAULT '{}'
);
CREATE TABLE IF NOT EXISTS credits (
    event_id INTEGER NOT NULL REFERENCES events(id),
    step INTEGER,
    step_time REAL NOT NULL,
    rstate TEXT NOT NULL,
    raction TEXT NOT NULL,
    weight REAL NOT NULL,
    delta REAL NOT NULL,
    undoes INTEGER REFERENCES events(id)
);
CREATE INDEX IF NOT EXISTS events_by_session ON events(session_id, episode);
CREATE INDEX IF NOT EXISTS credits_by_event ON credits(event_id);
"""


def _upgrade(conn: sqlite3.Connection) -> None:
    """Add what a database of an older schema lacks (its records stay as they are)."""
    columns = {row[1] for row in conn.execute("PRAGMA table_info(episodes)")}
    if "waiting_time" not in columns:  # schema 1
        conn.execute("ALTER TABLE episodes ADD COLUMN waiting_time REAL NOT NULL DEFAULT 0")
    if "speed" not in columns:  # schema 2
        conn.execute("ALTER TABLE episodes ADD COLUMN speed REAL")


_ADDED_BY_UPGRADE = {"episodes": {"waiting_time", "speed"}}
"""Columns :func:`_upgrade` adds: a store of an older schema may lack them until written."""


@functools.cache
def _schema_columns() -> dict[str, frozenset[str]]:
    """Every table of the schema and its columns."""
    conn = sqlite3.connect(":memory:")
    try:
        conn.executescript(_SCHEMA)
        tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")]
        return {
            t: frozenset(r[1] for r in conn.execute(f"PRAGMA table_info({t})"))
            for t in tables
            if not t.startswith("sqlite_")
        }
    finally:
        conn.close()


def _damaged(path: Path, detail: str) -> UserError:
    """A session store SQLite finds damaged, and how to recover what is left of it."""
    detail = " ".join(detail.split())[:160]
    return UserError(
        f"{path}: the session records are damaged ({detail}); give another --store, or "
        f"recover what is left: sqlite3 {path} .recover | sqlite3 recovered.sqlite"
    )


def _check_store(conn: sqlite3.Connection, path: Path, create: bool) -> None:
    """Refuse a damaged file, or one whose tables are not a session database's (another
    program's ``sessions`` table), before anything is written to it. With ``create``, tables
    not there yet are made afterwards; without it, every table must be there."""
    try:
        verdict = str(conn.execute("PRAGMA quick_check").fetchone()[0])
    except sqlite3.DatabaseError as exc:  # damage the check cannot even read past
        if "malformed" not in str(exc):
            raise
        verdict = str(exc)
    if verdict != "ok":
        raise _damaged(path, verdict)
    tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    tables -= {t for t in tables if t.startswith("sqlite_")}
    if create and tables and not tables & set(_schema_columns()):
        raise UserError(
            f"{path}: not a teachrl session database (it holds {', '.join(sorted(tables))}); "
            "give another --store"
        )
    for table, columns in _schema_columns().items():
        have = {r[1] for r in conn.execute(f"PRAGMA table_info({table})")}
        if create and not have:
            continue
        missing = columns - have - _ADDED_BY_UPGRADE.get(table, set())
        if missing:
            lacks = f"lacks {', '.join(sorted(missing))}" if have else "is missing"
            raise UserError(
                f"{path}: not a teachrl session database (its table {table} {lacks}); "
                "give another --store"
            )


def default_store() -> Path:
    """Where session records go unless ``--store`` says otherwise (the user's data directory)."""
    import platformdirs

    return Path(platformdirs.user_data_dir("teachrl")) / "sessions.sqlite"


def connect(path: str | Path, create: bool = True) -> sqlite3.Connection:
    """Open (and, with ``create``, initialize) a session database.

    Raises:
        UserError: the file cannot be opened, is not a session database, or is newer.
    """
    path = Path(path)
    if not create and not path.exists():
        raise UserError(f"{path}: no session records there (run `teachrl teach` or `learn` first)")
    try:
        if create:
            path.parent.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(path, timeout=5.0)
        conn.row_factory = sqlite3.Row
        version = conn.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            conn.close()
            raise UserError(
                f"{path}: session records of a newer teachrl (schema {version}); upgrade teachrl"
            )
        try:
            _check_store(conn, path, create)
        except UserError:
            conn.close()
            raise
        if create:

            def initialize() -> None:
                conn.execute("PRAGMA journal_mode=WAL")
                conn.executescript(_SCHEMA)
                _upgrade(conn)
                conn.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
                conn.commit()

            retry_locked(initialize)
            # WAL with NORMAL keeps every commit through a killed process (not a power cut),
            # and makes a commit per feedback event cheap.
            conn.execute("PRAGMA synchronous=NORMAL")
    except sqlite3.OperationalError as exc:
        if "unable to open" in str(exc):  # a place sqlite cannot create or open a file in
            raise UserError(
                f"{path}: cannot open or create a session database there; give another --store"
            ) from None
        raise UserError(f"{path}: not a teachrl session database ({exc})") from None
    except sqlite3.DatabaseError as exc:
        if "malformed" in str(exc):  # a store cut off: damaged, not another program's file
            raise _damaged(path, str(exc)) from None
        raise UserError(f"{path}: not a teachrl session database ({exc})") from None
    except OSError as exc:
        raise UserError(
            f"{path}: cannot open session records ({exc.strerror or exc}); give another --store"
        ) from None
    return conn


def _now() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds")


def _json(value: Any) -> str:
    return json.dumps(value, default=str, ensure_ascii=False, sort_keys=True)


class RecordedEvent(Protocol):
    """What a feedback event must have to be recorded (the teachers' ``FeedbackEvent``)."""

    time: float
    text: str
    meaning: Meaning | None
    source: str
    confidence: float
    intensity: float
    extra: dict[str, Any]


class RecordedStep(Protocol):
    """What a step's report must have to be recorded (the loop's ``StepReport``)."""

    episode: int
    step: int
    time: float
    events: list[Any]
    credits: list[Credit]
    refused: list[Any]


class RecordedEpisode(Protocol):
    """What an episode's report must have to be recorded (the loop's ``EpisodeReport``)."""

    episode: int
    steps: int
    robot_time: float
    wall_time: float
    reward: float
    task_reward: float
    success: bool
    outcome: str
    stopped: bool
    interventions: dict[str, int]
    new_states: int
    waiting_time: float
    speed: float


class SessionRecorder:
    """Writes one session to a database as the loop steps: ``on_step``, ``on_episode``, ``close``.

    Args:
        path: the SQLite file (created with its directory); None for :func:`default_store`.
        meta: how the session was started; ``command``, ``condition``, ``env`` and ``seed`` get
            their own columns, the whole dict is kept as JSON.
    """

    def __init__(self, path: str | Path | None = None, meta: dict[str, Any] | None = None) -> None:
        self.path = Path(path) if path is not None else default_store()
        meta = {**dict(meta or {}), "pid": os.getpid()}
        self._conn = connect(self.path)
        seed = meta.get("seed")
        row = (
            _now(),
            meta.get("command"),
            meta.get("condition"),
            meta.get("env"),
            int(seed) if isinstance(seed, int) and 0 <= seed < 2**63 else None,
            _json(meta),
        )

        def insert() -> int:
            cursor = self._conn.execute(
                "INSERT INTO sessions (started, command, condition, env, seed, meta)"
                " VALUES (?, ?, ?, ?, ?, ?)",
                row,
            )
            self._conn.commit()
            return int(cursor.lastrowid or 0)

        self.session_id = retry_locked(insert)
        self._closed = False
        self._episode = -1
        self._step_at: dict[float, int] = {}
        self._event_of_credit: dict[int, int] = {}
        self._newest_credit = -1
        self.events = 0
        """Feedback events written so far."""

    # -- observers -------------------------------------------------------------------------
    def on_step(self, report: RecordedStep) -> None:
        """Write the step's feedback events and what they were credited to."""
        if report.episode != self._episode:
            self._episode = report.episode
            self._step_at = {}
        self._step_at[round(report.time, 6)] = report.step
        credits = list(report.credits)
        if not report.events:
            return
        state = (self._newest_credit, dict(self._event_of_credit), self.events)

        def write() -> None:
            # A retry after a lock starts the step again from the state before it.
            self._newest_credit, self._event_of_credit, self.events = (
                state[0],
                dict(state[1]),
                state[2],
            )
            pending = list(credits)
            try:
                for event in report.events:
                    credit = self._credit_for(event, pending)
                    self._write_event(report, event, credit)
                self._conn.commit()  # an event shown to the teacher is on disk
            except sqlite3.OperationalError:
                self._conn.rollback()
                raise

        retry_locked(write)

    def on_episode(self, report: RecordedEpisode) -> None:
        """Write the episode's summary and commit it."""
        retry_locked(lambda: self._write_episode(report))

    def _write_episode(self, report: RecordedEpisode) -> None:
        self._conn.execute(
            "INSERT OR REPLACE INTO episodes (session_id, episode, steps, robot_time, wall_time,"
            " reward, task_reward, success, outcome, stopped, interventions, new_states,"
            " waiting_time, speed) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                self.session_id,
                report.episode,
                report.steps,
                report.robot_time,
                report.wall_time,
                report.reward,
                report.task_reward,
                int(report.success),
                report.outcome,
                int(report.stopped),
                _json(report.interventions),
                report.new_states,
                report.waiting_time,
                report.speed,
            ),
        )
        self._conn.commit()

    def flush(self) -> None:
        """Commit what was written so far (a live display shows feedback as applied only once
        it is on disk, so a killed process loses nothing a person saw applied)."""
        self._conn.commit()

    def close(self, interrupted: bool = False, failed: BaseException | None = None) -> None:
        """Mark the session ended and close the database (idempotent): ``interrupted`` by
        Ctrl-C or SIGTERM, or ``failed`` with that error (kept in its meta as ``error``)."""
        if self._closed:
            return
        self._closed = True
        if failed is not None and not isinstance(failed, KeyboardInterrupt):
            status, error = "failed", f"{type(failed).__name__}: {failed}"[:500]
        else:
            status = "interrupted" if interrupted or failed is not None else "finished"
            error = None

        def end() -> None:
            if error is None:
                self._conn.execute(
                    "UPDATE sessions SET ended = ?, meta = json_set(meta, '$.status', ?) "
                    "WHERE id = ?",
                    (_now(), status, self.session_id),
                )
            else:
                self._conn.execute(
                    "UPDATE sessions SET ended = ?, meta = json_set(meta, '$.status', ?, "
                    "'$.error', ?) WHERE id = ?",
                    (_now(), status, error, self.session_id),
                )
            self._conn.commit()

        try:
            retry_locked(end)
        finally:
            self._conn.close()

    def __enter__(self) -> SessionRecorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close(failed=exc if exc is not None else None)

    # -- internals -------------------------------------------------------------------------
    def _credit_for(self, event: RecordedEvent, credits: list[Credit]) -> Credit | None:
        """The credit the loop made for ``event``: the loop handles a step's events in order, a
        qualifier making a new credit and an undo returning an older one."""
        meaning = event.meaning
        if meaning is None or not credits:
            return None
        head = credits[0]
        is_new = head.event_id > self._newest_credit
        if meaning.kind is MeaningKind.QUALIFIER and is_new:
            self._newest_credit = head.event_id
            return credits.pop(0)
        if meaning.kind is MeaningKind.CONTROL and meaning.control == "undo" and not is_new:
            return credits.pop(0)
        return None

    def _write_event(
        self, report: RecordedStep, event: RecordedEvent, credit: Credit | None
    ) -> None:
        meaning = event.meaning
        undo = (
            meaning is not None
            and meaning.kind is MeaningKind.CONTROL
            and meaning.control == "undo"
        )
        reward = credit.reward if credit is not None and not undo else 0.0
        refused = any(event is r for r in report.refused)
        cursor = self._conn.execute(
            "INSERT INTO events (session_id, episode, step, time, text, source, kind, phrase,"
            " meaning, reward, confidence, intensity, extra)"
            " VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            (
                self.session_id,
                report.episode,
                report.step,
                float(event.time),
                event.text,
                event.source,
                meaning.kind.value if meaning is not None else None,
                meaning.phrase if meaning is not None else None,
                meaning.describe() if meaning is not None else None,
                reward,
                float(event.confidence),
                float(event.intensity),
                # A refused command (it could not apply) is recorded with what it meant, marked.
                _json({**event.extra, "refused": True} if refused else event.extra),
            ),
        )
        event_id = int(cursor.lastrowid or 0)
        self.events += 1
        if credit is None:
            return
        undoes = self._event_of_credit.get(credit.event_id) if undo else None
        if not undo:
            self._event_of_credit[credit.event_id] = event_id
        times = credit.times or [float("nan")] * len(credit.changes)
        rows = []
        for (rstate, raction, delta, share), t in zip(credit.changes, times, strict=False):
            weight = share / credit.reward if credit.reward else 0.0
            rows.append(
                (
                    event_id,
                    self._step_at.get(round(t, 6)),
                    t,
                    str(rstate),
                    str(raction),
                    weight,
                    -delta if undo else delta,
                    undoes,
                )
            )
        self._conn.executemany(
            "INSERT INTO credits (event_id, step, step_time, rstate, raction, weight, delta,"
            " undoes) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            rows,
        )


# -- reading -------------------------------------------------------------------------------
def list_sessions(path: str | Path | None = None) -> list[dict[str, Any]]:
    """Every recorded session, newest first, with its episode count, success rate and
    number of feedback events."""
    conn = connect(path if path is not None else default_store(), create=False)
    try:
        rows = conn.execute(
            "SELECT s.id, s.started, s.ended, s.command, s.condition, s.env, s.seed,"
            " (SELECT COUNT(*) FROM episodes e WHERE e.session_id = s.id) AS episodes,"
            " (SELECT AVG(success) FROM episodes e WHERE e.session_id = s.id) AS success,"
            " (SELECT COUNT(*) FROM events v WHERE v.session_id = s.id) AS events,"
            " s.meta AS meta"
            " FROM sessions s ORDER BY s.id DESC"
        ).fetchall()
    finally:
        conn.close()
    sessions = []
    for r in rows:
        d = dict(r)
        meta = _meta(d.pop("meta"))
        d["status"] = session_status(d["ended"], meta)
        d["task"] = meta["task"] if isinstance(meta.get("task"), str) else None
        sessions.append(d)
    return sessions


def _meta(meta_text: str | None) -> dict[str, Any]:
    """A session's meta as a dict (empty when it is not one)."""
    try:
        meta = json.loads(meta_text or "{}")
    except ValueError:
        return {}
    return meta if isinstance(meta, dict) else {}


def session_status(ended: str | None, meta: dict[str, Any]) -> str:
    """``finished``, ``interrupted`` (Ctrl-C, SIGTERM, or a process that died), ``failed`` (an
    error ended it: its meta's ``error`` says which) or ``running`` (not ended, and the process
    that records it is alive); ``meta``: the session's (:func:`_meta`)."""
    from teachrl.storage.files import process_alive

    if ended is not None:
        status = meta.get("status")
        return status if status in ("interrupted", "failed") else "finished"
    pid = meta.get("pid")
    if isinstance(pid, int) and pid > 0 and process_alive(pid):
        return "running"
    return "interrupted"


EPISODE_NUMBERS = (
    "episode", "steps", "robot_time", "wall_time", "reward", "task_reward", "new_states",
    "waiting_time", "speed",
)  # fmt: skip
EVENT_NUMBERS = ("episode", "step", "time", "reward", "confidence", "intensity")
CREDIT_NUMBERS = ("step", "step_time", "weight", "delta")
"""The columns of a stored episode, event and credit that hold numbers (SQLite keeps any
value a hand or another program writes there: a text in a REAL column stays text)."""


def _check_row(
    store: Path,
    where: str,
    row: dict[str, Any],
    numbers: tuple[str, ...],
    nullable: tuple[str, ...] = (),
) -> None:
    """Refuse a stored row whose number column holds something else (an older store's
    missing column passes)."""
    for column in numbers:
        if column not in row or (row[column] is None and column in nullable):
            continue
        if isinstance(row[column], bool) or not isinstance(row[column], int | float):
            raise _edited(store, f"{where}: {column} is {row[column]!r:.40}, not a number")


def _edited(path: Path, detail: str) -> UserError:
    """A session store whose rows hold what teachrl never writes (edited by hand or by
    another program): SQLite finds nothing wrong with it, so there is nothing to recover."""
    return UserError(
        f"{path}: the session records are damaged ({detail}); give another --store, or "
        "restore the file from a copy"
    )


def _json_object(store: Path, where: str, column: str, text: Any) -> dict[str, Any]:
    """A stored JSON object column, or the damaged store's error."""
    try:
        value = json.loads(text)
    except (TypeError, ValueError, RecursionError):
        value = None
    if not isinstance(value, dict):
        raise _edited(store, f"{where}: {column} is {str(text)[:40]!r}, not a JSON object")
    return value


def load_session(session_id: int, path: str | Path | None = None) -> dict[str, Any]:
    """One session with its episodes and events (each with its credits), JSON-ready.

    Raises:
        UserError: no such session.
    """
    if not 0 <= session_id < 2**63:  # SQLite's integers; larger ones overflow in the query
        raise UserError(f"a session id must be from 0 to 2^63-1, not {session_id}")
    store = Path(path) if path is not None else default_store()
    conn = connect(store, create=False)
    try:
        row = conn.execute("SELECT * FROM sessions WHERE id = ?", (session_id,)).fetchone()
        if row is None:
            raise NotFound(f"no session {session_id} in {path or default_store()}")
        session = dict(row)
        session["meta"] = _meta(session["meta"])
        session["status"] = session_status(session["ended"], session["meta"])
        episodes = []
        for e in conn.execute(
            "SELECT * FROM episodes WHERE session_id = ? ORDER BY episode", (session_id,)
        ):
            d = dict(e)
            d.pop("session_id")
            d["success"], d["stopped"] = bool(d["success"]), bool(d["stopped"])
            where = f"session {session_id} episode {d['episode']}"
            _check_row(store, where, d, EPISODE_NUMBERS, ("waiting_time", "speed"))
            d["interventions"] = _json_object(store, where, "interventions", d["interventions"])
            episodes.append(d)
        events = []
        for v in conn.execute(
            "SELECT * FROM events WHERE session_id = ? ORDER BY id", (session_id,)
        ):
            d = dict(v)
            d.pop("session_id")
            where = f"session {session_id} event {d['id']}"
            _check_row(store, where, d, EVENT_NUMBERS)
            d["extra"] = _json_object(store, where, "extra", d["extra"] or "{}")
            d["credits"] = [
                {k: v for k, v in dict(c).items() if k != "event_id"}
                for c in conn.execute("SELECT * FROM credits WHERE event_id = ?", (d["id"],))
            ]
            for credit in d["credits"]:
                _check_row(store, f"{where}'s credit", credit, CREDIT_NUMBERS, ("step",))
            events.append(d)
    finally:
        conn.close()
    session["episodes"] = episodes
    session["events"] = events
    return session
