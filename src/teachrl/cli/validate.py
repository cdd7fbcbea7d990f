"""The one validation layer for command-line options: no value reaches a library unchecked.

Every command is decorated with :func:`teachrl.cli.user_errors`, which calls
:func:`check_options` on the parsed options before the command runs. The rules are keyed by the
option's name, so a new command with a ``--seed`` or ``--episodes`` gets them without a line of
its own; every broken rule is a :class:`~teachrl.errors.UserError` (one ``error:`` line, exit 2).

What a rule refuses is what would otherwise reach a library and fail there (numpy refuses a
negative seed, SQLite an integer of 2^63 or more) or run for ever (``--episodes 10**12``,
``--simulation-seconds inf``). Output paths and the terminal are checked by the commands that
need them, before any work (:func:`check_output_file`, :func:`hold_output`,
:func:`require_terminal`).
"""

from __future__ import annotations

import json
import math
import os
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

from teachrl.errors import UserError

F = TypeVar("F", bound=Callable[..., Any])

INT_LIMIT = 2**63
"""Integers must stay below this (SQLite's and numpy's 64-bit integers)."""
MAX_EPISODES = 100_000
"""More episodes than this in one command is a typo (the paper's runs take about a hundred)."""
MAX_COUNT = 10_000
"""Most demonstrations, repetitions or steps one command makes."""
MAX_WORKERS = 256
MAX_SECONDS = 24 * 3600.0
"""Longest time a timing option may ask for (one day)."""


@dataclass(frozen=True)
class Range:
    """An inclusive range an option's number must lie in, and what the number is."""

    low: float
    high: float
    what: str

    def check(self, flag: str, value: Any) -> None:
        """Raise a :class:`UserError` unless ``value`` (a number, or None) is in range."""
        if value is None or isinstance(value, bool):
            return
        if isinstance(value, float) and not math.isfinite(value):
            raise UserError(f"{flag} {value}: {self.what} must be a finite number")
        if not self.low <= value <= self.high:
            high = "2^63-1" if self.high == INT_LIMIT - 1 else f"{self.high:g}"
            raise UserError(
                f"{flag} {value}: {self.what} must be from {self.low:g} to {high}; "
                "give one in range"
            )


SEED = Range(0, INT_LIMIT - 1, "a seed")
RULES: dict[str, Range] = {
    "seed": SEED,
    "session_id": Range(0, INT_LIMIT - 1, "a session id"),
    "episodes": Range(0, MAX_EPISODES, "the number of episodes"),
    "rl_episodes": Range(1, MAX_EPISODES, "the number of episodes"),
    "test_episodes": Range(1, MAX_EPISODES, "the number of test episodes"),
    "demos": Range(0, MAX_COUNT, "the number of demonstrations"),
    "count": Range(1, MAX_COUNT, "the number of demonstrations"),
    "reps": Range(1, MAX_COUNT, "the number of repetitions"),
    "steps": Range(1, MAX_COUNT * 10, "the longest episode (steps)"),
    "workers": Range(1, MAX_WORKERS, "the number of workers"),
    "checkpoint_every": Range(1, MAX_EPISODES, "the checkpoint period (episodes)"),
    "simulation_seconds": Range(0, 3600.0, "simulated practice per episode (seconds)"),
    "practice_first": Range(0, 36_000.0, "simulated practice before the first episode (seconds)"),
    "ask_timeout": Range(0, MAX_SECONDS, "a timeout (seconds)"),
    "rate": Range(1000, 384_000, "a sample rate (Hz)"),
    "top": Range(1, INT_LIMIT - 1, "the number of rules"),
    "min_confidence": Range(0, 1, "a confidence"),
    "phrase_confidence": Range(0, 1, "a confidence"),
}
"""Rules by the option's Python name (``--rl-episodes`` is ``rl_episodes``)."""
AT_LEAST_ONE_EPISODE = Range(1, MAX_EPISODES, "the number of episodes")
"""``--episodes`` of a command for which 0 episodes would do nothing (learn's 0 keeps the
demonstrations alone): see :func:`ranges`."""
ANY_INT = Range(-(INT_LIMIT - 1), INT_LIMIT - 1, "an integer")
ANY_FLOAT = Range(-math.inf, math.inf, "a number")


def flag_of(name: str) -> str:
    """The command-line spelling of an option's Python name (``ID`` for a session id)."""
    return "ID" if name == "session_id" else "--" + name.replace("_", "-")


