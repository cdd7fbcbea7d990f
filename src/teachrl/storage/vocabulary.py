"""Reading vocabulary files (TOML) from disk; the parsing and validation live in the core."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from teachrl.core.vocabulary import Vocabulary, VocabularyError, parse_vocabulary
from teachrl.errors import UserError

if TYPE_CHECKING:
    from teachrl.tasks.base import Task

DEFAULT_VOCABULARY = "vocabulary.en.toml"


class VocabularyFileError(VocabularyError, UserError):
    """A vocabulary file that cannot be used: still a :class:`VocabularyError` for the code that
    catches those, and a :class:`UserError` so that wherever it is loaded from (``--vocabulary``,
    ``--teacher-option vocabulary=FILE``) it is one ``error:`` line."""


def default_vocabulary_text() -> str:
    """The text of the vocabulary shipped with teachrl (the paper's Table 1, in English)."""
    return resources.files("teachrl.data").joinpath(DEFAULT_VOCABULARY).read_text("utf-8")


def load_vocabulary(path: str | Path | None = None, task: Task | None = None) -> Vocabulary:
    """Load and validate a vocabulary file, or the default one when ``path`` is None; with a
    ``task``, its own vocabulary by default, and every command must be one of its r-actions.
    A task that brings no vocabulary gets the shipped one's qualifiers and controls, and those
    of its commands that are the task's r-actions.

    Raises:
        VocabularyError: the file is missing or malformed, or commands what the task cannot do;
            the message names the file and entry.
    """
    if task is not None and path is None:
        path = task.vocabulary
        if path is None:
            return _read(None).commanding_only(a.atom for a in task.actions)
    vocabulary = _read(path)
    if task is not None:
        try:
            vocabulary.check_commands((a.atom for a in task.actions), task.name)
        except VocabularyError as exc:  # the path of a file the user or the task named
            raise VocabularyFileError(f"{path}: {exc}; give a vocabulary for it") from None
    return vocabulary


def _read(path: str | Path | None) -> Vocabulary:
    """The vocabulary at ``path`` (None: the shipped one), parsed and validated."""
    if path is None:
        return parse_vocabulary(default_vocabulary_text())
    p = Path(path)
    try:
        text = p.read_text("utf-8")
    except UnicodeDecodeError:
        raise VocabularyFileError(f"{p}: not a vocabulary file (not UTF-8 text)") from None
    except OSError as exc:
        raise VocabularyFileError(f"cannot read vocabulary {p}: {exc.strerror}") from None
    try:
        return parse_vocabulary(text)
    except VocabularyError as exc:
        raise VocabularyFileError(f"{p}: {exc}") from None
    except RecursionError:
        raise VocabularyFileError(f"{p}: not a vocabulary file (nested too deep)") from None
