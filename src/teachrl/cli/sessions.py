"""``teachrl sessions list|show``: read the session records (thin entry points).

The records are written by :class:`teachrl.storage.sessions.SessionRecorder` during ``teachrl
teach`` (always, unless ``--no-record``) and ``teachrl learn --store``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.table import Table

from teachrl.cli import app, user_errors
from teachrl.cli.output import table_console
from teachrl.storage.sessions import default_store, list_sessions, load_session

sessions_app = typer.Typer(
    help="Inspect recorded teaching and learning sessions.", no_args_is_help=True
)
app.add_typer(sessions_app, name="sessions")

StoreOption = Annotated[
    Path | None, typer.Option(help="Session records database (default: user data dir).")
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]


def sessions_table(rows: list[dict[str, Any]], title: str) -> Table:
    """One row per session."""
    table = Table(title=title)
    for column in (
        "id",
        "started",
        "command",
        "task",
        "condition",
        "env",
        "seed",
        "episodes",
        "success",
        "events",
        "status",
    ):
        table.add_column(column)
    for r in rows:
        success = "-" if r["success"] is None else f"{r['success']:.0%}"
        table.add_row(
            str(r["id"]),
            str(r["started"]),
            str(r["command"] or "-"),
            str(r.get("task") or "-"),
            str(r["condition"] or "-"),
            str(r["env"] or "-"),
            str(r["seed"] if r["seed"] is not None else "-"),
            str(r["episodes"]),
            success,
            str(r["events"]),
            str(r.get("status", "-")),
        )
    return table


def session_tables(session: dict[str, Any]) -> list[Table]:
    """A session's episodes and its feedback events, as tables."""
    episodes = Table(title=f"session {session['id']}: episodes")
    for column in (
        "episode",
        "outcome",
        "steps",
        "robot s",
        "waiting s",
        "reward",
        "interventions",
    ):
        episodes.add_column(column)
    for e in session["episodes"]:
        kinds = ", ".join(f"{k} {v}" for k, v in sorted(e["interventions"].items())) or "-"
        episodes.add_row(
            str(e["episode"] + 1),  # from 1, as teach and the console number them
            e["outcome"] + (" (stopped)" if e["stopped"] else ""),
            str(e["steps"]),
            f"{e['robot_time']:.2f}",
            f"{e.get('waiting_time', 0.0):.2f}",
            f"{e['reward']:+.1f}",
            kinds,
        )
    events = Table(title=f"session {session['id']}: feedback")
    for column in (
        "episode",
        "step",
        "time",
        "heard",
        "source",
        "meaning",
        "reward",
        "credited to (step: weight)",
    ):
        events.add_column(column)
    for v in session["events"]:
        credited = ", ".join(
            f"{c['step'] if c['step'] is not None else '?'}: {c['weight']:.2f}"
            for c in v["credits"]
        )
        events.add_row(
            str(v["episode"] + 1),
            str(v["step"]),
            f"{v['time']:.2f}",
            v["text"],
            v["source"],
            _meaning(v),
            f"{v['reward']:+.1f}",
            credited or "-",
        )
    return [episodes, events]


def _meaning(event: dict[str, Any]) -> str:
    """What an event meant, and that it was refused when it was (a command that could not
    apply where it was given is recorded with its meaning, marked)."""
    meaning = event["meaning"] or "not in the vocabulary"
    extra = event.get("extra")
    refused = isinstance(extra, dict) and extra.get("refused")
    return f"{meaning} (refused: cannot apply there)" if refused else meaning


@sessions_app.command("list")
@user_errors
def list_command(store: StoreOption = None, as_json: JsonOption = False) -> None:
    """List recorded sessions, newest first."""
    rows = list_sessions(store)
    if as_json:
        typer.echo(json.dumps(rows, indent=1))
        return
    table_console().print(sessions_table(rows, str(store or default_store())))


@sessions_app.command("show")
@user_errors
def show_command(
    session_id: Annotated[int, typer.Argument(metavar="ID", help="The session's id.")],
    store: StoreOption = None,
    as_json: JsonOption = False,
) -> None:
    """Show one session: its episodes and every feedback event with its credit.

    Episodes are numbered from 1, as teach shows them (--json keeps the stored index, from 0).
    """
    session = load_session(session_id, store)
    if as_json:
        typer.echo(json.dumps(session, indent=1, default=str))
        return
    console = table_console()
    for table in session_tables(session):
        console.print(table)