def config_error(exc: ValueError, options: Iterable[str]) -> UserError:
    """A config's refusal of a value the user typed, as a user error naming the flag: a config
    says ``loop_escape must be >= 0``, the user typed ``--loop-escape``."""
    message = str(exc)
    name = message.split(" ", 1)[0]
    if name in set(options) and flag_of(name) not in message:  # some name their flag
        message = flag_of(name) + message[len(name) :]
    return UserError(message)


def ranges(**rules: Range) -> Callable[[F], F]:
    """Decorate a command whose option needs another range than :data:`RULES` gives every
    command (under :func:`teachrl.cli.user_errors`, which reads them), so that each of its
    out-of-range values is refused with the same words."""

    def mark(fn: F) -> F:
        fn.option_rules = rules  # type: ignore[attr-defined]
        return fn

    return mark


def check_options(options: dict[str, Any], own: dict[str, Range] | None = None) -> None:
    """Check every option a command was given against its ``own`` rules, then :data:`RULES`
    (and, for every number, that it is finite and fits in 64 bits).

    Raises:
        UserError: naming the option, its value and the range it must be in.
    """
    for name, value in options.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            continue
        default = ANY_INT if isinstance(value, int) else ANY_FLOAT
        rule = (own or {}).get(name) or RULES.get(name, default)
        rule.check(flag_of(name), value)


def check_number(what: str, value: Any) -> None:
    """Refuse a number that is not finite or does not fit in 64 bits (other values pass)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return
    (ANY_INT if isinstance(value, int) else ANY_FLOAT).check(what, value)


def check_output_file(path: Path | None, flag: str = "--out") -> None:
    """Refuse, before any work, an output file that could not be written afterwards.

    An empty name, an existing directory, a device or other non-regular file, or a directory
    that cannot be created or written to: learning for an hour and then failing to save is the
    loss this prevents. A symbolic link to a regular file is written through (its target is
    replaced, the link kept).

    Raises:
        UserError: naming the path and what to give instead.
    """
    if path is None:
        return
    if str(path).strip() == "" or str(path) == ".":
        raise UserError(
            f"{flag}: an empty file name, or the directory .; give a file such as policy.json"
        )
    target = path.resolve() if path.is_symlink() else path
    if target.is_dir():
        raise UserError(f"{flag} {path}: is a directory; give a file name inside it")
    if target.exists() and not target.is_file():
        raise UserError(f"{flag} {path}: not a regular file (a device?); give a file name")
    if target.exists() and not os.access(target, os.W_OK):
        raise UserError(f"{flag} {path}: the file is not writable; give another path")
    probe_directory(target.parent, f"{flag} {path}")


_KINDS = {
    b"SQLite format 3\x00": "it is a SQLite database",
    b"\x89HDF": "it is an HDF5 file",
    b"RIFF": "it is a WAV recording",
    b"PK\x03\x04": "it is a zip file",
}


def check_policy_out(out: Path | None, inputs: dict[str, Path | None] | None = None) -> None:
    """Refuse, before any work, a policy ``--out`` whose file is something else the policy
    would be written over: one of the command's ``inputs`` (by flag: ``--store``, whose session
    records the run writes and its policy would replace at the end), or an existing file that
    holds no policy (a session database, a motion-capture CSV, a recording, a JSON document
    that names no policy format). A policy, or an empty file or object, is left to the
    command's own rules (``--resume``, a taught policy kept).

    Raises:
        UserError: naming the file, what it holds, and to give another ``--out``.
    """
    if out is None:
        return
    for flag, path in (inputs or {}).items():
        if path is not None and _same_file(out, path):
            raise UserError(
                f"--out {out} is also the {flag}: the policy would be written over it; "
                "give another --out"
            )
    try:
        if not out.is_file() or out.stat().st_size == 0:
            return
        with out.open("rb") as f:
            head = f.read(16)
    except OSError:  # unreadable: saving it says why
        return
    from teachrl.storage.files import read_json
    from teachrl.storage.policies import FORMAT

    kind = next((k for magic, k in _KINDS.items() if head.startswith(magic)), None)
    if kind is None:
        try:
            doc = read_json(out, "JSON file")
        except UserError:
            kind = "it is not JSON text"
        else:  # every policy names its format; the command's rules judge one that does
            if not isinstance(doc, dict):
                kind = f"it holds a JSON {type(doc).__name__}"
            elif doc and doc.get("format") != FORMAT:
                kind = f'a JSON object without "format": "{FORMAT}"'
    if kind is not None:
        raise UserError(
            f"--out {out} holds no policy teachrl can write over ({kind}); give another --out, "
            "or remove the file to save a policy there"
        )


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file (through links, or both yet to be made)."""
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
        return a.resolve() == b.resolve()
    except (OSError, RuntimeError):  # a looping link: not comparable, saving it says why
        return False


