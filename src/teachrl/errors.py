"""Errors a user can cause. The CLI prints their message on one line and exits non-zero."""

from __future__ import annotations


class UserError(Exception):
    """Bad input from the user (a file, a flag, a word, a device); the message says what to do."""


class NotFound(UserError):
    """What the user named (a session, a file) is not there; the web console answers 404."""


class TaskLacks(UserError, NotImplementedError):
    """A command needs something of a task that the task does not define (a user's task with
    no expert, demonstrator or renderer); the message names the method to add."""


class NoDemonstrator(TaskLacks):
    """The task has no scripted demonstrator (``demonstrate``): ``demos make`` names the other
    ways to demonstrate (one raised from inside a demonstrator is another :class:`TaskLacks`)."""


class MissingExtraError(UserError):
    """An optional dependency is not installed."""

    def __init__(self, package: str, extra: str) -> None:
        super().__init__(
            f"{package} is not installed: install it with  pip install 'teachrl[{extra}]'"
        )


def require(module: str, extra: str) -> object:
    """Import an optional dependency inside its adapter, or raise :class:`MissingExtraError`."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(module.split(".")[0], extra) from None


def at_least(name: str, value: float, low: float, flag: bool = True) -> None:
    """Refuse a setting below ``low``, naming it and, with ``flag``, its command-line flag (a
    config's fields are the commands' options: ``test_episodes`` is ``--test-episodes``).

    Raises:
        ValueError: ``episodes (--episodes) must be at least 1, not 0``.
    """
    if value < low:
        named = f"{name} (--{name.replace('_', '-')})" if flag else name
        raise ValueError(f"{named} must be at least {low:g}, not {value:g}")


def one_line(text: object) -> str:
    """A library's (possibly multi-line) message as one line for a :class:`UserError`: its
    lines joined, so nothing after the first is lost and no bracket is left open."""
    return " ".join(part.strip() for part in str(text).splitlines() if part.strip())
