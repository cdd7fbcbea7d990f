"""Policies as versioned JSON files: the Q-table of a learned task and how it was learned.

A policy file reads::

    {"format": "teachrl-policy", "version": 1, "task": "pickplace",
     "predicates": ["side(Axis, Dir)", "dist(Axis, Qual)", ...],
     "meta": {"condition": "hd-rl", "seed": 0, "episodes": 100, "date": "...", "teachrl": "0.1.0"},
     "table": {... QTable.to_dict() ...}}

The predicates' signatures are saved because an r-state is only meaningful under the predicates
that built it: a table learned with other predicates would silently never match. Files are
written atomically (a temporary file renamed over the target), so a killed process never leaves
half a policy.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path
from typing import Any

from teachrl.core.qtable import QTable
from teachrl.core.relational import RState
from teachrl.errors import UserError
from teachrl.storage.files import read_json, write_text_atomic
from teachrl.tasks.base import Task

FORMAT = "teachrl-policy"
"""The ``format`` tag of a policy file."""
VERSION = 1
"""The newest policy format this teachrl reads and the one it writes."""


def _teachrl_version() -> str:
    try:
        from importlib.metadata import version

        return version("teachrl")
    except Exception:  # not installed as a distribution (running from a checkout)
        return "unknown"


def policy_document(
    table: QTable, task: Task, meta: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The JSON object of a policy (what :func:`save_policy` writes)."""
    full_meta: dict[str, Any] = {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "teachrl": _teachrl_version(),
    }
    full_meta.update(meta or {})
    return {
        "format": FORMAT,
        "version": VERSION,
        "task": task.name,
        "predicates": list(task.predicates.names),
        "meta": full_meta,
        "table": table.to_dict(),
    }


def save_policy(
    path: str | Path, table: QTable, task: Task, meta: dict[str, Any] | None = None
) -> Path:
    """Write ``table`` as the policy of ``task`` to ``path`` (atomically).

    Args:
        path: the JSON file to write (its directory is created).
        table: the learned Q-table.
        task: the task it was learned on.
        meta: how it was learned (condition, seed, episodes, ...); ``date`` and the ``teachrl``
            version are added.

    Raises:
        UserError: when the file cannot be written.
    """
    text = json.dumps(policy_document(table, task, meta), indent=1, ensure_ascii=False, default=str)
    return write_text_atomic(path, text)


def read_policy_document(path: str | Path) -> dict[str, Any]:
    """The raw JSON object of a policy file, checked for format and version only.

    Raises:
        UserError: missing or unreadable file, not JSON, not a policy, or a newer version.
    """
    path = Path(path)
    doc = read_json(path, "policy file")
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise UserError(f'{path}: not a teachrl policy file (no "format": "{FORMAT}")')
    version = doc.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise UserError(f"{path}: corrupt policy file (bad version {version!r})")
    if version < 1:
        raise UserError(f"{path}: corrupt policy file (version {version}; versions start at 1)")
    if version > VERSION:
        raise UserError(
            f"{path}: policy format version {version} is newer than this teachrl reads "
            f"({VERSION}); upgrade teachrl"
        )
    if not isinstance(doc.get("task"), str) or not doc["task"]:
        raise UserError(f'{path}: corrupt policy file (no "task" names what it was learned on)')
    return doc


