"""Running the paper's experiment: schedule repetitions, keep each on disk, resume, report.

The experiment directory holds ``experiment.json`` (the settings that decide the results) and
``reps/<condition>-<rep>.json``, one file per finished repetition, written atomically the moment
it finishes. Starting again with the same directory runs only the repetitions without a file, so
a killed experiment loses at most the repetitions that were in flight; starting it with
different settings is refused, naming the first difference, rather than mixing two experiments.
"""

from __future__ import annotations

import datetime as dt
import json
import time as wallclock
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from teachrl.errors import UserError
from teachrl.experiments.backends import Backend, Job, check_ray, get_backend
from teachrl.experiments.paper import (
    EXPERIMENT_CONDITIONS,
    PaperConfig,
    code_version,
    repetition_name,
)
from teachrl.experiments.records import RepetitionRecord
from teachrl.storage.files import DirectoryLock, read_json, write_json_atomic

EXPERIMENT_FILE = "experiment.json"
"""The settings of the experiment in its directory."""
REPS_DIR = "reps"
"""Where finished repetitions are kept."""
ABSENT: dict[str, Any] = {"practice_first": 0.0}
"""What a setting added since was in experiments written before it (none of it)."""
UNKNOWN_BEFORE = frozenset({"task_files"})
"""Settings added since whose value an older experiment did not keep: not compared with one."""


@dataclass
class ExperimentResult:
    """What a finished experiment left."""

    out: Path
    records: list[RepetitionRecord]
    """One per repetition, in (condition, rep) order."""
    results: dict[str, Any]
    """What ``results.json`` holds."""
    ran: int
    """Repetitions run this time (the others were already on disk)."""


def jobs_of(config: PaperConfig) -> list[Job]:
    """Every repetition of the experiment, in the order they are handed to the backend.

    Repetition by repetition, so a partial experiment covers every condition; within one, the
    longest runs (no demonstrations: more failed, full-length episodes) first, so the pool's tail
    is short.
    """
    from teachrl.session.conditions import get_condition

    def helped(name: str) -> bool:
        return get_condition(name).demonstrations

    order = sorted(config.conditions, key=helped)
    return [(condition, rep) for rep in range(config.reps) for condition in order]


def repetition_path(out: Path, condition: str, rep: int) -> Path:
    """The file of one finished repetition."""
    return out / REPS_DIR / f"{repetition_name(condition, rep)}.json"


def check_experiment(config: PaperConfig, raisable: tuple[str, ...] = ()) -> None:
    """Record the experiment's settings in its directory, or check that they are the same.

    ``raisable``: settings a resumed run may raise (and nothing else change with them), such
    as a budget whose checkpoints stay valid when it grows; each raise is recorded in
    ``experiment.json`` under ``raised``.

    Raises:
        UserError: the directory holds an experiment with other settings.
    """
    path = config.out / EXPERIMENT_FILE
    identity = config.identity()
    if path.exists():
        document = read_experiment(path)
        stored = document["identity"]
        raised = []
        comparable = getattr(config, "comparable", lambda key, value: value)
        for key in sorted(set(identity) | set(stored)):
            old, new = stored.get(key, ABSENT.get(key)), identity.get(key)
            if old == new or comparable(key, old) == comparable(key, new):
                continue
            if key in UNKNOWN_BEFORE and key not in stored:
                continue  # written before it was kept: the file is taken on trust, as it was
            if key == "task_files":
                raise UserError(
                    f"{config.out} holds an experiment whose {'/'.join(sorted(new or old))} "
                    "file has been edited since: restore it to resume, or use another --out"
                )
            if key in raisable and isinstance(old, int) and isinstance(new, int) and new > old:
                raised.append({"setting": key, "from": old, "to": new, "code": code_version()})
                continue
            raise UserError(
                f"{config.out} holds an experiment with {key}={old!r}, not "
                f"{new!r}: use the same settings to resume it, or another --out"
            )
        if raised:
            document["identity"] = identity
            document["raised"] = [*document.get("raised", []), *raised]
            write_json_atomic(path, document)
        return
    write_json_atomic(
        path,
        {"identity": identity, "created": dt.datetime.now(dt.UTC).isoformat(timespec="seconds")},
    )


