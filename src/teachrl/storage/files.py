"""Writing files so that a reader, or a crash, sees all of a file or none of it; reading the JSON
a user may have edited; the staging files and locks of long runs.

Every temporary file or directory is named ``.<name>.<pid>.<random>.tmp`` beside its target, so
:func:`sweep_staging` can tell the leftovers of a killed process (its pid is gone) from the work
of a running one, and the next run removes them.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import secrets
import shutil
import stat
import sys
from pathlib import Path
from typing import Any

from teachrl.errors import UserError

STAGING = re.compile(r"^\..+\.(\d+)\.[0-9a-f]{8}\.tmp$")
"""The name of a temporary file or directory: ``.<target>.<pid>.<8 hex>.tmp``."""
MAX_JSON_DEPTH = 200
"""Deeper JSON than this is no teachrl file (and would exhaust Python's recursion limit)."""


def staging_path(path: Path) -> Path:
    """A fresh temporary name beside ``path`` that :func:`sweep_staging` recognizes."""
    return path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"


def process_alive(pid: int) -> bool:
    """Whether process ``pid`` runs on this machine (this process counts as alive)."""
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def sweep_staging(directory: str | Path) -> list[Path]:
    """Remove the temporary files and directories that killed processes left in ``directory``
    (those of live processes are kept); return what was removed."""
    directory = Path(directory)
    removed: list[Path] = []
    try:
        entries = list(directory.iterdir())
    except OSError:
        return removed
    for entry in entries:
        match = STAGING.match(entry.name)
        if match is None or process_alive(int(match.group(1))):
            continue
        with contextlib.suppress(OSError):
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()
            removed.append(entry)
    return removed


def regular_target(path: Path) -> Path:
    """The file an atomic write replaces: ``path``, or the file a symbolic link points to (the
    link stays a link).

    Raises:
        UserError: the target exists and is not a regular file (a device, a directory, a pipe):
            renaming over it would replace ``/dev/full`` with a JSON file.
    """
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    try:
        mode = target.stat().st_mode
    except FileNotFoundError:
        return target
    except OSError as exc:
        raise UserError(f"{path}: cannot write ({exc.strerror or exc})") from None
    if not stat.S_ISREG(mode):
        kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file (a device?)"
        raise UserError(f"{path}: is {kind}; give a file name")
    return target


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    The data go to a temporary file in the same directory, are flushed to disk, and then
    replace ``path`` in one rename, so a process killed half-way never leaves half a file.

    A symbolic link is written through (its target is replaced, the link kept); a target that
    is not a regular file is refused.

    Raises:
        UserError: when the directory or file cannot be written, or is not a regular file.
    """
    given = Path(path)
    path = regular_target(given)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        sweep_staging(path.parent)  # what a killed writer left here goes first
        # Not mkstemp: its files are private (0600); os.open lets the umask decide, as for any file.
        tmp = staging_path(path)
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise UserError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise UserError(f"{given}: cannot write ({exc.strerror or exc})") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return given


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (plus a final newline) to ``path`` atomically (see
    :func:`write_bytes_atomic`); return the path."""
    return write_bytes_atomic(path, (text + "\n").encode("utf-8"))


def write_json_atomic(path: str | Path, document: Any) -> Path:
    """Write ``document`` as JSON to ``path`` atomically (see :func:`write_text_atomic`)."""
    return write_text_atomic(path, json.dumps(document, indent=1, default=str))


def _depth_ok(text: str, limit: int = MAX_JSON_DEPTH) -> bool:
    """Whether the brackets of a JSON text nest at most ``limit`` deep (strings skipped)."""
    depth = 0
    in_string = escaped = False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return False
        elif ch in "]}":
            depth -= 1
    return True


def parse_json(text: str, where: str, what: str = "file") -> Any:
    """The JSON document in ``text`` (a file a user may have edited), or a :class:`UserError`
    naming ``where``: broken JSON, JSON nested deeper than :data:`MAX_JSON_DEPTH`, or numbers
    Python cannot hold."""
    if len(text) > 1000 and not _depth_ok(text):
        raise UserError(
            f"{where}: corrupt {what} (JSON nested deeper than {MAX_JSON_DEPTH} levels)"
        )
    if not text.strip():
        raise UserError(f"{where}: empty {what} (no JSON in it); give the file that was saved")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(
            f"{where}: corrupt {what} (not JSON: {exc.msg} at line {exc.lineno})"
        ) from None
    except (RecursionError, ValueError) as exc:
        raise UserError(
            f"{where}: corrupt {what} (unreadable JSON: {type(exc).__name__})"
        ) from None


def read_json(path: str | Path, what: str = "file") -> Any:
    """The JSON document in ``path``, or a :class:`UserError`: missing, unreadable, not UTF-8,
    not JSON, or absurdly deep (see :func:`parse_json`)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: no such {what}") from None
    except UnicodeDecodeError:
        raise UserError(f"{path}: corrupt {what} (not UTF-8 text)") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a directory, not a {what}") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    return parse_json(text, str(path), what)


class FileLock:
    """An exclusive lock (``flock`` on the file ``path``), held until the process ends or
    :meth:`release`; the kernel drops it when a process dies, even by kill -9.

    Taking a lock this process already holds is a no-op, so a command may check twice.
    ``busy`` is the one-line refusal when another process holds it. With ``remove``, the
    lock's file is deleted on release (one a killed process left is taken over as it is).
    """

    _held: dict[Path, Any] = {}

    def __init__(self, path: str | Path, busy: str, remove: bool = False) -> None:
        self.path = Path(path).absolute()
        self.busy = busy
        self.remove = remove

    def acquire(self) -> None:
        """Take the lock or raise a :class:`UserError` saying another run holds it."""
        if self.path in FileLock._held:
            return
        if sys.platform == "win32":  # pragma: no cover - no flock
            return
        import fcntl

        try:  # the file it guards will be written there (write_bytes_atomic makes it too)
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"{self.path.parent}: cannot create ({exc.strerror or exc})") from None
        while True:
            try:
                handle = open(self.path, "a+")  # noqa: SIM115 - held open as long as the lock
            except OSError as exc:
                raise UserError(f"{self.path}: cannot lock ({exc.strerror or exc})") from None
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                raise UserError(self.busy) from None
            try:  # a holder that removed the file as we opened it: lock the new one instead
                if os.stat(self.path).st_ino == os.fstat(handle.fileno()).st_ino:
                    break
            except FileNotFoundError:
                pass
            handle.close()
        FileLock._held[self.path] = handle

    def release(self) -> None:
        """Give the lock back (idempotent)."""
        handle = FileLock._held.pop(self.path, None)
        if handle is not None:
            if self.remove:  # still locked while it goes: no one else can hold this file
                with contextlib.suppress(OSError):
                    self.path.unlink()
            handle.close()


class DirectoryLock(FileLock):
    """The lock of a run's directory (``<dir>/.lock``): one experiment writes there at a time."""

    def __init__(self, directory: str | Path, what: str = "directory") -> None:
        directory = Path(directory).absolute()
        super().__init__(
            directory / ".lock",
            f"{directory}: another {what} is running there; wait for it to finish, or give "
            "another --out",
        )


def output_lock(out: Path) -> FileLock:
    """The lock of the output file ``out`` (``.<name>.lock`` beside it; the file itself is
    replaced whole on every save, so it cannot hold one). A link is locked at its target."""
    target = out.resolve()
    return FileLock(
        target.parent / f".{target.name}.lock",
        f"{out}: another run (learn, teach or console) is saving to it; wait for it to finish, "
        "or give another --out",
        remove=True,
    )