def _printable(value: Any) -> str:
    """``value`` as text for a one-line message: a newline or other control character in an
    edited file is shown escaped (``\\n``), not written out."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in str(value))


def load_policy(path: str | Path, task: Task) -> tuple[QTable, dict[str, Any]]:
    """The Q-table and meta of the policy in ``path``, which must be a policy of ``task``.

    Raises:
        UserError: (one line) for a missing or corrupt file, a newer format version, a policy
            of another task, or one learned with other predicates.
    """
    doc = read_policy_document(path)
    if doc.get("task") != task.name:
        raise UserError(f"{path}: a policy for task {doc.get('task')!r}, not {task.name!r}")
    predicates = doc.get("predicates")
    if predicates != list(task.predicates.names):
        named = predicates if isinstance(predicates, list) else [predicates]
        raise UserError(
            f"{path}: learned with other predicates ({', '.join(map(_printable, named))}) "
            f"than task {task.name} has now ({', '.join(task.predicates.names)})"
        )
    meta = doc.get("meta", {})
    try:
        table = QTable.from_dict(doc["table"])
    except (KeyError, TypeError, ValueError, AttributeError, IndexError) as exc:
        raise UserError(f"{path}: corrupt policy table ({type(exc).__name__}: {exc})") from None
    if not isinstance(meta, dict):
        raise UserError(f"{path}: corrupt policy file (meta is not an object)")
    if not len(table):  # teachrl saves none: learning and teaching add r-states from the start
        raise UserError(
            f"{path}: the policy holds no r-states (edited by hand?): nothing to act on; give a "
            "learned policy, or start from demonstrations instead of --policy"
        )
    check_table(table, task, path)
    return table, meta


def check_table(table: QTable, task: Task, path: str | Path) -> None:
    """Refuse a table a policy file should never hold: a Q-value that is not finite (NaN would
    make every greedy choice arbitrary), an r-action the task cannot execute, or an r-state
    atom none of its predicates grounds (a hand-edited ``"rstate": "oops"``).

    Raises:
        UserError: naming the file, the r-state and the r-action.
    """
    known = {a.atom.name for a in task.actions}
    arity = {p.name: len(p.params) for p in task.predicates.predicates}

    def check_atoms(state: RState, what: str) -> None:  # what the predicates can hold, no more
        for atom in state.atoms:
            if arity.get(atom.name) != len(atom.args):
                raise UserError(
                    f"{path}: corrupt policy table ({what} atom {atom} is none of task "
                    f"{task.name}'s predicates: {', '.join(task.predicates.names)})"
                )

    if not math.isfinite(table.initial_q):
        raise UserError(f"{path}: corrupt policy table (initial Q = {table.initial_q})")
    model = table.generalization
    if model is not None:
        strange = [a for a in model.actions() if known and a.name not in known]
        if strange or not model.finite():
            what = (
                f"r-action {strange[0]}, none of task {task.name}'s"
                if strange
                else "a weight that is not finite"
            )
            raise UserError(f"{path}: corrupt policy table (the generalization has {what})")
    for rstate in table.states():
        check_atoms(rstate, "r-state")
        for raction, q in table.row(rstate).items():
            check_atoms(raction.preconditions, f"{raction}'s precondition")
            entry = table.entry(rstate, raction)
            if entry is not None and min(entry.updates, entry.shown) < 0:
                raise UserError(
                    f"{path}: corrupt policy table (a negative count for {raction} in {rstate})"
                )
            if not math.isfinite(q):
                raise UserError(
                    f"{path}: corrupt policy table (Q = {q} for {raction} in {rstate}); "
                    "learn the policy again"
                )
            if known and raction.atom.name not in known:
                raise UserError(
                    f"{path}: corrupt policy table (r-action {raction} is none of task "
                    f"{task.name}'s: {', '.join(sorted(known))})"
                )


def unfinished_run(meta: dict[str, Any]) -> str | None:
    """What an interrupted ``learn`` run's checkpoint is ("an interrupted learn run (8 of 50
    episodes)"), or None for a finished policy."""
    if meta.get("complete", True) is not False:
        return None
    return (
        f"an interrupted learn run ({meta.get('episodes_done')} of {meta.get('episodes')} episodes)"
    )


def load_policy_file(path: str | Path) -> tuple[Task, QTable, dict[str, Any]]:
    """The task (named by the file), Q-table and meta of the policy in ``path``.

    Raises:
        UserError: as :func:`load_policy`, and for a task this teachrl does not know.
    """
    from teachrl.tasks import TASKS, get_task, load_plugins, where_tasks_come_from

    doc = read_policy_document(path)
    name = doc.get("task")
    load_plugins()
    if name not in TASKS:
        raise UserError(
            f"{path}: a policy for task {name!r}, which this teachrl does not have; "
            f"{where_tasks_come_from()}"
        )
    task = get_task(str(name))
    table, meta = load_policy(path, task)
    return task, table, meta