def read_experiment(path: Path) -> dict[str, Any]:
    """``experiment.json``, checked: an object with an ``identity`` object and a list of
    ``sessions`` with their wall times (a hand-edited file is one line, not a TypeError).

    Raises:
        UserError: naming the file and what is wrong.
    """
    try:
        document = read_json(path, "experiment file")
    except UserError as exc:  # a cut-off or hand-broken file: say the way on, as below
        raise UserError(f"{exc}; restore it, or give another --out") from None
    sessions = document.get("sessions", []) if isinstance(document, dict) else None
    if (
        not isinstance(document, dict)
        or not isinstance(document.get("identity"), dict)
        or not isinstance(sessions, list)
        or not all(
            isinstance(s, dict)
            and isinstance(s.get("wall_s"), (int, float))
            and not isinstance(s.get("wall_s"), bool)
            for s in sessions
        )
    ):
        raise UserError(
            f"{path}: not an experiment file (edited by hand?); restore it, or give another --out"
        )
    return document


def record_session(config: PaperConfig, ran: int, wall: float) -> float:
    """Add this invocation's wall time to ``experiment.json``; return the experiment's total
    wall time over every invocation that ran repetitions (so a resumed experiment, or a report
    written again, still reports how long the experiment took)."""
    path = config.out / EXPERIMENT_FILE
    document = read_experiment(path)
    sessions = document.setdefault("sessions", [])
    if ran:
        sessions.append(
            {
                "ended": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
                "ran": ran,
                "wall_s": wall,
                "workers": config.workers,
                "backend": config.backend,
            }
        )
        write_json_atomic(path, document)
    return float(sum(s["wall_s"] for s in sessions))


def check_record(
    record: RepetitionRecord, config: PaperConfig, condition: str, rep: int, path: Path
) -> None:
    """Refuse a repetition record that is not of this experiment: copied from another run
    (other episodes, seed or environment) or edited to another condition. The report would
    mix it in silently.

    Raises:
        UserError: naming the file, what differs, and that deleting it runs it again.
    """
    from teachrl.experiments.paper import repetition_seed

    expected = {
        "condition": condition,
        "rep": rep,
        "seed": repetition_seed(config.seed, rep),
        "env": config.env,
        "episodes": config.episodes,
    }
    found = {**{k: getattr(record, k) for k in expected}, "episodes": len(record.episodes)}
    for key, value in expected.items():
        if found[key] != value:
            raise UserError(
                f"{path} is a repetition with {key} {found[key]!r}, not {value!r} as this "
                "experiment's: delete it to run it here again, or give its own --out"
            )