def typed(ctx: Any, name: str) -> bool:
    """Whether option ``name`` was typed on the command line (not left at its default)."""
    # By name: typer carries a click of its own, whose enum is not click's.
    return getattr(ctx.get_parameter_source(name), "name", "") == "COMMANDLINE"


def record_store(store: Path | None, record: bool) -> Path | None:
    """The session store a command records to (None without records): ``--store``, or the
    user's default one."""
    if not record:
        return None
    if store is not None:
        return store
    from teachrl.storage.sessions import default_store

    return default_store()


_OUTPUT_LOCKS: list[Any] = []
"""The output locks the running command holds (:func:`hold_output`)."""


def hold_output(out: Path | None) -> None:
    """Hold the lock of the output file ``out`` until the command ends (:func:`release_outputs`,
    which every command's :func:`teachrl.cli.user_errors` calls; the kernel drops it when the
    process dies).

    Two runs saving one policy would each write over the other's, the last silently winning;
    the second is refused instead.

    Raises:
        UserError: another run is saving to ``out``.
    """
    if out is None:
        return
    from teachrl.storage.files import output_lock

    lock = output_lock(out)
    lock.acquire()
    _OUTPUT_LOCKS.append(lock)


def release_outputs() -> None:
    """Give back the output locks the command took: in one process (tests, a library caller)
    the next command may save there."""
    while _OUTPUT_LOCKS:
        _OUTPUT_LOCKS.pop().release()


def check_speaker_file(path: Path | None, flag: str = "--speaker") -> None:
    """Refuse, before any work, a speaker profile that could not be read now or written later:
    a directory, a file that is no profile, a place that cannot be written.

    Raises:
        UserError: naming the path and what to give instead.
    """
    if path is None:
        return
    from teachrl.storage.speakers import load_speaker

    check_output_file(path, flag)
    load_speaker(path)


def probe_directory(directory: Path, what: str) -> None:
    """Write and remove a scratch file in ``directory``, or, when it does not exist yet, in the
    nearest directory above it that does (which the output's directories will be made in): the
    one test of writability that a root user, a read-only mount or ``/proc`` cannot fool.
    Nothing is created: a command refused later, or one that saves nothing, leaves no empty
    directories behind.

    Raises:
        UserError: the directory could not be made or written (a file in the way, no
            permission).
    """
    from teachrl.storage.files import staging_path

    existing = directory.absolute()
    # A dangling or looping link "does not exist", but nothing can be made through it either.
    while not (existing.exists() or existing.is_symlink()) and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise UserError(f"{what}: {existing} is not a directory; give another path")
    try:
        probe = staging_path(existing / "probe")
        os.close(os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        os.unlink(probe)
    except OSError as exc:
        raise UserError(
            f"{what}: cannot write in {existing} ({exc.strerror or exc}); give another path"
        ) from None


def check_output_dir(path: Path, flag: str = "--out") -> None:
    """Refuse an output directory whose place cannot be written (checked before the work).

    Raises:
        UserError: an empty name, a path under a file, or an unwritable parent.
    """
    if str(path).strip() in ("", "."):
        raise UserError(f"{flag}: an empty directory name; give a directory to create")
    if path.exists() and not path.is_dir():
        raise UserError(f"{flag} {path}: exists and is not a directory; give another path")
    probe_directory(path.absolute().parent, f"{flag} {path}")


def require_terminal(what: str, isatty: Callable[[], bool] | None = None) -> None:
    """Refuse to read keys from a stdin that is not a terminal (a pipe, a file, /dev/null):
    the session would wait on every question in silence.

    Raises:
        UserError: saying that ``what`` needs a terminal.
    """
    try:
        interactive = isatty() if isatty is not None else sys.stdin.isatty()
    except (AttributeError, ValueError, OSError):
        interactive = False
    if not interactive:
        raise UserError(
            f"{what} reads your keys: stdin is not a terminal; run it in a terminal "
            "(not through a pipe or a file)"
        )


def parse_options(items: list[str] | None) -> dict[str, Any]:
    """``key=value`` strings as a dict; values are JSON when they parse (numbers, booleans).

    >>> parse_options(["misrecognition=0.4", "speech=true", "name=bob"])
    {'misrecognition': 0.4, 'speech': True, 'name': 'bob'}
    """
    options: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserError(f"option {item!r} is not key=value")
        try:
            options[key.strip()] = json.loads(value)
        except (json.JSONDecodeError, RecursionError):
            options[key.strip()] = value
        check_number(f"option {key.strip()}", options[key.strip()])  # NaN, inf, 2^63: no
    return options
