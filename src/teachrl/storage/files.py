"""Writing files so that a reader, or a crash, sees all of a file or none of it."""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path
from typing import Any

from teachrl.errors import UserError


def write_bytes_atomic(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; return the path.

    The data go to a temporary file in the same directory, are flushed to disk, and then
    replace ``path`` in one rename, so a process killed half-way never leaves half a file.

    Raises:
        UserError: when the directory or file cannot be written.
    """
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # Not mkstemp: its files are private (0600); os.open lets the umask decide, as for any file.
        tmp = path.parent / f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as exc:
        raise UserError(f"{path}: cannot write ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` (plus a final newline) to ``path`` atomically (see
    :func:`write_bytes_atomic`); return the path."""
    return write_bytes_atomic(path, (text + "\n").encode("utf-8"))


def write_json_atomic(path: str | Path, document: Any) -> Path:
    """Write ``document`` as JSON to ``path`` atomically (see :func:`write_text_atomic`)."""
    return write_text_atomic(path, json.dumps(document, indent=1, default=str))