def load_record(path: Path) -> RepetitionRecord | None:
    """A finished repetition's record, or None when there is none.

    Raises:
        UserError: the file is there but is not a repetition record (edited by hand, or cut
            short), naming it and what is wrong, and how to run that repetition again.
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path} cannot be read ({exc}); delete it to run it again") from None
    try:
        return RepetitionRecord.from_dict(json.loads(text))
    except (ValueError, RecursionError) as exc:
        raise UserError(
            f"{path} is not a repetition record ({exc}); delete it to run it again"
        ) from None


def prepare(config: PaperConfig) -> Backend:
    """Check everything a user can get wrong before any work starts; return the backend.

    Creates ``config.out`` and records the settings there (or checks them against those
    recorded). Calling it twice is harmless.

    Raises:
        UserError: an unknown backend or environment, a directory that cannot be made, or one
            that holds an experiment with other settings.
    """
    backend = get_backend(config.backend)
    envs = _task_envs(config.task)
    if config.env not in envs:
        raise UserError(f"no environment {config.env!r}; choose from {', '.join(envs)}")
    check_teacher_options(config)  # before experiment.json: a refused run records nothing
    check_environment(config)
    if config.backend == "ray":
        check_ray(config)
    check_out(config.out)
    try:
        config.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UserError(f"{config.out}: cannot create ({exc.strerror or exc})") from None
    DirectoryLock(config.out, "experiment").acquire()  # two runs into one --out would collide
    check_experiment(config)
    refuse_fewer_reps(config)
    return backend


def refuse_fewer_reps(config: PaperConfig) -> None:
    """Refuse fewer ``--reps`` than ``config.out`` holds finished: the report would leave some
    out without a word (``--reps 1`` on a run of 2 used to rewrite its report with one). The
    conditions need no such check: they are among the settings resuming compares.

    Raises:
        UserError: naming how many are there.
    """
    held = 0
    for path in (config.out / REPS_DIR).glob("*.json"):
        index = path.stem.rpartition("-")[2]
        if index.isdigit():
            held = max(held, int(index) + 1)
    if held > config.reps:
        raise UserError(
            f"{config.out} holds {held} repetitions: give --reps {held} or more so that the "
            "report covers them, or another --out"
        )


def check_out(out: Path) -> None:
    """Refuse an experiment directory that cannot be one: an empty name or the current
    directory (an experiment's files would mix with whatever is there), a path that exists
    and is not a directory (a file, a device), or a directory that holds files but no
    experiment.

    Raises:
        UserError: naming ``--out`` and what to give instead.
    """
    if str(out).strip() in ("", "."):
        raise UserError(
            "--out: an empty name, or the current directory; give a directory of its own for "
            "the experiment, e.g. runs/paper"
        )
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory; give another path")
    # Another kind of directory (a demonstrations dataset, a project's): the run's files would
    # mix with its own. Hidden files (a lock a stopped run left) do not count.
    foreign = out.is_dir() and not (out / EXPERIMENT_FILE).exists()
    if foreign and any(not p.name.startswith(".") for p in out.iterdir()):
        raise UserError(
            f"--out {out}: holds other files and no experiment; give a new or empty "
            "directory (or an experiment's, to resume it)"
        )


def check_environment(config: PaperConfig) -> None:
    """Build the experiment's environment once and close it, so that what stops it being made
    here (an invalid ``MUJOCO_GL``, a missing extra) is refused before anything is written. The
    workers are spawned afresh; with one worker the repetitions run in this process, where the
    closed environment leaves nothing a repetition reads."""
    from teachrl.tasks import get_task, make_env

    make_env(get_task(config.task, **config.task_options), config.env).close()


def check_teacher_options(config: PaperConfig) -> None:
    """Build the simulated teacher once, so that a bad ``--teacher-option`` is refused before
    anything is written (and not in a worker, after ``experiment.json`` records the run)."""
    import numpy as np

    from teachrl.tasks import get_task
    from teachrl.teachers import make_teacher

    make_teacher(
        "simulated",
        get_task(config.task, **config.task_options),
        np.random.default_rng(0),
        config.teacher_options,
    )


def run_experiment(
    config: PaperConfig,
    on_repetition: Callable[[RepetitionRecord, int, int], None] | None = None,
    report: bool = True,
) -> ExperimentResult:
    """Run (or resume) the experiment in ``config.out`` and write its report there.

    Args:
        config: what to run.
        on_repetition: called with each repetition's record as it finishes (also for those
            found on disk), with the number done so far and the total.
        report: write the report (figure, tables, ``results.json``) at the end.

    Raises:
        UserError: ``config.out`` holds an experiment with other settings, or the backend is
            unknown or unavailable.
    """
    start = wallclock.perf_counter()
    backend = prepare(config)
    jobs = jobs_of(config)
    records: dict[Job, RepetitionRecord] = {}
    for condition, rep in jobs:
        path = repetition_path(config.out, condition, rep)
        record = load_record(path)
        if record is not None:
            check_record(record, config, condition, rep, path)
            records[condition, rep] = record
    todo = [job for job in jobs if job not in records]
    total = len(jobs)
    if on_repetition is not None:
        for done, record in enumerate(records.values(), start=1):
            on_repetition(record, done, total)
    ran = 0
    try:
        for condition, rep, record in backend(config, todo):
            write_json_atomic(repetition_path(config.out, condition, rep), record.to_dict())
            records[condition, rep] = record
            ran += 1
            if on_repetition is not None:
                on_repetition(record, len(records), total)
    finally:  # an interrupted invocation's time counts too: its repetitions are kept
        wall = record_session(config, ran, wallclock.perf_counter() - start)
    ordered = [records[c, r] for c in _ordered(config.conditions) for r in range(config.reps)]
    results: dict[str, Any] = {}
    if report:
        from teachrl.experiments.report import write_report

        results = write_report(config, ordered, wall)
    return ExperimentResult(config.out, ordered, results, ran=ran)


def _ordered(conditions: tuple[str, ...]) -> list[str]:
    """Conditions in the registry's order (the paper's), whatever order they were given in."""
    return [name for name in EXPERIMENT_CONDITIONS if name in conditions]


def _task_envs(task: str) -> list[str]:
    from teachrl.tasks import get_task

    return list(get_task(task).envs)
